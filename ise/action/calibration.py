"""Read-outs: a plan's features → the task's guess, with constants fitted on ground-truth videos.

No mapping here assumes a sign: every coefficient, threshold and orientation is fitted on videos whose
guess is known (``python benchmarks/action.py --fit`` → the committed ``ise/action/calibration.json``).
Two kinds, chosen by each task's decoder (``ise.action.tasks``):

- :class:`LinearReadout` (continuous guesses): least-squares linear maps, one per timing regime, and
  optionally a second, more direct map used where the two agree;
- :class:`ThresholdReadout` (discrete guesses): a threshold on the object's feature and which mode lies
  above it, and a second one on the wrist's feature for plans whose object stays still.

``fit`` returns the constants as a JSON-able dict (one task's entry of ``calibration.json``); ``apply``
reads one plan's guess from them. ``apply`` takes the feature names and regime split from the fitted
constants, so a calibration file keeps decoding the way it was fitted.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from ise.envs.spec import TaskSpec

__all__ = ["CALIBRATION_PATH", "LinearReadout", "Precise", "ThresholdReadout", "check_fitted_data", "fitted_data",
           "load_calibration"]

CALIBRATION_PATH = Path(__file__).with_name("calibration.json")
"""Committed calibration constants, written by ``benchmarks/action.py --fit``."""


def load_calibration(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The calibration constants per task (default: the committed ``ise/action/calibration.json``)."""
    path = CALIBRATION_PATH if path is None else Path(path)
    if not path.exists():
        raise FileNotFoundError(f"action calibration {path} is missing: run `python benchmarks/action.py --fit`")
    return json.loads(path.read_text())["tasks"]


def _rows_sha1(keys, guesses, successes) -> str:
    blob = "\n".join(f"{k} {float(g)!r} {bool(s)}" for k, g, s in sorted(zip(keys, guesses, successes)))
    return hashlib.sha1(blob.encode()).hexdigest()


def fitted_data(rows) -> dict[str, Any]:
    """What a task's constants were fitted on (``rows``: index rows of the train videos used, with key,
    guess_value and success): their keys and a sha1 of (key, guess, outcome), stored beside the constants
    (``calibration.json``'s ``fitted_on_data``) by ``benchmarks/action.py --fit``."""
    keys = [str(k) for k in rows["key"]]
    return {"n_videos": len(keys), "keys": sorted(keys),
            "sha1": _rows_sha1(keys, rows["guess_value"], rows["success"])}


def check_fitted_data(index, path: str | Path | None = None) -> dict[str, str | None]:
    """Per task of the calibration file: None when every video its constants were fitted on is in
    ``index`` (a collection's ``index.parquet`` as a DataFrame) with the same guess and outcome, else
    what differs. Pixel-level differences (renderer and BLAS rounding across CPUs) are not checked: they
    leave keys, guesses and outcomes as they are and move a fit by rounding only."""
    path = CALIBRATION_PATH if path is None else Path(path)
    fitted = json.loads(path.read_text()).get("fitted_on_data")
    tasks = load_calibration(path)
    if fitted is None:
        return {t: f"{path} records no fitted_on_data: refit with `python benchmarks/action.py --fit`" for t in tasks}
    by_key = index.set_index(index["key"].astype(str))
    out: dict[str, str | None] = {}
    for task in tasks:
        rec = fitted.get(task)
        if rec is None:
            out[task] = "no fitted_on_data entry"
            continue
        missing = [k for k in rec["keys"] if k not in by_key.index]
        if missing:
            out[task] = (f"{len(missing)} of the {rec['n_videos']} videos it was fitted on are not in the index "
                         f"(e.g. {missing[0]})")
            continue
        rows = by_key.loc[rec["keys"]]
        sha1 = _rows_sha1(rec["keys"], rows["guess_value"], rows["success"])
        out[task] = None if sha1 == rec["sha1"] else "the videos it was fitted on have other guesses or outcomes now"
    return out


# --- continuous guesses ----------------------------------------------------------------------------


def _lstsq(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    a = np.column_stack([x, np.ones(len(x))])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return {"coef": [float(c) for c in coef[:-1]], "intercept": float(coef[-1]),
            "train_mae": float(np.abs(a @ coef - y).mean()), "n_train": int(len(y))}


def _linear(m: dict[str, Any], features: dict[str, float], names: list[str]) -> float:
    return float(np.dot(m["coef"], [features[n] for n in names]) + m["intercept"])


@dataclasses.dataclass(frozen=True)
class Precise:
    """A second linear map from features that read the guess more directly, fitted on all videos and
    used whenever it agrees with the regime's map within ``agree`` (guess units), the regime's otherwise.

    Attributes:
        features: the features it reads.
        agree: the largest disagreement (guess units) at which it is trusted.
    """

    features: tuple[str, ...]
    agree: float


@dataclasses.dataclass(frozen=True)
class LinearReadout:
    """Continuous guess: a least-squares linear map from ``features`` per timing regime.

    The observable ``regime`` splits the plans into two timing regimes with one map each (``late``:
    ``regime`` ≥ ``split``, else ``early``). Frames are spaced evenly over an episode, and a failed
    attempt runs the full 500 steps while a success stops early, so the same event lands on different
    frames; one line fitted across both regimes biases the rarer one.

    Attributes:
        features: the features the maps read.
        regime: the feature that decides the regime (a frame index).
        split: the first frame of the ``late`` regime.
        precise: an optional second, more direct map (see :class:`Precise`).
    """

    features: tuple[str, ...]
    regime: str
    split: int
    precise: Precise | None = None

    def fit(self, spec: TaskSpec, features: list[dict[str, float]], guesses: list) -> dict[str, Any]:
        """Per regime, the least-squares map from the features to the guess; a regime with fewer
        training videos than coefficients + 2 borrows the map fitted on all videos; the ``precise``
        map, if any, on all videos."""
        names = list(self.features)
        x = np.array([[f[n] for n in names] for f in features], dtype=float)
        y = np.array(guesses, dtype=float)
        regime = np.array([f[self.regime] >= self.split for f in features])
        out = {"features": names, "regime": self.regime, "split": self.split}
        pooled = _lstsq(x, y)
        for name, sel in (("late", regime), ("early", ~regime)):
            out[name] = _lstsq(x[sel], y[sel]) if sel.sum() >= x.shape[1] + 3 else {**pooled, "pooled": True}
        if self.precise is not None:
            xp = np.array([[f[n] for n in self.precise.features] for f in features], dtype=float)
            out["precise"] = {"features": list(self.precise.features), "agree": self.precise.agree, **_lstsq(xp, y)}
        return out

    def apply(self, spec: TaskSpec, features: dict[str, float], calib: dict[str, Any]) -> float:
        """The guess for one plan's features, clipped to the task's guess range."""
        m = calib["late"] if features[calib["regime"]] >= calib["split"] else calib["early"]
        guess = _linear(m, features, calib["features"])
        if "precise" in calib:
            precise = _linear(calib["precise"], features, calib["precise"]["features"])
            if abs(precise - guess) <= calib["precise"]["agree"]:
                guess = precise
        return float(np.clip(guess, spec.guess_low, spec.guess_high))


# --- discrete guesses ------------------------------------------------------------------------------


def _discrete_rule(feature: str, values: np.ndarray, labels: np.ndarray, modes: tuple[str, str]) -> dict[str, Any]:
    """The threshold and orientation that classify ``labels`` from ``values`` best on the data:
    the midpoint between consecutive sorted values with the fewest errors, either orientation."""
    order = np.argsort(values)
    v = values[order]
    cuts = np.concatenate([[v[0] - 1.0], 0.5 * (v[1:] + v[:-1]), [v[-1] + 1.0]])
    best = None
    for above in modes:
        below = modes[1] if above == modes[0] else modes[0]
        for c in cuts:
            acc = float(np.mean(np.where(values > c, above, below) == labels))
            if best is None or acc > best[0] + 1e-12 or (abs(acc - best[0]) < 1e-12 and abs(c) < abs(best[1])):
                best = (acc, float(c), above, below)
    return {"feature": feature, "threshold": best[1], "above": best[2], "below": best[3], "train_accuracy": best[0]}


@dataclasses.dataclass(frozen=True)
class ThresholdReadout:
    """Discrete guess: which side of a fitted threshold the object's feature falls on.

    Attributes:
        feature: the object's feature the threshold reads.
        motion: the object's largest displacement (m); below ``still`` the object "did not move" (a plan
            that depicts a blocked attempt) and the wrist's feature decides.
        wrist: the wrist's feature, read only for such plans.
        still: the motion (m) below which the object counts as still.
    """

    feature: str
    motion: str
    wrist: str
    still: float = 0.02

    def fit(self, spec: TaskSpec, features: list[dict[str, float]], guesses: list) -> dict[str, Any]:
        """The object's rule, fitted on the videos where the object moved (all videos if fewer than 2),
        and the wrist's rule (``still``), fitted on those where it did not, if there are 2 or more."""
        labels = np.array(guesses)
        moving = np.array([f[self.motion] >= self.still for f in features])
        values = np.array([f[self.feature] for f in features])
        sel = moving if moving.sum() >= 2 else np.ones(len(features), bool)
        rule = _discrete_rule(self.feature, values[sel], labels[sel], spec.modes)
        rule["n_train"] = int(sel.sum())
        still = ~moving & np.array([self.wrist in f for f in features])
        if still.sum() >= 2:
            w = _discrete_rule(self.wrist, np.array([f[self.wrist] for f, s in zip(features, still) if s]),
                               labels[still], spec.modes)
            w["n_train"] = int(still.sum())
            rule["still"] = w
        return rule

    def apply(self, spec: TaskSpec, features: dict[str, float], calib: dict[str, Any]) -> str:
        """The mode for one plan's features: the wrist's rule where the object stayed still and the
        wrist was read, the object's otherwise."""
        rule = calib
        if features.get(self.motion, np.inf) < self.still and "still" in calib and calib["still"]["feature"] in features:
            rule = calib["still"]
        return rule["above"] if features[rule["feature"]] > rule["threshold"] else rule["below"]
