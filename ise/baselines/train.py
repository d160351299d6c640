"""Fit d3rlpy's BC and CQL on the single-step attempts of each task (paper §5.3), resumable per (algo, task).

Algorithms (d3rlpy 2.8.0, defaults unless ``baselines`` params say otherwise):

| algo | continuous tasks (the guess is a float) | two-mode tasks (the guess is a mode) |
|---|---|---|
| ``bc`` | ``BCConfig``: deterministic policy, MSE to the imitated guesses | ``DiscreteBCConfig``: cross-entropy |
| ``cql`` | ``CQLConfig``: SAC actor-critic with the conservative penalty | ``DiscreteCQLConfig``: DQN + penalty |

Every network's encoder is d3rlpy's MLP (``VectorEncoderFactory(hidden_units)``), observations are
standardised by d3rlpy's ``StandardObservationScaler`` (fitted on the training set), and continuous
actions are mapped by ``MinMaxActionScaler`` from the task's guess range ``[guess_low, guess_high]`` to
the policies' tanh range [−1, 1], so a policy's output lands inside the range the scripted controller
accepts. BC imitates the successful attempts by default (``baselines.bc_data``); CQL learns from every
attempt, its reward the success, Q(s, a) being the success probability of guess a in situation s.

Outputs per (algo, task) under ``<out>/<algo>/<task>/``: ``model.d3`` (d3rlpy's ``save``: config and
weights, ``d3rlpy.load_learnable`` reads it), ``obs.npz`` (the observation layout) and ``meta.json``
(fingerprint of the inputs, sizes, held-out check, seconds), written last. A finished (algo, task)
whose fingerprint matches is kept, so an interrupted stage resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from ise.baselines import D3RLPY_VERSION, require_d3rlpy, train_hint
from ise.baselines.dataset import (
    BaselineDataError,
    ObservationSpec,
    action_to_guess,
    build_transitions,
    empty_message,
    first_frame_features,
    fit_observation_spec,
    task_rows,
    to_mdp_dataset,
)
from ise.baselines.latent import (
    LATENT_ALGOS,
    LatentConfig,
    LatentPolicy,
    build_latent_data,
    hipmdp_dataset,
    infer_latents,
    load_latent,
    make_hipmdp_policy,
    save_latent,
    train_outcome_model,
    train_pearl,
)
from ise.data.embeddings import load_embeddings
from ise.data.index import read_index
from ise.deps import code_sha1
from ise.envs.spec import get_spec
from ise.tracking import ensure_experiment, flatten, tracking_uri

log = logging.getLogger(__name__)

MODEL_FILE, OBS_FILE, META_FILE = "model.d3", "obs.npz", "meta.json"
LATENT_FILE = "latent.pt"
LATENT_KEYS = ("latent_dim", "kl_weight", "n_contexts", "infer_steps")
"""`baselines` params only the latent-context baselines read."""
"""The latent-context policies' networks (``ise.baselines.latent.save_latent``; HiP-MDP-AC adds ``policy.d3``)."""
HELDOUT_SPLITS = ("val", "test")


def make_algo(algo: str, task: str, p):
    """The d3rlpy algorithm object (not yet built) for ``algo`` on ``task`` with the params ``p``."""
    d3rlpy = require_d3rlpy()
    from d3rlpy.models.encoders import VectorEncoderFactory
    from d3rlpy.preprocessing import MinMaxActionScaler, StandardObservationScaler

    spec = get_spec(task)
    enc = VectorEncoderFactory(hidden_units=list(p.hidden_units))
    common = {"batch_size": p.batch_size, "observation_scaler": StandardObservationScaler()}
    if spec.continuous:
        common["action_scaler"] = MinMaxActionScaler(minimum=np.array([spec.guess_low], np.float32),
                                                     maximum=np.array([spec.guess_high], np.float32))
        if algo == "bc":
            config = d3rlpy.algos.BCConfig(encoder_factory=enc, **common)
        elif algo == "cql":
            config = d3rlpy.algos.CQLConfig(actor_encoder_factory=enc, critic_encoder_factory=enc, **common)
        else:
            raise ValueError(f"unknown baseline {algo!r}: choose 'bc' or 'cql'")
    elif algo == "bc":
        config = d3rlpy.algos.DiscreteBCConfig(encoder_factory=enc, **common)
    elif algo == "cql":
        config = d3rlpy.algos.DiscreteCQLConfig(encoder_factory=enc, **common)
    else:
        raise ValueError(f"unknown baseline {algo!r}: choose 'bc' or 'cql'")
    return config.create(device=p.device)


class _RecordingAdapter:
    """d3rlpy ``LoggerAdapter`` keeping its config and per-epoch metrics in ``record`` (d3rlpy has no MLflow
    adapter): the stage logs them to the (algo, task)'s MLflow run when the pair is trained, so worker
    processes never write the store (:func:`train_all`)."""

    def __init__(self, record: dict):
        self.record = record

    def write_params(self, params: dict) -> None:
        self.record["config"] = json.dumps(params, indent=1, sort_keys=True, default=str)

    def before_write_metric(self, epoch: int, step: int) -> None:
        pass

    def write_metric(self, epoch: int, step: int, name: str, value: float) -> None:
        self.record["curve"].append((f"train/{name}", float(value), int(step)))

    def after_write_metric(self, epoch: int, step: int) -> None:
        pass

    def save_model(self, epoch: int, algo) -> None:
        pass  # the stage saves the final model itself

    def close(self) -> None:
        pass

    def watch_model(self, epoch: int, step: int) -> None:
        pass


class _RecordingAdapterFactory:
    def __init__(self, record: dict):
        self.record = record

    def create(self, algo, experiment_name: str, n_steps_per_epoch: int) -> _RecordingAdapter:
        return _RecordingAdapter(self.record)


def _new_record() -> dict:
    """What a training leaves for its MLflow run: d3rlpy's config, the curve (name, value, step), the final
    metrics and the files to attach."""
    return {"config": None, "curve": [], "metrics": {}, "artifacts": []}


def _sha1(path: Path) -> str:
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def fingerprint(algo: str, task: str, p, n_frames: int, emb_sha1: str, rows) -> str:
    """Hash of everything a trained policy depends on (params, data, d3rlpy version)."""
    skip = {"algos", "tasks", "device", "workers", "mlflow_experiment"}
    if algo not in LATENT_ALGOS:  # the latent baselines' own settings do not retrain bc / cql
        skip |= set(LATENT_KEYS)
    settings = {k: v for k, v in p.model_dump().items() if k not in skip}
    cols = rows[["key", "guess", "success", "split", "correct"]].astype(str).to_numpy().tolist()
    blob = json.dumps({"algo": algo, "task": task, "params": settings, "n_frames": n_frames, "emb": emb_sha1,
                       "rows": cols, "d3rlpy": D3RLPY_VERSION}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()


def guess_check(algo_obj, task: str, transitions: dict, train_actions: np.ndarray) -> dict:
    """How close the policy's guess comes to the correct one, at the observation before each object's
    correct-guess attempt (its history: the latest failure before it), on the objects of ``transitions``.

    Continuous: mean |guess − correct| (m) beside that of always guessing the training actions' mean;
    discrete: accuracy beside always guessing the training set's most common mode.
    """
    spec = get_spec(task)
    at = transitions["correct"]
    if not at.any():
        return {"n": 0}
    obs, target = transitions["observations"][at], transitions["correct_action"][at]
    pred = algo_obj.predict(obs)
    if spec.continuous:
        guesses = np.array([action_to_guess(task, a)[0] for a in pred])
        const = float(np.mean(train_actions))
        return {"n": int(at.sum()), "abs_guess_error": float(np.mean(np.abs(guesses - target))),
                "abs_guess_error_constant": float(np.mean(np.abs(const - target)))}
    majority = int(np.bincount(train_actions.astype(int), minlength=len(spec.modes)).argmax())
    return {"n": int(at.sum()), "guess_accuracy": float(np.mean(pred == target)),
            "guess_accuracy_constant": float(np.mean(majority == target))}


def train_one(algo: str, task: str, rows, emb: dict, emb_sha1: str, p, n_frames: int, out: Path) -> tuple[dict, dict | None]:
    """Train ``algo`` on ``task`` into ``out`` (or keep a finished run with the same fingerprint): its meta,
    and the record for its MLflow run (:func:`_new_record`; None when kept)."""
    fp = fingerprint(algo, task, p, n_frames, emb_sha1, rows)
    if algo in LATENT_ALGOS:  # their networks are this project's code: a change to it retrains them
        fp = hashlib.sha1((fp + code_sha1(["ise/baselines/latent.py"])).encode()).hexdigest()
    meta_path = out / META_FILE
    model_file = LATENT_FILE if algo in LATENT_ALGOS else MODEL_FILE
    if meta_path.exists() and (out / model_file).exists() and (out / OBS_FILE).exists():
        meta = json.loads(meta_path.read_text())
        if meta.get("fingerprint") == fp:
            log.info("%s/%s: already trained with these inputs (%s), kept", algo, task, out)
            return meta, None
    if algo in LATENT_ALGOS:
        return train_latent_one(algo, task, rows, emb, emb_sha1, p, n_frames, out, fp)
    d3rlpy = require_d3rlpy()
    t0 = time.perf_counter()
    spec = fit_observation_spec(task, p.encoder, rows, emb, n_frames, p.frame_dim)
    train = build_transitions(rows, emb, spec, ("train",))
    if len(train["rewards"]) == 0:
        raise BaselineDataError(empty_message(task))
    fit_on = train
    if algo == "bc" and p.bc_data == "success":
        keep = train["rewards"] > 0
        if not keep.any():
            raise BaselineDataError(f"BC on task {task}: no successful training attempt to imitate: collect more "
                                    "objects (collect.objects) and run `dvc repro collect encode`, or set "
                                    "baselines.bc_data: all")
        fit_on = {k: v[keep] for k, v in train.items()}
    dataset = to_mdp_dataset(fit_on, task)
    d3rlpy.seed(p.seed)
    model = make_algo(algo, task, p)
    per_epoch = min(p.n_steps_per_epoch, p.n_steps)
    n_steps = (p.n_steps // per_epoch) * per_epoch  # d3rlpy runs whole epochs
    record = _new_record()
    history = model.fit(dataset, n_steps=n_steps, n_steps_per_epoch=per_epoch, experiment_name=f"{algo}_{task}",
                        with_timestamp=False, logger_adapter=_RecordingAdapterFactory(record), show_progress=True)
    seconds = time.perf_counter() - t0
    heldout = build_transitions(rows, emb, spec, HELDOUT_SPLITS)
    check = {"train": guess_check(model, task, train, train["actions"]),
             "heldout": guess_check(model, task, heldout, train["actions"])}
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{MODEL_FILE}.tmp"
    model.save(str(tmp))
    tmp.replace(out / MODEL_FILE)
    spec.save(out / OBS_FILE)
    meta = {"algo": algo, "task": task, "fingerprint": fp, "d3rlpy_class": type(model).__name__,
            "n_transitions": int(len(fit_on["rewards"])), "n_attempts_train": int(len(train["rewards"])),
            "train_success_rate": float(train["rewards"].mean()), "observation_size": spec.size,
            "n_steps": n_steps, "final_losses": {k: float(v) for k, v in (history[-1][1] if history else {}).items()},
            "guess_check": check, "train_seconds": round(seconds, 2), "emb_sha1": emb_sha1, "encoder": p.encoder}
    meta_path.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    record["metrics"] = {k: v for k, v in flatten({"guess_check": check}).items() if isinstance(v, (int, float))}
    record["metrics"].update(train_seconds=seconds, n_transitions=meta["n_transitions"])
    record["artifacts"] = [str(meta_path), str(out / MODEL_FILE)]
    log.info("%s/%s: %d transitions, %d steps, %.1f s; held-out %s", algo, task, meta["n_transitions"], n_steps,
             seconds, check["heldout"])
    return meta, record


def _log_run(client, experiment_id, algo: str, task: str, p, record: dict) -> None:
    """The finished (algo, task)'s MLflow run: the baselines params, d3rlpy's config, the training curve,
    the final metrics and files of ``record``."""
    from mlflow.entities import Metric, Param

    run_id = client.create_run(experiment_id, run_name=f"{algo}/{task}", tags={"algo": algo, "task": task}).info.run_id
    params = [Param(k, str(v)) for k, v in flatten({"baselines": p.model_dump()}, sep=".").items()]
    now = int(time.time() * 1000)  # the curve's points are logged together, at the end, by step
    metrics = [Metric(k, v, now, step) for k, v, step in record["curve"]]
    metrics += [Metric(k, float(v), now, 0) for k, v in record["metrics"].items()]
    try:
        for i in range(0, max(len(params), len(metrics)), 100):  # MLflow's batch limits
            client.log_batch(run_id, params=params[i:i + 100], metrics=metrics[i:i + 100])
        if record["config"] is not None:
            client.log_text(run_id, record["config"], "d3rlpy_config.json")
        for path in record["artifacts"]:
            client.log_artifact(run_id, path)
    except BaseException as e:  # a kill or an error while logging: the run ends so, not RUNNING
        client.set_terminated(run_id, "KILLED" if isinstance(e, KeyboardInterrupt) else "FAILED")
        raise
    client.set_terminated(run_id)


def latent_guess_check(policy: LatentPolicy, task: str, rows, emb: dict, splits: tuple[str, ...]) -> dict:
    """As :func:`guess_check` for a latent-context policy: at each object's correct-guess attempt, the
    policy's guess from the context of every earlier attempt (as at evaluation) against the correct one."""
    spec = get_spec(task)
    frames = first_frame_features(np.asarray(emb["raw"]), policy.spec.n_frames)
    pca = np.asarray(emb["pca"], np.float32)
    rows = rows.reset_index(drop=True)
    errs = []
    for _, grp in rows.groupby("object_id", sort=True):
        if grp["split"].iloc[0] not in splits or not grp["correct"].any():
            continue
        grp = grp.sort_values("attempt")
        col = "guess_value" if spec.continuous else "guess"
        past = [(r[col], pca[i]) for i, r in grp.iterrows() if not r["correct"] and not r["success"]]
        target = grp[grp["correct"]].iloc[0][col]
        guess = policy.act(frames[grp.index[0]], past)["guess"]
        errs.append(abs(float(guess) - float(target)) if spec.continuous else float(guess == target))
    if not errs:
        return {"n": 0}
    key = "abs_guess_error" if spec.continuous else "guess_accuracy"
    return {"n": len(errs), key: float(np.mean(errs))}


def train_latent_one(algo: str, task: str, rows, emb: dict, emb_sha1: str, p, n_frames: int, out: Path,
                     fp: str) -> tuple[dict, dict]:
    """PEARL-AC or HiP-MDP-AC (:mod:`ise.baselines.latent`) on ``task`` into ``out``: its meta and MLflow record."""
    t0 = time.perf_counter()
    spec = fit_observation_spec(task, p.encoder, rows, emb, n_frames, p.frame_dim)
    cfg = LatentConfig(latent_dim=p.latent_dim, kl_weight=p.kl_weight, n_contexts=p.n_contexts,
                       infer_steps=p.infer_steps, hidden_units=list(p.hidden_units), batch_size=p.batch_size,
                       n_steps=p.n_steps, seed=p.seed)
    data = build_latent_data(rows, emb, spec, cfg.n_contexts, p.seed)
    dims = {"state": int(data["state"].shape[1]), "item": int(data["context"].shape[2]),
            "history": int(data["obj_history"].shape[1])}
    losses: dict = {}
    record = _new_record()
    if algo == "pearl_ac":
        model, losses = train_pearl(task, data, cfg)
        save_latent(out, algo, task, dataclasses.asdict(cfg), pearl=model, dims=dims)
    else:
        d3rlpy = require_d3rlpy()
        outcome, noise_var, _ = train_outcome_model(task, data, cfg)
        w = infer_latents(outcome, noise_var, task, data["state"], data["context"], data["mask"], cfg.infer_steps)
        d3rlpy.seed(p.seed)
        policy = make_hipmdp_policy(task, p)
        per_epoch = min(p.n_steps_per_epoch, p.n_steps)
        history = policy.fit(hipmdp_dataset(task, np.concatenate([data["state"], w], 1), data),
                             n_steps=(p.n_steps // per_epoch) * per_epoch, n_steps_per_epoch=per_epoch,
                             experiment_name=f"{algo}_{task}", with_timestamp=False,
                             logger_adapter=_RecordingAdapterFactory(record), show_progress=True)
        losses = {k: float(v) for k, v in (history[-1][1] if history else {}).items()}
        save_latent(out, algo, task, dataclasses.asdict(cfg), outcome=outcome, noise_var=noise_var, policy=policy,
                    dims=dims)
    spec.save(out / OBS_FILE)
    seconds = time.perf_counter() - t0
    trained = load_latent(out, spec)
    check = {"train": latent_guess_check(trained, task, rows, emb, ("train",)),
             "heldout": latent_guess_check(trained, task, rows, emb, HELDOUT_SPLITS)}
    meta = {"algo": algo, "task": task, "fingerprint": fp, "d3rlpy_class": "DiscreteSAC/TD3PlusBC policy" if algo ==
            "hipmdp_ac" else "own one-step actor-critic (ise.baselines.latent)", "n_transitions": int(len(data["reward"])),
            "n_attempts_train": int(len(data["obj_index"])), "train_success_rate": float(data["obj_success"].mean()),
            "observation_size": dims["state"], "n_steps": p.n_steps, "final_losses": losses, "guess_check": check,
            "train_seconds": round(seconds, 2), "emb_sha1": emb_sha1, "encoder": p.encoder}
    (out / META_FILE).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    record["metrics"] = {k: v for k, v in flatten({"guess_check": check, "final": losses}).items()
                         if isinstance(v, (int, float))}
    record["metrics"].update(train_seconds=seconds, n_transitions=meta["n_transitions"])
    record["artifacts"] = [str(out / META_FILE)]
    log.info("%s/%s: %d samples, %.1f s; held-out %s", algo, task, meta["n_transitions"], seconds, check["heldout"])
    return meta, record


def _embeddings_path(p, emb_dir: Path, task: str) -> Path:
    """``task``'s embeddings file; a clear error where it is missing."""
    path = Path(emb_dir) / p.encoder / f"{task}.npz"
    if not path.exists():
        raise FileNotFoundError(f"embeddings {path} are missing: run `dvc repro encode` with encode.encoder: "
                                f"{p.encoder} and {task} in encode.tasks (or set baselines.encoder / "
                                "baselines.tasks to what was encoded)")
    return path


def _task_data(p, raw_dir: Path, emb_dir: Path, task: str):
    """(rows, embeddings, their sha1) of ``task``'s attempts; a clear error where they are missing or empty."""
    path = _embeddings_path(p, emb_dir, task)
    emb = load_embeddings(path)
    rows = task_rows(read_index(Path(raw_dir) / "index.parquet"), emb, task, str(path))
    if not (rows["split"] == "train").any():
        raise BaselineDataError(empty_message(task))
    return rows, emb, _sha1(path)


def _train_job(job: tuple) -> tuple[str, str, dict, dict | None]:
    algo, task, p, raw_dir, emb_dir, out_dir, n_frames = job
    rows, emb, sha = _task_data(p, raw_dir, emb_dir, task)
    return (algo, task, *train_one(algo, task, rows, emb, sha, p, n_frames, Path(out_dir) / algo / task))


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # p.workers processes share the cores
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # spawned: none yet


def train_all(p, raw_dir: Path, emb_dir: Path, out_dir: Path, n_frames: int, tracking: bool = True) -> dict:
    """Train every ``p.algos`` × ``p.tasks`` policy, ``p.workers`` (algo, task) pairs at a time in spawned
    processes of one torch thread each (1: in this process), and log each to MLflow as it ends; returns
    algo → task → meta. Each pair is seeded alone (``p.seed``), so the order they run in does not matter."""
    for task in p.tasks:  # fail before any training on a missing file (each job loads its task's data)
        _embeddings_path(p, emb_dir, task)
    client = experiment_id = None
    if tracking:
        from mlflow.tracking import MlflowClient

        uri = tracking_uri()
        client = MlflowClient(tracking_uri=uri)
        experiment_id = ensure_experiment(p.mlflow_experiment, uri)  # tagged: MLflow opens it on its runs list
    jobs = [(algo, task, p, Path(raw_dir), Path(emb_dir), Path(out_dir), n_frames) for task in p.tasks for algo in p.algos]
    done: dict = {}
    with contextlib.ExitStack() as stack:
        if p.workers > 1 and len(jobs) > 1:
            pool = stack.enter_context(mp.get_context("spawn").Pool(min(p.workers, len(jobs)), initializer=_init_worker))
            results = pool.imap_unordered(_train_job, jobs)
        else:
            results = map(_train_job, jobs)
        for algo, task, meta, record in results:
            if client is not None and record is not None:
                _log_run(client, experiment_id, algo, task, p, record)
            done[algo, task] = meta
    return {algo: {task: done[algo, task] for task in p.tasks} for algo in p.algos}


def write_metrics(metas: dict, path, seconds: float) -> dict:
    """A baselines stage's metrics file: per algo and task the sizes, seconds and held-out check of
    :func:`train_all`'s metas (the keys below), and the stage's ``seconds``."""
    keys = ("n_transitions", "n_attempts_train", "train_success_rate", "train_seconds", "guess_check", "d3rlpy_class")
    metrics = {"results": {a: {t: {k: m[k] for k in keys} for t, m in ts.items()} for a, ts in metas.items()},
               "stage_seconds": round(seconds, 1)}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(metrics, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s (%.1f s)", path, metrics["stage_seconds"])
    return metrics


def load_trained(model_dir: Path, algo: str, task: str, device: str = "cpu"):
    """(policy, ObservationSpec, meta) of a trained policy (the d3rlpy algorithm for bc / cql, a
    :class:`ise.baselines.latent.LatentPolicy` for the latent-context ones); a clear error if it is missing."""
    d = Path(model_dir) / algo / task
    model_file = LATENT_FILE if algo in LATENT_ALGOS else MODEL_FILE
    if not (d / META_FILE).exists() or not (d / model_file).exists() or not (d / OBS_FILE).exists():
        raise FileNotFoundError(f"the {algo} policy for {task} ({d}) is missing: {train_hint(algo, task)}")
    spec = ObservationSpec.load(d / OBS_FILE)
    if algo in LATENT_ALGOS:
        return load_latent(d, spec, device), spec, json.loads((d / META_FILE).read_text())
    d3rlpy = require_d3rlpy()
    model = d3rlpy.load_learnable(str(d / MODEL_FILE), device=device)
    return model, spec, json.loads((d / META_FILE).read_text())
