"""JSON-lines files that stages append to as work finishes (trials, scenes), read back on resumption."""

from __future__ import annotations

import json
from pathlib import Path


def read_jsonl(path: str | Path) -> list[dict]:
    """The records of ``path`` in file order; [] when it does not exist. A line that does not parse (the
    last one, cut by a kill mid-write) is skipped, so the work it held is redone."""
    path = Path(path)
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
