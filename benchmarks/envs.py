"""Benchmark the suite: milliseconds per env step and per rendered 128² frame, per task.

Usage: MUJOCO_GL=egl python benchmarks/envs.py --out reports/bench/envs.json [--tasks turn_faucets]

``--tasks`` measures some tasks only and keeps the other tasks' rows of ``--out`` (each row has its date).

Step time is measured with the scripted correct-guess policy running (physics + policy), both through
metaworld's ``env.step`` (``ms_per_step``) and through ``env.advance``, the same step without the
observation that the rollouts use (``ms_per_advance``; ``advance_over_step``: the median ratio of the two
on the same episodes, measured side by side), and one failed execution as a policy trial runs it
(``ms_per_failed_rollout``: the whole horizon, 8 of 16 frames rendered; the same through ``step``
beside it); frame time
as RGB renders of the same states (the design §3 fast recipe); depth and segmentation are reported too.
The machine is shared and noisy: medians over repeats, not a timed test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks.cpu, run as a script

os.environ.setdefault("MUJOCO_GL", "egl")

import datetime  # noqa: E402

from benchmarks.cpu import sgemm_gflops  # noqa: E402
from ise.constants import EXTRA_TASKS, TASKS  # noqa: E402
from ise.encoders import subsample_indices  # noqa: E402
from ise.envs import make_env, make_policy, oracle_guess, rollout  # noqa: E402
from ise.envs.calibration import eval_hidden  # noqa: E402
from ise.eval.appearance import wrong_guess  # noqa: E402


def bench_task(task: str, size: int, steps: int, repeats: int) -> dict:
    env = make_env(task, image_size=size)
    step_ms, advance_ms, rgb_ms, depth_ms, seg_ms = [], [], [], [], []
    for r in range(repeats):
        theta = eval_hidden(task, 900_000 + r)
        for step, acc in ((env.step, step_ms), (env.advance, advance_ms)):  # the same episode both ways
            env.reset(seed=900_000 + r, options={"hidden": theta})
            policy = make_policy(task, oracle_guess(task, theta))
            env.render()  # first render creates the GL context: not timed
            t0 = time.perf_counter()
            n = 0
            for n in range(1, steps + 1):
                step(policy(env))
                if env.curr_path_length >= env.max_path_length:
                    break
            acc.append(1e3 * (time.perf_counter() - t0) / n)
        for fn, acc in ((env.render, rgb_ms), (env.render_depth, depth_ms), (lambda: env.render_segmentation("object"), seg_ms)):
            t0 = time.perf_counter()
            for _ in range(20):
                fn()
            acc.append(1e3 * (time.perf_counter() - t0) / 20)
    rollout_ms = _rollout_ms(env, task, repeats)
    default_ms = _default_render_ms(env, size)
    env.close()
    med = lambda xs: round(statistics.median(xs), 3)  # noqa: E731
    return {"ms_per_step": med(step_ms), "ms_per_advance": med(advance_ms),
            "advance_over_step": round(statistics.median(a / s for a, s in zip(advance_ms, step_ms)), 3),
            **rollout_ms, "ms_per_frame": med(rgb_ms), "ms_per_depth": med(depth_ms),
            "ms_per_segmentation": med(seg_ms), "ms_per_frame_mujoco_defaults": round(default_ms, 3),
            "image_size": size, "date": datetime.date.today().isoformat()}


class _StepEnv:
    """``env`` whose ``advance`` is metaworld's ``step`` (how rollouts stepped before ``SysIdEnv.advance``)."""

    def __init__(self, env):
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def advance(self, action) -> bool:
        return bool(self._env.step(action)[4]["success"])


def _rollout_ms(env, task: str, repeats: int) -> dict:
    """One failed execution as a policy trial runs it (the whole horizon, 16 frames of which the 8 the
    history feature reads are rendered), through ``advance`` and through ``step``, alternating."""
    keep = subsample_indices(16, 8)
    times: dict[str, list[float]] = {"advance": [], "step": []}
    for r in range(repeats):
        theta = eval_hidden(task, 900_000 + r)
        guess, ro = wrong_guess(env, task, 900_000 + r, theta)  # the appearance stage's: one that fails here
        if guess is None or ro.length != env.max_path_length:
            raise RuntimeError(f"{task}, seed {900_000 + r}: no guess that fails over the whole horizon")
        for kind, e in (("advance", env), ("step", _StepEnv(env))):
            env.reset(seed=900_000 + r, options={"hidden": theta})
            t0 = time.perf_counter()
            rollout(e, guess, n_frames=16, keep=keep)
            times[kind].append(1e3 * (time.perf_counter() - t0))
    med = statistics.median
    return {"ms_per_failed_rollout": round(med(times["advance"]), 1),
            "ms_per_failed_rollout_step": round(med(times["step"]), 1),
            "failed_rollout_advance_over_step": round(med(a / s for a, s in zip(times["advance"], times["step"])), 3)}


def _default_render_ms(env, size: int) -> float:
    """The same frame with MuJoCo's default settings (4× multisampling, shadows, reflections)."""
    import mujoco

    env.model.vis.quality.offsamples = 4  # the value basic_scene.xml asks for
    renderer = mujoco.Renderer(env.model, size, size)
    try:
        renderer.update_scene(env.data, camera="ise_cam")
        renderer.render()
        t0 = time.perf_counter()
        for _ in range(10):
            renderer.update_scene(env.data, camera="ise_cam")
            renderer.render()
        return 1e3 * (time.perf_counter() - t0) / 10
    finally:
        renderer.close()
        env.model.vis.quality.offsamples = 0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/bench/envs.json"))
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS + EXTRA_TASKS), choices=list(TASKS + EXTRA_TASKS))
    args = parser.parse_args(argv)
    old = json.loads(args.out.read_text()) if args.out.exists() else {}
    result = {**old, **{t: bench_task(t, args.size, args.steps, args.repeats) for t in args.tasks}}
    result["_machine"] = {"processor": platform.processor() or platform.machine(), "python": platform.python_version(),
                          "sgemm_gflops": sgemm_gflops(), "date": datetime.date.today().isoformat()}
    for t in args.tasks:
        print(f"{t:12s} {result[t]['ms_per_step']:7.3f} ms/step  {result[t]['ms_per_advance']:7.3f} ms/advance "
              f"({result[t]['advance_over_step']:.2f}×)  failed rollout {result[t]['ms_per_failed_rollout']:.0f} ms "
              f"({result[t]['failed_rollout_advance_over_step']:.2f}× step's)  {result[t]['ms_per_frame']:6.2f} ms/frame "
              f"(depth {result[t]['ms_per_depth']:.2f}, seg {result[t]['ms_per_segmentation']:.2f}; "
              f"MuJoCo defaults {result[t]['ms_per_frame_mujoco_defaults']:.1f} ms/frame)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
