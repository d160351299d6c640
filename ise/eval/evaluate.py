"""The `evaluate` stage's work: trials of every (variant, task), in parallel, resumable, MLflow-logged.

The unit of work is one trial of one task (seed `seed_start + i`, θ from that seed) for every
variant that still needs trial i (a variant runs `EvaluateParams.trials_of(variant)` trials), so
that the variants' shared attempt 0 is made once (:func:`ise.planning.replanner.run_trials`). Jobs
run on a local process pool (`evaluate.backend: local`) or as Ray tasks (`ray`); either way the
driver writes the results, so the files and MLflow runs do not depend on the backend.

Finished trials are appended, one JSON line each, to ``<state>/<variant>/<task>.jsonl`` (``data/eval``):
a killed run continues from its last finished trial. Each (variant, task) has an MLflow parent run
(its id kept beside the JSONL, so a resumed run logs into the same parent) with a child run per trial;
the first ``gif_trials`` trials carry GIFs of every attempt (candidates | execution, the selected
candidate framed in green). The aggregate goes to ``reports/eval/<variant>/<task>.json`` (design §7).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import multiprocessing as mp
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.action import CALIBRATION_PATH, load_calibration
from ise.baselines.policy import build_latent_embedding, build_policy_context, run_policy_trial
from ise.constants import ISE_LATENTS, SECONDS_COMPONENTS
from ise.data.datamodule import model_states, resize_video, to_model
from ise.data.embeddings import load_embeddings
from ise.data.index import load_frames, read_index
from ise.encoders import make_encoder, subsample_indices
from ise.envs import make_env
from ise.envs.calibration import eval_hidden
from ise.eval.metrics import replans_summary, time_to_success
from ise.eval.paper import EXECUTE_SECONDS  # the cost of a failed execution in the time to first success
from ise.planning.memo import Memo
from ise.planning.planner import load_planner
from ise.planning.rejection import make_kernel
from ise.planning.replanner import TaskContext, run_trials, variant
from ise.planning.retrieval import Retriever, layout_mask_signatures
from ise.jsonl import read_jsonl
from ise.tracking import end_killed, ensure_experiment, flatten, runs_url, tracking_uri

log = logging.getLogger(__name__)
COMPONENTS = SECONDS_COMPONENTS
# encode, policy: the bc / cql variants (ise/baselines/policy.py), which decide without a video plan

_WORKER: dict = {}  # per-process: paths, params, and the lazily built TaskContexts


@dataclasses.dataclass(frozen=True)
class Job:
    """Trial ``trial`` of ``task`` for ``variants`` (seed and θ follow from the trial index)."""

    task: str
    trial: int
    seed: int
    variants: tuple[str, ...]
    record: bool


def _init_worker(paths: dict, eval_params, action_params) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import cv2
    import torch

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    cv2.setNumThreads(1)
    _WORKER.update(paths=paths, p=eval_params, action=action_params, ctx={})


def build_context(task: str, paths: dict, p, action_params, planner=None):
    """The TaskContext of ``task``: env, planner, retriever over the training videos, state vectors.
    ``paths["calibration"]``, where given: the Action Module's constants (else the committed ones)."""
    planner = planner or load_planner(paths["models"], p.upsample, p.sampler(), first_noise=p.first_frame_noise)
    data = planner.module.hparams.get("data") or {}
    encoder_name = data.get("encoder", "pixels")
    emb = load_embeddings(Path(paths["embeddings"]) / encoder_name / f"{task}.npz")
    index = read_index(Path(paths["raw"]) / "index.parquet")
    rows = index[index["task"] == task].reset_index(drop=True)
    keys = rows["key"].to_numpy().astype(str)
    if len(keys) != len(emb["keys"]) or (keys != emb["keys"].astype(str)).any():
        raise ValueError(f"{paths['embeddings']}/{encoder_name}/{task}.npz does not match {paths['raw']}/index.parquet: "
                         "run `dvc repro encode`")
    states = model_states(emb, planner.state_kind)
    encoder = make_encoder(encoder_name, weights=paths.get("weights"))
    retriever = Retriever(emb, encoder, states)
    env = make_env(task, background=p.background, appearance=p.appearance)
    if p.match_layout and p.layout_distance == "object":
        retriever.set_layout_masks(layout_mask_signatures(env, rows, emb["object_ids"]))
    canon = rows[rows["key"].isin(set(emb["canonical_key"].astype(str)))]
    frames = load_frames(canon, Path(paths["raw"]))
    canonical_videos = np.stack([
        to_model(resize_video(frames[k][subsample_indices(len(frames[k]), 8)], planner.resolution)).numpy()
        for k in emb["canonical_key"].astype(str)])
    kernel = make_kernel(p.reject_kernel, retriever, p.reject_weights, p.mask_dilate)
    memo = Memo(paths["memo"], paths["memo_namespace"]) if paths.get("memo") else None
    # the -ISE variants' beliefs: the latent-context policy's latent mapped onto these state vectors
    latents = {name: build_latent_embedding(ISE_LATENTS[name], task, paths, rows, states)
               for name in p.variants if name in ISE_LATENTS}
    return TaskContext(task, env, planner, retriever, states, canonical_videos, action_params, kernel,
                       calibration=load_calibration(paths.get("calibration")), memo=memo, latents=latents)


def run_job(job: Job) -> dict:
    """Run ``job`` in this worker (contexts built on first use): {"job", "trials": variant → result}."""
    w = _WORKER
    p = w["p"]
    trials: dict[str, dict] = {}
    # bc / cql: the trained policy picks each guess; no video model (ise.baselines.policy)
    policies = [name for name in job.variants if variant(name, p.n_candidates).select == "policy"]
    if policies:
        for name in policies:
            if (name, job.task) not in w.setdefault("policy_ctx", {}):
                w["policy_ctx"][(name, job.task)] = build_policy_context(name, job.task, w["paths"], background=p.background,
                                                                                appearance=p.appearance)
            trials[name] = run_policy_trial(w["policy_ctx"][(name, job.task)], p, job.seed,
                                            eval_hidden(job.task, job.seed), job.record)
    plans = [variant(name, p.n_candidates) for name in job.variants if name not in policies]
    if plans:
        if job.task not in w["ctx"]:
            planner = next(iter(w["ctx"].values())).planner if w["ctx"] else None
            w["ctx"][job.task] = build_context(job.task, w["paths"], p, w["action"], planner)
        trials.update(run_trials(w["ctx"][job.task], plans, p, job.seed, eval_hidden(job.task, job.seed), job.record))
    for t in trials.values():
        t["trial"] = job.trial
    return {"job": job, "trials": trials}


def _ray_job(init: tuple, job: Job) -> dict:
    if _WORKER.get("init") != init:  # a fresh Ray worker process (or another evaluation's params)
        _init_worker(*init)
        _WORKER["init"] = init
    return run_job(job)


def _run_local(jobs: list[Job], workers: int, init: tuple) -> Iterator[dict]:
    if not jobs:  # every trial finished (a resumed run, a sweep point that reuses evaluate's): no pool to start
        return
    # at most one process per job: each spawned worker imports torch, lightning and MuJoCo anew (seconds)
    with mp.get_context("spawn").Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=init) as pool:
        yield from pool.imap_unordered(run_job, jobs)


def _run_ray(jobs: list[Job], p, init: tuple) -> Iterator[dict]:
    """One Ray task per job on the cluster at ``p.ray_address`` (None: a local instance of ``p.workers`` CPUs)."""
    if not jobs:  # nothing pending: no Ray instance to start
        return
    try:
        import ray
    except ImportError as e:
        raise ImportError("evaluate.backend: ray needs Ray: pip install 'ise[ray]' (or set evaluate.backend: local)") from e

    started = not ray.is_initialized()
    if started:
        env_vars = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        local = {} if p.ray_address else {"num_cpus": p.workers, "object_store_memory": 256 * 1024**2}
        ray.init(address=p.ray_address, include_dashboard=False, runtime_env={"env_vars": env_vars}, **local)
    try:
        remote = ray.remote(num_cpus=1)(_ray_job)
        init_ref = ray.put(init)
        pending = [remote.remote(init_ref, job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()


def summarise(trials: list[dict], max_attempts: int) -> dict:
    """The per-(variant, task) report of design §7 from the finished trials (in trial order)."""
    s = replans_summary([t["replans"] for t in trials], [t["solved"] for t in trials], max_attempts)
    attempts = [a for t in trials for a in t["attempts"]]
    s["seconds_per_replan"] = {c: float(np.mean([a["seconds"].get(c, 0.0) for a in attempts])) for c in COMPONENTS}
    s["seconds_per_trial"] = float(np.mean([sum(a["seconds"]["total"] + a["seconds"]["execute"]
                                                 for a in t["attempts"]) for t in trials]))
    s["n_attempts"] = len(attempts)
    # attempts whose plans / execution came from the memo (ise.planning.memo), and the candidates that did:
    # their seconds are the computation's
    s["memo_hits"] = {kind: sum(kind in a.get("memo", ()) for a in attempts) for kind in ("plan", "act")}
    s["memo_hits"]["candidates"] = int(sum(a.get("memo_plans", 0) for a in attempts))
    s["seeds"] = [int(t["seed"]) for t in trials]
    tts = time_to_success([sum(a["seconds"]["total"] for a in t["attempts"]) for t in trials],
                          [sum(not a["success"] for a in t["attempts"]) for t in trials], EXECUTE_SECONDS)
    s["time_to_success"] = [float(x) for x in tts]
    s["time_to_success_mean"] = float(tts.mean())
    s["time_to_success_sem"] = float(tts.std(ddof=1) / np.sqrt(len(tts))) if len(tts) > 1 else 0.0
    s["execute_seconds"] = EXECUTE_SECONDS
    # how close the decoded guesses came to the correct one (θ is used here, for the record only)
    first, later = [a for a in attempts if a["attempt"] == 0], [a for a in attempts if a["attempt"] > 0]
    for name, group in (("first_attempt", first), ("later_attempts", later)):
        if not group:
            continue
        if "guess_error" in group[0]:
            s[f"abs_guess_error_{name}"] = float(np.mean([abs(a["guess_error"]) for a in group]))
        else:
            s[f"guess_correct_{name}"] = float(np.mean([a["guess_correct"] for a in group]))
    return s


def _gif(video: dict, path: Path) -> Path:
    """One attempt: candidate plans side by side, then the execution; the selected plan framed green.
    Without plans (``candidates`` None: the bc / cql policies) the execution alone."""
    import imageio.v2 as imageio

    if video["candidates"] is None:
        imageio.mimsave(path, list(video["execution"]), duration=0.3, loop=0)
        return path
    cands = video["candidates"].copy()
    sel = cands[video["selected"]]
    sel[:, :3], sel[:, -3:], sel[:, :, :3], sel[:, :, -3:] = (0, 200, 0), (0, 200, 0), (0, 200, 0), (0, 200, 0)
    ex = video["execution"][subsample_indices(len(video["execution"]), cands.shape[1])]
    grid = np.concatenate([*cands, ex], axis=2)
    imageio.mimsave(path, list(grid), duration=0.3, loop=0)
    return path


class _Group:
    """Resumable state and MLflow runs of one (variant, task)."""

    def __init__(self, state_dir: Path, name: str, task: str, p, client, experiment_id: str,
                 tags: dict[str, str] | None = None):
        self.tags = {**(tags or {}), "variant": name, "task": task}
        self.label = "/".join([*(f"{v}" for k, v in (tags or {}).items() if k in ("sweep", "point")), name, task])
        self.dir = state_dir / name
        self.dir.mkdir(parents=True, exist_ok=True)
        self.jsonl, self.name, self.task, self.client = self.dir / f"{task}.jsonl", name, task, client
        self.done = {t["trial"]: t for t in read_jsonl(self.jsonl)}  # a line cut by a kill: that trial reruns
        run_file = self.dir / f"{task}.mlflow_run_id"
        if run_file.exists():  # resumed: the parent already has its params (MLflow params are immutable)
            self.parent = run_file.read_text().strip()
        else:
            from mlflow.entities import Param

            self.parent = client.create_run(experiment_id, run_name=self.label, tags=self.tags).info.run_id
            client.log_batch(self.parent, params=[Param(k, str(v)) for k, v in
                                                  flatten({"evaluate": p.model_dump()}, sep=".").items()])
            run_file.write_text(self.parent + "\n")
        self.experiment_id = experiment_id

    def add(self, t: dict) -> None:
        videos = t.pop("videos", [])
        with self.jsonl.open("a") as f:
            f.write(json.dumps(t, sort_keys=True) + "\n")
        self.done[t["trial"]] = t
        child = self.client.create_run(self.experiment_id, run_name=f"{self.label}/trial{t['trial']:03d}",
                                       tags={"mlflow.parentRunId": self.parent, **self.tags}).info.run_id
        from mlflow.entities import Metric, Param

        params = [Param("seed", str(t["seed"])), Param("hidden", str(t["hidden"]))]
        metrics = [Metric("replans", t["replans"], 0, 0), Metric("solved", float(t["solved"]), 0, 0)]
        for a in t["attempts"]:
            metrics.append(Metric("success", float(a["success"]), 0, a["attempt"]))
            if isinstance(a["guess"], (int, float)):
                metrics.append(Metric("guess", float(a["guess"]), 0, a["attempt"]))
            metrics += [Metric(f"seconds/{k}", float(v), 0, a["attempt"]) for k, v in a["seconds"].items()]
        self.client.log_batch(child, metrics=metrics, params=params)
        self.client.log_text(child, json.dumps(t, indent=1, sort_keys=True), "trial.json")
        with tempfile.TemporaryDirectory() as tmp:
            for a, video in enumerate(videos):
                self.client.log_artifact(child, str(_gif(video, Path(tmp) / f"attempt{a:02d}.gif")), "gifs")
        self.client.set_terminated(child)

    def finish(self, s: dict, path: Path) -> None:
        """Log the aggregate ``s`` (written to ``path``) to the parent run and close it."""
        from mlflow.entities import Metric

        flat = {"replans_mean": s["replans_mean"], "replans_sem": s["replans_sem"],
                "success_rate": s["success_rate"], "unsolved": s["unsolved"], "n_trials": s["n_trials"],
                "time_to_success_mean": s["time_to_success_mean"],
                **{f"seconds_per_replan/{k}": v for k, v in s["seconds_per_replan"].items()}}
        metrics = [Metric(k, float(v), 0, 0) for k, v in flat.items()]
        metrics += [Metric("success_within_k", float(v), 0, k) for k, v in enumerate(s["success_within_k"])]
        self.client.log_batch(self.parent, metrics=metrics)
        self.client.log_artifact(self.parent, str(path))
        self.client.set_terminated(self.parent)


def plan_jobs(p, done: dict[tuple[str, str], set[int]]) -> list[Job]:
    """The pending jobs, task by task and trial by trial: trial i of a task for every variant that runs
    it (i < its T) and has not finished it (``done``: (variant, task) → finished trial indices)."""
    jobs = []
    for task in p.tasks:
        for i in range(max(p.trials_of(v) for v in p.variants)):
            names = tuple(v for v in p.variants if i < p.trials_of(v) and i not in done.get((v, task), ()))
            if names:
                jobs.append(Job(task, i, p.seed_start + i, names, i < p.gif_trials))
    return jobs


def evaluate_all(p, action_params, paths: dict, state_dir: Path, out_dir: Path,
                 tags: dict[str, str] | None = None) -> dict:
    """Run every pending trial of ``p.variants`` × ``p.tasks``; write and return the summaries.
    ``tags`` go on every MLflow run (a sweep point's: ``sweep``, ``point``; they also prefix run names)."""
    from mlflow.tracking import MlflowClient

    uri = tracking_uri()
    client = MlflowClient(tracking_uri=uri)
    exp_id = ensure_experiment(p.mlflow_experiment, uri)
    for name in p.variants:
        variant(name)  # an unknown variant fails before any trial runs
    groups = {(name, task): _Group(state_dir, name, task, p, client, exp_id, tags)
              for task in p.tasks for name in p.variants}
    jobs = plan_jobs(p, {k: set(g.done) for k, g in groups.items()})
    total = sum(p.trials_of(name) for name in p.variants) * len(p.tasks)
    init = (paths, p, action_params)
    results = _run_local(jobs, p.workers, init) if p.backend == "local" else _run_ray(jobs, p, init)
    log.info("MLflow runs: %s", runs_url(exp_id))
    try:
        with tqdm(total=total, initial=total - sum(len(j.variants) for j in jobs), desc="evaluate",
                  unit="trial") as bar:
            for res in results:
                job = res["job"]
                for name, t in res["trials"].items():
                    groups[(name, job.task)].add(t)
                bar.update(len(res["trials"]))
                bar.set_postfix(task=job.task, trial=job.trial)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the finished trials are kept; the open parents end KILLED
        end_killed([g.parent for g in groups.values()], uri)
        raise
    summaries: dict = {}
    calibration_sha1 = hashlib.sha1(Path(paths.get("calibration") or CALIBRATION_PATH).read_bytes()).hexdigest()
    for task in p.tasks:
        for name in p.variants:
            g = groups[(name, task)]
            trials = [g.done[i] for i in range(p.trials_of(name))]
            s = summarise(trials, p.max_attempts)
            s.update(variant=name, task=task, n_candidates=variant(name, p.n_candidates).n)
            if variant(name).select != "policy":  # what decoded its plans: results under another one do not pair
                s["action_calibration_sha1"] = calibration_sha1
            path = out_dir / name / f"{task}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(s, indent=1, sort_keys=True) + "\n")
            g.finish(s, path)
            summaries.setdefault(name, {})[task] = s
            log.info("%s/%s: replans %.2f ± %.2f, solved %.2f (%d trials)", name, task, s["replans_mean"],
                     s["replans_sem"], s["success_rate"], s["n_trials"])
    return summaries
