"""The replanning loop of design §2 for one trial, and the method variants it runs.

Per attempt: generate candidates (attempt 0: one plan with the null embedding; later: n plans, each
conditioned on an embedding from retrieval or refinement, or the null one), select one (rejection
against the failed-plan buffer B_P, attraction to the best retrieved success video, or the only
candidate), decode it with the Action Module, execute the scripted controller in the real scene; on
failure append the plan to B_P and the interaction video to B_I, then update the belief from B_I.

Replans until success (design §5) is the index of the successful attempt; an unsolved trial counts as
M − 1 and is flagged unsolved.

:func:`run_trials` runs several variants on the same trial (seed, θ). Their attempt 0 is the same
computation (one plan with the null embedding from the noise of (seed, 0), nothing selected, no
belief yet), so it is made once and shared; each variant then continues on its own. Executions render
only the frames something reads (:mod:`ise.planning.step`): the 8 that retrieval, refinement and the
GIFs subsample, and none for a variant whose belief reads no interaction video. Plans are not
batched across variants or candidates: a sample's output depends on the batch it is computed in
(oneDNN picks other kernels for batch 1 than for 2 or more; under bf16 the plans differ visibly), so
each candidate is sampled alone (:meth:`ise.planning.planner.Planner.sample`) and only the executed one
is super-resolved: candidate i is then the same plan in every variant and sweep point that reaches the
same history, which the memo (:mod:`ise.planning.memo`) uses.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
import torch

from ise.constants import task_index
from ise.envs import oracle_guess
from ise.planning.planner import autocast
from ise.planning.refine import gaussian_init, refine_embeddings
from ise.planning.rejection import attract, reject
from ise.planning.step import act, observe


@dataclasses.dataclass(frozen=True)
class Variant:
    """A method variant of design §2's table."""

    name: str
    n: int  # candidates per replan (after the first attempt)
    belief: str  # "retrieval" | "posterior" (retrieval from every failure) | "refine" | "none" (null embedding) | "latest_failure" (its PCA feature) | "context" (all earlier attempts) | "latent" (a latent-context baseline's latent, mapped)
    select: str  # "reject" | "attract" | "first" | "policy" (bc / cql: no plan, see ise/baselines/policy.py)

    @property
    def reads_interactions(self) -> bool:
        """Whether its belief update reads the failed interaction videos B_I."""
        return self.belief in ("retrieval", "posterior", "refine", "latent")


VARIANTS: dict[str, tuple[str, str]] = {
    "avdc": ("none", "first"),
    "ours": ("retrieval", "reject"),
    "ours_refine": ("refine", "reject"),
    "ours_no_retrieval": ("none", "reject"),
    "ours_no_rejection": ("retrieval", "first"),
    "attract": ("retrieval", "attract"),
    # an extension: retrieval reads every failed interaction of the trial as evidence on θ
    # (ise.planning.retrieval.posterior_probs), the paper's only the latest one
    "ours_posterior": ("posterior", "reject"),
    # the baselines of Table 1: a trained policy maps (first frame, latest failed interaction) to the guess
    "bc": ("latest_failure", "policy"),
    "cql": ("latest_failure", "policy"),
    # the latent-context baselines (issue 25): a trained policy on (first frame, latent of every earlier attempt)
    "pearl_ac": ("context", "policy"),
    "hipmdp_ac": ("context", "policy"),
    # their -ISE forms (the paper's PEARL-ISE, HiP-MDP-ISE): ISE with that latent, mapped into the
    # state-embedding space, in place of the Retrieval Module (ise.baselines.latent.LatentEmbedding)
    "pearl_ise": ("latent", "reject"),
    "hipmdp_ise": ("latent", "reject"),
}
"""Variant → (belief, select); those that select among candidates use n_candidates, the others 1."""


def variant(name: str, n_candidates: int = 2) -> Variant:
    """The variant ``name`` with ``n_candidates`` for those that choose among candidates."""
    if name not in VARIANTS:
        raise ValueError(f"unknown variant {name!r}: choose from {sorted(VARIANTS)}")
    belief, select = VARIANTS[name]
    return Variant(name, n_candidates if select in ("reject", "attract") else 1, belief, select)


@dataclasses.dataclass
class TaskContext:
    """What a trial of one task needs: env, planner, retriever, state vectors, decoding settings."""

    task: str
    env: object
    planner: object
    retriever: object
    states: np.ndarray  # (objects, D) canonical state vectors in the model's space
    canonical_videos: np.ndarray  # (objects, 8, 3, r, r) float: each object's canonical success clip
    action_params: object
    kernel: object  # rejection / attraction kernel over float videos
    calibration: dict | None = None  # the Action Module's constants (None: loaded at each decode)
    memo: object = None  # ise.planning.memo.Memo shared with other runs of the same setting, or None
    latents: dict | None = None  # -ISE variant name → its LatentEmbedding (ise.baselines.latent), where run


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence(list(parts)).generate_state(1)[0])


@dataclasses.dataclass
class _Attempt:
    """One executed attempt: its record (``info``), the candidates, the one picked, the planner's output
    and the executed Step."""

    info: dict
    candidates: np.ndarray  # (n, 8, 3, r, r) float plans at the diffusion resolution
    pick: int
    frames: np.ndarray | None  # (n, 8, H, W, 3) uint8 every candidate super-resolved (recorded attempts only)
    step: object  # ise.planning.step.Step


class _Trial:
    """One variant's state within a trial: buffers B_P and B_I, its attempts, its recorded videos."""

    def __init__(self, v: Variant):
        self.v = v
        self.failed_plans, self.failed_videos, self.failed_clips = [], [], []
        self.failed_context: list[tuple] = []  # "latent": (guess, the policy's feature of the video) per failure
        self.frame_feature = None  # "latent": the policy's feature of the trial's first frame, computed once
        self.attempts, self.videos = [], []
        self.solved_at = None

    def add(self, ctx: TaskContext, attempt: int, a: _Attempt, record: bool) -> None:
        """Book an executed attempt: its record, and on failure the buffers the next belief reads."""
        self.attempts.append(a.info)
        if record:
            self.videos.append({"candidates": a.frames, "selected": a.pick, "execution": a.step.rollout.frames})
        if a.step.rollout.success:
            self.solved_at = attempt
            return
        self.failed_plans.append(a.candidates[a.pick])
        if self.v.belief in ("retrieval", "posterior"):
            self.failed_videos.append(a.step.rollout.frames)
        elif self.v.belief == "refine":
            self.failed_clips.append(ctx.planner.to_model_video(a.step.rollout.frames))
        elif self.v.belief == "latent":
            self.failed_context.append((a.step.guess, latent_of(ctx, self.v).history(a.step.rollout.frames)))

    def result(self, seed: int, hidden, max_attempts: int) -> dict:
        return {"seed": seed, "hidden": _py(hidden), "solved": self.solved_at is not None,
                "replans": self.solved_at if self.solved_at is not None else max_attempts - 1,
                "attempts": self.attempts, "videos": self.videos}


def _belief(ctx: TaskContext, scene, p, seed: int, k: int, t: _Trial, n: int, rng, sec: dict,
            info: dict) -> tuple[np.ndarray | None, int | None]:
    """The n state vectors variant ``t.v`` conditions attempt k on (None: the null embedding), and the
    best retrieved object's row (for attraction); seconds and retrieval / refinement facts into sec, info."""
    if t.v.belief in ("retrieval", "posterior"):
        t0 = time.perf_counter()
        every = t.v.belief == "posterior" or p.retrieval_query == "all"
        query = np.stack(t.failed_videos if every else t.failed_videos[-1:])
        got = ctx.retriever.sample(query, n, p.tau, rng, scene.rgb if p.match_layout else None, scene.mask,
                                   combine="posterior" if t.v.belief == "posterior" else "mean")
        info["retrieved_hidden"] = [_py(h) for h in got["hidden"]]
        sec["retrieve"] = time.perf_counter() - t0
        return got["states"], got["best_object_row"]
    if t.v.belief == "refine":
        t0 = time.perf_counter()
        init = gaussian_init(ctx.states, 1 if p.refine_shared else n, rng)
        clips = torch.stack(t.failed_clips[-1:] if p.retrieval_query == "latest" else t.failed_clips)
        with autocast(ctx.planner.bf16):
            states, losses = refine_embeddings(ctx.planner.module, clips, task_index(ctx.task), init,
                                               p.refine_steps, p.refine_lr, p.refine_batch,
                                               torch.Generator().manual_seed(_seed(seed, k, 2)), net=ctx.planner.net)
        if p.refine_shared:  # every candidate is conditioned on the one refined embedding
            states = np.repeat(states, n, axis=0)
        info["refine_loss"] = [losses[0], losses[-1]] if losses else []
        sec["refine"] = time.perf_counter() - t0
        return states, None
    if t.v.belief == "latent":  # every candidate conditioned on the one mapped latent (they differ by noise)
        t0 = time.perf_counter()
        lat = latent_of(ctx, t.v)
        if t.frame_feature is None:
            t.frame_feature = lat.frame_feature(scene.rgb)
        state = lat.embed(t.frame_feature, t.failed_context)
        sec["retrieve"] = time.perf_counter() - t0
        return np.repeat(state[None], n, axis=0), None
    return None, None


def latent_of(ctx: TaskContext, v: Variant):
    """The LatentEmbedding of -ISE variant ``v`` in ``ctx``, with a clear error where it was not built."""
    got = (ctx.latents or {}).get(v.name)
    if got is None:
        raise ValueError(f"variant {v.name!r} needs its latent map in TaskContext.latents (built by "
                         "ise.baselines.policy.build_latent_embedding from the trained latent-context policy)")
    return got


def _select(ctx: TaskContext, scene, v: Variant, cand: np.ndarray, t: _Trial, target_row, has_states: bool,
            info: dict) -> int:
    """The candidate variant v executes: rejection against B_P, attraction to the target, or the first."""
    kernel = ctx.kernel.for_scene(scene) if hasattr(ctx.kernel, "for_scene") else ctx.kernel
    if v.select == "reject" and len(cand) > 1:
        pick, score = reject(cand, t.failed_plans, kernel)
        info["reject_score"] = [float(x) for x in score]
        return pick
    if v.select == "attract" and len(cand) > 1 and has_states:
        pick, score = attract(cand, ctx.canonical_videos[target_row], kernel)
        info["attract_distance"] = [float(x) for x in score]
        return pick
    return 0


def _attempt(ctx: TaskContext, scene, p, seed: int, oracle, record: bool, reads_interactions: bool,
             v: Variant | None, k: int, t: _Trial | None) -> _Attempt:
    """Attempt k of variant v (v None: attempt 0, the same for every variant): belief, plans, selection,
    decoding and execution, with seconds by component. ``record``: keep every candidate super-resolved
    (GIFs); ``reads_interactions``: some variant reads this attempt's video (see :func:`_frames`)."""
    frames_to_render = _frames(record, reads_interactions)
    sec: dict = defaultdict(float)
    info: dict = {"attempt": k}
    n, states, target_row = (1 if k == 0 else v.n), None, None
    if k > 0:
        states, target_row = _belief(ctx, scene, p, seed, k, t, n, np.random.default_rng(_seed(seed, k, 1)), sec, info)
    task = task_index(ctx.task)
    if ctx.memo is not None:
        low, sec["sampler"] = ctx.memo.sample(ctx.planner, scene.rgb, task, states, n, _seed(seed, k, 0), info)
    else:
        low, sec["sampler"] = ctx.planner.stack(ctx.planner.sample(scene.rgb, task, states, n, _seed(seed, k, 0)))
    t0 = time.perf_counter()
    cand = low.numpy()
    pick = _select(ctx, scene, v, cand, t, target_row, states is not None, info) if k > 0 else 0
    sec["reject"] = time.perf_counter() - t0
    # only the executed candidate is super-resolved (alone, as it was sampled); a recorded attempt's GIF
    # shows every candidate, super-resolved outside the timing
    up = ctx.planner.upsample(low[pick:pick + 1], scene.rgb, sec["sampler"])
    sec["upsample"] = up["seconds"]["upsample"]
    plan = up["frames"][0]
    frames = None
    if record:
        frames = np.concatenate([up["frames"] if i == pick else ctx.planner.upsample(low[i:i + 1], scene.rgb, 0.0)["frames"]
                                 for i in range(n)])

    def execute():
        return act(ctx.env, scene, plan, ctx.action_params, frames_to_render, calibration=ctx.calibration)

    step = execute() if ctx.memo is None else ctx.memo.act(execute, scene, plan, frames_to_render, info)
    sec.update(step.seconds)
    sec["total"] = sum(x for c, x in sec.items() if c != "execute")  # planning time per replan
    info.update({"guess": _py(step.guess), "success": bool(step.rollout.success), "n_candidates": n,
                 "picked": pick, "seconds": dict(sec)})
    if isinstance(oracle, str):
        info["guess_correct"] = step.guess == oracle
    else:
        info["guess_error"] = float(step.guess) - float(oracle)
    return _Attempt(info, cand, pick, frames, step)


def _frames(record: bool, reads_interactions: bool) -> str:
    """Which execution frames to render: GIFs read every attempt's, retrieval and refinement a failure's."""
    return "read" if record else ("failed" if reads_interactions else "none")


def run_trials(ctx: TaskContext, variants: Sequence[Variant], p, seed: int, hidden, record: bool = False
               ) -> dict[str, dict]:
    """One trial per variant: up to ``p.max_attempts`` attempts on the scene of ``seed`` with hidden θ.

    The sampler noise, retrieval samples and refinement inits are seeded by (seed, attempt), so every
    variant starts from the same first plan (made once here) and differs only by its modules; a
    variant's trial is the same whichever other variants run beside it.

    Returns:
        variant name → a dict: replans, solved, attempts (per attempt: guess, success, seconds by
        component, retrieved θ; attempt 0's ``shared_by`` counts the variants it was made once for,
        its seconds are that one computation's), and with ``record`` the videos of each attempt
        (candidates, selected, execution).
    """
    for v in variants:
        if v.select == "policy":
            raise ValueError(f"variant {v.name!r} is a trained policy without plans: run it with "
                             "ise.baselines.policy.run_policy_trial")
    oracle = oracle_guess(ctx.task, hidden)  # for the record only: nothing below reads θ or the oracle
    scene = observe(ctx.env, seed, hidden)
    trials = {v.name: _Trial(v) for v in variants}
    if len(trials) != len(variants):
        raise ValueError(f"variants must be distinct, got {[v.name for v in variants]}")
    if p.max_attempts >= 1:
        first = _attempt(ctx, scene, p, seed, oracle, record, any(v.reads_interactions for v in variants), None, 0, None)
        for t in trials.values():
            shared = dataclasses.replace(first, info={**copy.deepcopy(first.info), "shared_by": len(trials)})
            t.add(ctx, 0, shared, record)
    for t in trials.values():
        for k in range(1, p.max_attempts):
            if t.solved_at is not None:
                break
            t.add(ctx, k, _attempt(ctx, scene, p, seed, oracle, record, t.v.reads_interactions, t.v, k, t),
                  record)
    return {name: t.result(seed, hidden, p.max_attempts) for name, t in trials.items()}


def run_trial(ctx: TaskContext, v: Variant, p, seed: int, hidden, record: bool = False) -> dict:
    """One variant's trial (see :func:`run_trials`)."""
    return run_trials(ctx, [v], p, seed, hidden, record)[v.name]


def _py(x):
    """numpy scalars → plain Python (JSON)."""
    return x.item() if hasattr(x, "item") else x
