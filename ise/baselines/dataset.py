"""The experience index as single-step episodes for d3rlpy: observation, action (the guess), reward (success).

Formulation (paper §5.3): each attempt is one decision. For attempt a of object o:

- observation s = [ f | h | m ] (float32, length ``frame_dim + k + 1``):
    - f: the first frame's encoder feature E(frame 0), projected on the first ``frame_dim`` principal
      components of the *training layouts'* first frames (scikit-learn PCA, fitted here; one frame per
      layout, since every attempt of every object of a layout starts from the same scene; at most one
      component fewer than the layouts, :func:`fit_observation_spec`). In the dataset E(frame 0)
      is the first per-frame block of the episode's video feature (``raw[:, :D]`` of
      ``data/embeddings/<encoder>/<task>.npz``, frame-major, frame 0 first).
    - h: the state embedding of the interaction history: the PCA encoding (L2-normalised, the
      encode stage's per-task PCA) of the **latest failed interaction** of o before a, i.e. the npz's
      ``pca`` row of that episode; zeros when there is none (attempt 0: the null embedding). This is
      exactly the query of ISE's Retrieval Module (``Retriever.features`` of the failed rollout at
      evaluation), so the baselines see the information retrieval starts from, without its sampling.
    - m: 1 if o has a failed interaction before a, else 0 (separates the null embedding from a
      feature that happens to be near zero).
- action: the attempt's guess: the float ``guess_value`` (continuous tasks, shape (N, 1)) or the index
  of the mode in ``TaskSpec.modes`` (discrete tasks, shape (N,), int).
- reward: 1.0 if the attempt succeeded (what the physics said), else 0.0; terminal: always 1 (each
  attempt is its own episode, so Q(s, a) is the success probability and γ plays no part).

Training data is every attempt of every *training* object (split ``train``), nothing else; val/test
objects give the held-out check in :mod:`ise.baselines.train`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ise.baselines import require_d3rlpy
from ise.data.embeddings import fit_pca
from ise.envs.spec import get_spec


class BaselineDataError(ValueError):
    """The index or embeddings cannot make a training set; the message names the fix."""


@dataclasses.dataclass(frozen=True)
class ObservationSpec:
    """How observation vectors of one task are built (stored beside each trained policy as ``obs.npz``).

    Attributes:
        task: task name.
        encoder: the encoder E whose features the observation holds.
        n_frames: F, frames per video feature in the npz (``encode.n_frames``).
        frame_mean: (D,) mean of the training first-frame features.
        frame_components: (frame_dim, D) their principal axes (frame_dim may be 0: no frame feature).
        history_dim: k, the PCA dimension of the video features.
    """

    task: str
    encoder: str
    n_frames: int
    frame_mean: np.ndarray
    frame_components: np.ndarray
    history_dim: int

    @property
    def size(self) -> int:
        return self.frame_components.shape[0] + self.history_dim + 1

    def observation(self, frame_feature: np.ndarray, history: np.ndarray | None) -> np.ndarray:
        """s = [f | h | m] from E(first frame) (D,) and the latest failure's PCA feature (k,) or None."""
        f = (np.asarray(frame_feature, np.float32) - self.frame_mean) @ self.frame_components.T
        if history is None:
            h, m = np.zeros(self.history_dim, np.float32), 0.0
        else:
            h, m = np.asarray(history, np.float32).reshape(self.history_dim), 1.0
        return np.concatenate([f, h, [m]]).astype(np.float32)

    def save(self, path: Path) -> None:
        np.savez(path, task=self.task, encoder=self.encoder, n_frames=self.n_frames, frame_mean=self.frame_mean,
                 frame_components=self.frame_components, history_dim=self.history_dim)

    @classmethod
    def load(cls, path: Path) -> ObservationSpec:
        with np.load(path, allow_pickle=False) as z:
            return cls(str(z["task"]), str(z["encoder"]), int(z["n_frames"]), z["frame_mean"],
                       z["frame_components"], int(z["history_dim"]))


def task_rows(index, emb: dict, task: str, emb_path: str = "the embeddings"):
    """The index rows of ``task`` in the npz's episode order, checked against it."""
    rows = index[index["task"] == task].reset_index(drop=True)
    keys = rows["key"].to_numpy().astype(str)
    if len(keys) != len(emb["keys"]) or (keys != np.asarray(emb["keys"]).astype(str)).any():
        raise BaselineDataError(f"{emb_path} does not match the episode index ({len(emb['keys'])} vs {len(keys)} "
                                f"episodes of {task}): regenerate it with `dvc repro encode`")
    return rows


def first_frame_features(raw: np.ndarray, n_frames: int) -> np.ndarray:
    """E(frame 0) per episode: the first of the F per-frame blocks of the video features (N, F·D) → (N, D)."""
    if raw.ndim != 2 or raw.shape[1] % n_frames:
        raise BaselineDataError(f"video features of shape {raw.shape} are not F = {n_frames} frames of equal "
                                "size: set encode.n_frames to what the embeddings were made with, or run "
                                "`dvc repro encode`")
    return raw[:, : raw.shape[1] // n_frames]


def fit_observation_spec(task: str, encoder: str, rows, emb: dict, n_frames: int, frame_dim: int) -> ObservationSpec:
    """Fit the first-frame PCA on the training layouts' first frames (one per layout: a layout's objects
    share their first frame, so under the crossed design 250 objects show 10 frames).

    At most ``frame_dim`` components and at most one fewer than those frames: n distinct frames span n − 1
    directions, and a component beyond them has no training variance, so a standardising scaler would
    blow a held-out scene's tiny offset along it up by orders of magnitude (it did: 10⁴ σ on push bar,
    saturating every policy that read it)."""
    frames = first_frame_features(np.asarray(emb["raw"]), n_frames)
    train = rows.index[(rows["split"] == "train").to_numpy()]
    key = "layout" if "layout" in rows.columns else "object_id"
    one_per_layout = rows.loc[train].groupby(key).head(1).index.to_numpy()
    if len(one_per_layout) == 0:
        raise BaselineDataError(empty_message(task))
    x = frames[one_per_layout]
    if frame_dim == 0 or len(one_per_layout) < 2:
        mean, comps = x.mean(axis=0), np.zeros((0, x.shape[1]), np.float32)
    else:
        pca = fit_pca(x, min(frame_dim, len(one_per_layout) - 1))
        mean, comps = pca.mean_, pca.components_
    return ObservationSpec(task, encoder, n_frames, mean.astype(np.float32), comps.astype(np.float32),
                           int(np.asarray(emb["pca"]).shape[1]))


def empty_message(task: str) -> str:
    return (f"no training episodes of task {task} in the episode index: add it to collect.tasks (and give it "
            f"objects, collect.objects) and run `dvc repro collect encode`, or drop it from baselines.tasks")


def build_transitions(rows, emb: dict, spec: ObservationSpec, splits: tuple[str, ...] = ("train",)) -> dict:
    """Observations, actions, rewards and terminals of every attempt of the objects in ``splits``.

    Args:
        rows: the task's index rows in the npz's order (:func:`task_rows`).
        emb: the task's embeddings (``load_embeddings``).
        spec: the observation layout (:func:`fit_observation_spec`).
        splits: which objects' attempts to take.

    Returns:
        dict of arrays, one row per attempt in index order (object, attempt): ``observations`` (N, d)
        float32, ``actions`` ((N, 1) float32 or (N,) int64), ``rewards`` (N,) float32, ``terminals``
        (N,) float32 (ones), and for checks ``keys``, ``object_id``, ``attempt``, ``correct`` (the row
        is the object's correct-guess attempt) and ``correct_action`` (that attempt's action, per row;
        NaN for an object without one).
    """
    task_spec = get_spec(spec.task)
    frames = first_frame_features(np.asarray(emb["raw"]), spec.n_frames)
    pca = np.asarray(emb["pca"], np.float32)
    rows = rows.reset_index(drop=True)
    obs, act, rew, keys, objs, atts, is_correct, correct_act = [], [], [], [], [], [], [], []
    for obj, grp in rows.groupby("object_id", sort=True):
        if grp["split"].iloc[0] not in splits:
            continue
        grp = grp.sort_values("attempt")
        correct = grp[grp["correct"]]
        target = _action(task_spec, correct.iloc[0]) if not correct.empty else None
        latest_failure = None  # row position of the latest failed attempt so far
        for i, row in grp.iterrows():
            history = None if latest_failure is None else pca[latest_failure]
            obs.append(spec.observation(frames[i], history))
            act.append(_action(task_spec, row))
            rew.append(float(row["success"]))
            keys.append(row["key"]), objs.append(int(obj)), atts.append(int(row["attempt"]))
            is_correct.append(bool(row["correct"]))
            correct_act.append(np.nan if target is None else target)
            if not row["success"]:
                latest_failure = i
    n = len(obs)
    actions = (np.asarray(act, np.float32).reshape(n, 1) if task_spec.continuous else np.asarray(act, np.int64))
    return {
        "observations": np.asarray(obs, np.float32).reshape(n, spec.size),
        "actions": actions,
        "rewards": np.asarray(rew, np.float32),
        "terminals": np.ones(n, np.float32),
        "keys": np.asarray(keys, str),
        "object_id": np.asarray(objs, np.int64),
        "attempt": np.asarray(atts, np.int64),
        "correct": np.asarray(is_correct, bool),
        "correct_action": np.asarray(correct_act, np.float64),
    }


def _action(task_spec, row) -> float | int:
    if task_spec.continuous:
        return float(row["guess_value"])
    return task_spec.modes.index(row["guess"])


def action_to_guess(task: str, action) -> tuple[float | str, bool]:
    """A policy's output → the guess the scripted controller takes, and whether it had to be clipped.

    Continuous: clipped to the task's guess range ``[guess_low, guess_high]`` (``ise.envs.spec``), the
    range the scripted policies accept. The trained policies map their tanh output onto exactly that
    range (d3rlpy's ``MinMaxActionScaler``), so a clip only guards against a non-finite or numerically
    out-of-range output; it is recorded per attempt. Discrete: the mode of that index (an index outside
    the modes is clipped the same way).
    """
    spec = get_spec(task)
    a = float(np.asarray(action, np.float64).reshape(-1)[0])
    if spec.continuous:
        if not np.isfinite(a):
            return float((spec.guess_low + spec.guess_high) / 2), True
        g = float(np.clip(a, spec.guess_low, spec.guess_high))
        return g, g != a
    i = int(np.clip(round(a), 0, len(spec.modes) - 1))
    return spec.modes[i], i != a


def to_mdp_dataset(transitions: dict, task: str):
    """d3rlpy's ``MDPDataset`` of single-step episodes (terminals all 1) from :func:`build_transitions`."""
    d3rlpy = require_d3rlpy()
    if len(transitions["rewards"]) == 0:
        raise BaselineDataError(empty_message(task))
    spec = get_spec(task)
    space = d3rlpy.ActionSpace.CONTINUOUS if spec.continuous else d3rlpy.ActionSpace.DISCRETE
    return d3rlpy.dataset.MDPDataset(
        observations=transitions["observations"], actions=transitions["actions"], rewards=transitions["rewards"],
        terminals=transitions["terminals"], action_space=space, action_size=1 if spec.continuous else len(spec.modes))
