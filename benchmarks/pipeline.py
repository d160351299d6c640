"""Time a full default `dvc repro`, stage by stage, on this CPU profile; write reports/bench/pipeline.json.

Usage: python benchmarks/pipeline.py [--profile NAME] [--stages calibrate collect ...] [--force]

Runs ``dvc repro --single-item <stage>`` for every stage of dvc.yaml in pipeline order (the same work
as one ``dvc repro``: a stage that is up to date takes ~1 s and is recorded as skipped), times each,
and merges ``{profile: {"cpu": ..., "sgemm_gflops": ..., "stages": {stage: seconds}, "skipped": [...], "total_min": ...,
"date": ...}}`` into the JSON, with ``fresh_clone_min`` (calibrate left out: a fresh clone has its outputs)
and ``without_sweeps_fresh_clone_min`` (the sweep_<axis> stages left out too). ``--force`` reruns stages that are up to date (``dvc repro --force``).
The profile name defaults to the CPU's: ``amx`` (amx_bf16 in /proc/cpuinfo), ``avx512`` or ``avx2``,
or ``<name>-emulated`` when ``ONEDNN_MAX_CPU_ISA`` / ``ATEN_CPU_CAPABILITY`` cap the ISA.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cpu import cpu_profile, sgemm_gflops  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "reports/bench/pipeline.json")
    parser.add_argument("--profile", default=None, help="profile name (default: from the CPU flags)")
    parser.add_argument("--stages", nargs="*", default=None, help="stages to run (default: all, in order)")
    parser.add_argument("--force", action="store_true", help="rerun stages that are up to date")
    args = parser.parse_args(argv)
    cpu = cpu_profile()
    profile = args.profile or cpu["profile"]
    order = list(yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"])
    stages = args.stages or order
    data = json.loads(args.out.read_text()) if args.out.exists() else {}
    rec = data.get(profile, {}) if args.stages else {}
    # the host's speed on a reference product, under the same ISA caps as the stages (hosts of one kind differ)
    rec.update({"cpu": cpu, "date": datetime.date.today().isoformat(), "sgemm_gflops": sgemm_gflops()})
    rec.setdefault("stages", {})
    rec.setdefault("skipped", [])
    for stage in stages:
        cmd = ["dvc", "repro", "--single-item", stage] + (["--force"] if args.force else [])
        print(f"== {stage}: {' '.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        out = subprocess.run(cmd, cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        seconds = round(time.perf_counter() - t0, 1)
        sys.stdout.write(out.stdout[-4000:])
        if out.returncode:
            raise SystemExit(f"stage {stage} failed after {seconds} s (exit {out.returncode})")
        # a matrix group (sweep_<axis>) runs some points and skips others: skipped only if none ran
        skipped = "Running stage" not in out.stdout
        rec["stages"][stage] = seconds
        if skipped and stage not in rec["skipped"]:
            rec["skipped"].append(stage)
        elif not skipped and stage in rec["skipped"]:
            rec["skipped"].remove(stage)
        rec["total_min"] = round(sum(rec["stages"].values()) / 60, 1)
        # a fresh clone skips calibrate (its outputs are committed); Table 1's pipeline is the one without sweeps
        rec["fresh_clone_min"] = round(sum(v for k, v in rec["stages"].items() if k != "calibrate") / 60, 1)
        rec["without_sweeps_fresh_clone_min"] = round(
            sum(v for k, v in rec["stages"].items() if k != "calibrate" and not k.startswith("sweep_")) / 60, 1)
        data[profile] = rec
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"== {stage}: {seconds} s{' (up to date, skipped)' if skipped else ''}", flush=True)
    print(f"total {rec['total_min']} min ({profile}); wrote {args.out}")


if __name__ == "__main__":
    main()
