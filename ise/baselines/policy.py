"""A trained policy in the evaluation's closed loop: the `bc` and `cql` variants, and the latent-context
`pearl_ac` and `hipmdp_ac` (:mod:`ise.baselines.latent`), which read every earlier attempt, not only the latest.

A trial is the one of :func:`ise.planning.replanner.run_trial` with the video plan replaced by the
policy: the same reset from the trial's seed and θ, the same first frame, the same scripted rollout of
the guess (16 frames, of which the 8 the history feature reads are rendered), the same failure bookkeeping and per-attempt record, and the same belief
update: after a failure the interaction video is encoded with the encoder E and the encode stage's PCA
exactly as the Retrieval Module encodes its query (``Retriever.features``), and that feature is the
next observation's history (see :mod:`ise.baselines.dataset` for the observation layout). The policy
is deterministic (d3rlpy's greedy ``predict``), so a trial depends only on its seed and θ.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from pathlib import Path

import numpy as np

from ise.baselines import LATENT_ALGOS, train_hint
from ise.baselines.dataset import ObservationSpec, action_to_guess
from ise.baselines.latent import fit_latent_map
from ise.baselines.train import load_trained
from ise.data.embeddings import load_embeddings
from ise.encoders import make_encoder, subsample_indices
from ise.envs import make_env, oracle_guess, rollout
from ise.planning.retrieval import Retriever

EXECUTION_FRAMES = 16
"""Frames of an execution video, as the video variants' (``ise.planning.step.EXECUTION_FRAMES``)."""


@dataclasses.dataclass
class PolicyContext:
    """What a policy trial of one (algo, task) needs."""

    algo: str
    task: str
    env: object
    model: object  # the d3rlpy algorithm (predict), or a LatentPolicy (pearl_ac / hipmdp_ac)
    spec: ObservationSpec
    encoder: object  # E, for the first frame
    retriever: object  # ise.planning.retrieval.Retriever: only its query encoding (features) is used

    def frame_feature(self, rgb: np.ndarray) -> np.ndarray:
        """E(first frame) (D,) from the uint8 (H, W, 3) frame."""
        f = self.encoder.encode_frames(rgb[None])[0]
        if f.shape != self.spec.frame_mean.shape:
            raise ValueError(f"first-frame feature has shape {f.shape}, the {self.algo} policy of {self.task} was "
                             f"trained on {self.spec.frame_mean.shape}: {train_hint(self.algo)}")
        return f

    def history(self, video: np.ndarray) -> np.ndarray:
        """The latest failed interaction (T, H, W, 3) uint8 → its PCA feature (k,), as retrieval's query."""
        return self.retriever.features(video[None])[0]

    def act(self, frame_feature: np.ndarray, past: list[tuple]) -> dict:
        """The policy's guess given the earlier attempts ``past`` = [(guess, video PCA feature)], all
        failures: guess, raw output, whether it was clipped. bc / cql read the latest failure's feature
        only; the latent-context policies (:class:`ise.baselines.latent.LatentPolicy`) every attempt's."""
        if self.algo in LATENT_ALGOS:
            return self.model.act(frame_feature, past)
        obs = self.spec.observation(frame_feature, past[-1][1] if past else None)[None]
        raw = np.asarray(self.model.predict(obs))[0]
        guess, clipped = action_to_guess(self.task, raw)
        return {"guess": guess, "policy_output": float(np.asarray(raw).reshape(-1)[0]), "clipped": bool(clipped)}


def _load_policy(algo: str, task: str, paths: dict, device: str = "cpu") -> tuple:
    """The trained policy of (algo, task), its observation spec, its embeddings, encoder and query encoding."""
    model, spec, meta = load_trained(Path(paths["baselines"]), algo, task, device)
    emb_path = Path(paths["embeddings"]) / spec.encoder / f"{task}.npz"
    emb = load_embeddings(emb_path)
    if hashlib.sha1(emb_path.read_bytes()).hexdigest() != meta["emb_sha1"]:
        raise ValueError(f"{emb_path} changed since the {algo} policy of {task} was trained: {train_hint(algo)}")
    encoder = make_encoder(spec.encoder, weights=None if spec.encoder == "pixels" else paths.get("weights"))
    retriever = Retriever(emb, encoder, np.asarray(emb["canonical_pca"]), n_frames=spec.n_frames)
    return model, spec, emb, encoder, retriever


def build_policy_context(algo: str, task: str, paths: dict, device: str = "cpu",
                         background: str = "plain", appearance: str = "default") -> PolicyContext:
    """Load the trained policy of (algo, task) from ``paths["baselines"]`` with its encoder and PCA, and
    the task's env on ``background`` and in ``appearance`` (:data:`ise.constants.BACKGROUNDS`, ``APPEARANCES``).

    Raises:
        FileNotFoundError: the policy or the embeddings are missing (the message names the stage to run).
        ValueError: the embeddings changed since the policy was trained.
    """
    model, spec, _, encoder, retriever = _load_policy(algo, task, paths, device)
    return PolicyContext(algo, task, make_env(task, background=background, appearance=appearance), model, spec, encoder, retriever)


def build_latent_embedding(algo: str, task: str, paths: dict, rows, states: np.ndarray, device: str = "cpu"):
    """-ISE's belief for (algo, task): the trained latent-context policy (pearl_ac / hipmdp_ac) and its
    latent → state-embedding map fitted on the training objects (:func:`ise.baselines.latent.fit_latent_map`;
    ``rows``: the task's index rows, ``states``: the planner's state vectors per object of the policy's
    embeddings). Raises as :func:`build_policy_context`, and ValueError for a policy without a latent."""
    if algo not in LATENT_ALGOS:
        raise ValueError(f"{algo!r} has no latent to condition a planner on: choose one of {list(LATENT_ALGOS)}")
    model, spec, emb, encoder, retriever = _load_policy(algo, task, paths, device)
    if len(states) != len(emb["object_ids"]):
        raise ValueError(f"{len(states)} state vectors for the {len(emb['object_ids'])} objects of the {algo} "
                         f"policy's embeddings ({spec.encoder}): the planner and the policy must share an encoder")
    fitted = fit_latent_map(model, rows, emb, states)
    fitted.encoder, fitted.retriever = encoder, retriever
    return fitted


def run_policy_trial(ctx: PolicyContext, p, seed: int, hidden, record: bool = False) -> dict:
    """One trial of the policy: up to ``p.max_attempts`` attempts on the scene of ``seed`` with hidden θ.

    Returns the dict of :func:`ise.planning.replanner.run_trial` (seed, hidden, solved, replans,
    attempts with guess, success, seconds by component and the guess's error, videos with ``record``);
    per attempt also the policy's raw output and whether it was clipped to the guess range. Seconds:
    ``encode`` (E and PCA: the first frame at attempt 0, the latest failure after), ``policy``
    (the network), ``execute`` (the rollout); ``total`` is the deciding time, execution left out.
    """
    env = ctx.env
    oracle = oracle_guess(ctx.task, hidden)  # for the record only: the policy never reads θ or the oracle
    env.reset(seed=seed, options={"hidden": hidden})
    t0 = time.perf_counter()
    first = ctx.frame_feature(env.observe("object")["rgb"])
    first_seconds = time.perf_counter() - t0
    past: list[tuple] = []  # (guess, PCA feature of its video) of every failed attempt so far
    pending = None  # the latest failure's video, encoded at the next decision (timed there)
    attempts, videos = [], []
    # only the frames the history feature reads (all 16 for the GIFs of recorded trials)
    keep = None if record else subsample_indices(EXECUTION_FRAMES, ctx.spec.n_frames)
    solved_at = None
    for attempt in range(p.max_attempts):
        sec = {"encode": first_seconds if attempt == 0 else 0.0}
        t0 = time.perf_counter()
        if pending is not None:
            past.append((pending[0], ctx.history(pending[1])))
        sec["encode"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        decision = ctx.act(first, past)
        sec["policy"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        env.reset(seed=seed, options={"hidden": hidden})
        # a success's video is read by nothing (unless recorded): not rendered
        ro = rollout(env, decision["guess"], n_frames=EXECUTION_FRAMES, keep=keep,
                     keep_on_success=None if record else [])
        sec["execute"] = time.perf_counter() - t0
        sec["total"] = sum(x for k, x in sec.items() if k != "execute")
        info = {"attempt": attempt, "guess": _py(decision["guess"]), "success": bool(ro.success), "n_candidates": 1,
                "picked": 0, "policy_output": decision["policy_output"], "clipped": decision["clipped"],
                "seconds": sec}
        if isinstance(oracle, str):
            info["guess_correct"] = decision["guess"] == oracle
        else:
            info["guess_error"] = float(decision["guess"]) - float(oracle)
        attempts.append(info)
        if record:
            videos.append({"candidates": None, "selected": 0, "execution": ro.frames})
        if ro.success:
            solved_at = attempt
            break
        pending = (decision["guess"], ro.frames)
    return {"seed": seed, "hidden": _py(hidden), "solved": solved_at is not None,
            "replans": solved_at if solved_at is not None else p.max_attempts - 1,
            "attempts": attempts, "videos": videos}


def _py(x):
    """numpy scalars → plain Python (JSON)."""
    return x.item() if hasattr(x, "item") else x
