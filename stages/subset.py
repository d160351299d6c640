"""DVC stage `subset` of experiments/data_scale/dvc.yaml: the data-scale ablation's collection.

Usage: python stages/subset.py --params params.yaml --raw data/raw --out data/data_scale/raw \
           --report reports/data_scale/subset.json

Writes `<out>/index.parquet`: every successful episode of `--raw` and, per task, the fraction of its
failures that preset `data_scale.cut` has of preset `data_scale.full`'s (`ise.data.subset`), its
`shard` column pointing at `--raw`'s shards (nothing is copied). The report: per task the full and
the subset's episodes, successes, failures and objects, the fraction of failures kept and the
subset's share of the episodes.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import pyarrow.parquet as pq

from ise.data.index import read_index
from ise.data.subset import counts, failure_fractions, subset_table
from ise.params import load_section

log = logging.getLogger("subset")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--out", default="data/data_scale/raw")
    parser.add_argument("--report", default="reports/data_scale/subset.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    p = load_section(args.params, "data_scale")
    raw, out = Path(args.raw), Path(args.out)
    full = read_index(raw / "index.parquet")  # the clear error where the collection is missing
    fractions = failure_fractions(p.full, p.cut, sorted(set(full["task"])))
    table = subset_table(pq.read_table(raw / "index.parquet"), fractions, p.seed, raw, out)  # its exact schema
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".index.parquet.tmp"
    pq.write_table(table, tmp)
    tmp.replace(out / "index.parquet")
    before, after = counts(full), counts(table.to_pandas())
    report = {"label": p.label, "full_preset": p.full, "cut_preset": p.cut, "seed": p.seed,
              "failure_fraction": fractions, "full": before, "subset": after,
              "episode_share": {t: round(after[t]["episodes"] / before[t]["episodes"], 4) for t in before},
              "episode_share_all": round(sum(a["episodes"] for a in after.values())
                                         / sum(b["episodes"] for b in before.values()), 4)}
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    for t in before:
        log.info("%s: failures %d → %d (%.3f), successes %d, episodes %.0f %%", t, before[t]["failures"],
                 after[t]["failures"], fractions[t], after[t]["successes"], 100 * report["episode_share"][t])
    log.info("wrote %s (%.0f %% of the episodes) and %s", out / "index.parquet",
             100 * report["episode_share_all"], args.report)


if __name__ == "__main__":
    main()
