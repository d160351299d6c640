"""Lightning data for the video model: 8-frame clips at the diffusion resolution, with conditioning.

Each episode of the WebDataset shards (read and validated through the index) becomes one clip:
frames subsampled to 8 (first + 7 future; ``ise.encoders.subsample_indices``), area-downsampled to
``resolution``², kept in memory as uint8 (the default data is ~90 MB at 32²). Per clip: the task id,
the object's canonical embedding (``data/embeddings/<encoder>/<task>.npz``; objects without a
successful video have none; :func:`model_states` says which form the model sees) and the success flag,
from which the module draws the mode token.

Batch layout: ``video`` float (b, 8, 3, r, r) in [−1, 1]; ``task`` (b,) long; ``state`` (b, D) float;
``has_state`` (b,) bool; ``success`` (b,) bool; ``cross_state`` (b, D) float and ``has_cross`` (b,)
bool: the canonical embedding of a *training* object with the same θ on another layout (what
retrieval returns for an unseen scene at test time), where there is one.

``p_cross``: with this probability a training clip is conditioned on such a same-θ embedding from
another layout instead of its own object's, so that the model learns to read θ from an embedding
whose layout differs from the scene it plans for, as it must at test time. ``cross_nearest`` = k > 0
keeps only the k training layouts whose first frame is nearest to the clip's (L2 on the pixels
encoder's 16 × 16 first frame), and the val clips' fixed choice is then the nearest one.

``p_loo``: with this probability a training clip that keeps its own object's embedding gets it in its
leave-layout-out form (:func:`ise.data.embeddings.leave_layout_out_pca`), the form a held-out scene's
own embedding has.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from ise.constants import task_index
from ise.data.embeddings import leave_layout_out_pca, load_embeddings
from ise.data.index import load_frames, read_index
from ise.encoders import subsample_indices
from ise.params import default


def resize_video(frames: np.ndarray, size: int) -> np.ndarray:
    """uint8 (T, H, W, 3) → (T, size, size, 3) with area averaging (cv2.INTER_AREA)."""
    import cv2

    if frames.shape[1] == size and frames.shape[2] == size:
        return frames
    return np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in frames])


def to_model(frames: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (..., T, H, W, 3) → float (..., T, 3, H, W) in [−1, 1]."""
    x = torch.as_tensor(np.asarray(frames))
    return x.movedim(-1, -3).float().div(127.5).sub(1.0)


def to_uint8(video: torch.Tensor) -> np.ndarray:
    """float (..., T, 3, H, W) in [−1, 1] → uint8 (..., T, H, W, 3)."""
    return ((video.float().clamp(-1, 1) + 1) * 127.5).round().byte().movedim(-3, -1).cpu().numpy()


def model_states(emb: dict, kind: str = "pca") -> np.ndarray:
    """The model's state vectors per object (rows aligned with ``emb["object_ids"]``).

    ``pca``: the canonical video's PCA projection (L2-normalised rows) times √k, so each of the k
    components has unit RMS, the scale a linear layer's default init expects. ``raw``: the encoder
    feature itself, as the reference. Retrieval and refinement work in this same space.
    """
    if kind == "pca":
        z = np.asarray(emb["canonical_pca"], dtype=np.float32)
        return z * np.float32(np.sqrt(z.shape[1]))
    if kind == "raw":
        return np.asarray(emb["canonical"], dtype=np.float32)
    raise ValueError(f"unknown state kind {kind!r}: expected 'pca' or 'raw'")


class ClipSet(torch.utils.data.Dataset):
    """In-memory clips of one split.

    ``cross_idx`` (n_clips, k) holds, per clip, the state rows of training objects with the clip's θ
    on other layouts (−1 padded); ``p_cross`` is the probability that ``state`` is one of them.
    ``loo_states`` (rows aligned with ``states``, NaN where there is none): the leave-layout-out form
    that a clip keeping its own embedding gets with probability ``p_loo``.
    """

    def __init__(self, videos: np.ndarray, task: np.ndarray, state_idx: np.ndarray, states: np.ndarray,
                 success: np.ndarray, keys: list[str], object_id: np.ndarray,
                 cross_idx: np.ndarray | None = None, p_cross: float = 0.0, cross_nearest: int = 0,
                 loo_states: np.ndarray | None = None, p_loo: float = 0.0):
        self.videos, self.task, self.state_idx, self.states = videos, task, state_idx, states
        self.success, self.keys, self.object_id = success, keys, object_id
        self.cross_idx = cross_idx if cross_idx is not None else np.full((len(videos), 1), -1)
        self.p_cross, self.cross_nearest = p_cross, cross_nearest
        if p_loo > 0 and loo_states is None:
            raise ValueError("p_loo > 0 needs loo_states")
        self.loo_states, self.p_loo = loo_states, p_loo

    def __len__(self) -> int:
        return len(self.videos)

    def __getitem__(self, i: int) -> dict:
        j = int(self.state_idx[i])
        alts = self.cross_idx[i][self.cross_idx[i] >= 0]
        if not len(alts):
            cross = -1
        elif self.p_cross > 0:  # training: torch's global RNG, seeded by Lightning's seed_everything
            cross = int(alts[torch.randint(len(alts), ()).item()])
            if j >= 0 and torch.rand(()).item() < self.p_cross:
                j = cross
        else:  # evaluation: a fixed choice per clip (the nearest layout's), so val losses compare across runs
            cross = int(alts[0] if self.cross_nearest else alts[i % len(alts)])
        state = self.states[max(j, 0)]
        if self.p_loo > 0 and j >= 0 and j == self.state_idx[i] and not np.isnan(self.loo_states[j, 0]) \
                and torch.rand(()).item() < self.p_loo:
            state = self.loo_states[j]
        return {
            "video": to_model(self.videos[i]),
            "task": torch.tensor(int(self.task[i])),
            "state": torch.from_numpy(state),
            "has_state": torch.tensor(j >= 0),
            "cross_state": torch.from_numpy(self.states[max(cross, 0)]),
            "has_cross": torch.tensor(cross >= 0),
            "success": torch.tensor(bool(self.success[i])),
        }


def layout_of(rows) -> np.ndarray:
    """Each index row's layout; indexes written before the ``layout`` column had one layout per seed."""
    if "layout" in rows.columns:
        return rows["layout"].to_numpy()
    return rows["seed"].to_numpy()


def load_clips(raw: Path, emb_dir: Path, split: str | list[str], tasks: list[str], resolution: int,
               n_frames: int = 8, keep_full: bool = False, state: str = "pca",
               p_cross: float = 0.0, cross_nearest: int = 0,
               p_loo: float = 0.0) -> tuple[ClipSet, np.ndarray | None]:
    """Clips of ``split`` for ``tasks``; with ``keep_full`` also the 8 subsampled frames at full size."""
    if p_loo > 0 and state != "pca":
        raise ValueError(f"train.p_loo reprojects the PCA embedding: it needs train.state: pca (got {state!r})")
    splits = [split] if isinstance(split, str) else list(split)
    index = read_index(Path(raw) / "index.parquet")
    rows = index[index["task"].isin(tasks) & index["split"].isin(splits)].reset_index(drop=True)
    if rows.empty:
        raise ValueError(f"no episodes of {tasks} in split {splits} of {raw}/index.parquet")
    states, loo, state_of, train_by_theta, first_frame = [], [], {}, {}, {}
    first = index.groupby(["task", "object_id"]).head(1)
    layout = dict(zip(zip(first["task"], first["object_id"]), layout_of(first)))
    for task in tasks:
        emb = load_embeddings(Path(emb_dir) / f"{task}.npz")
        # each layout's first frame as the encoder saw it (frame 0 of the feature of its first episode)
        frame_dim = emb["raw"].shape[1] // n_frames
        for obj, feat in zip(emb["object_id"], emb["raw"]):
            first_frame.setdefault((task, layout[(task, int(obj))]), feat[:frame_dim])
        if p_loo > 0:
            objs = {int(o) for o in emb["object_id"]}
            z = leave_layout_out_pca(emb, {o: layout[(task, o)] for o in objs})
            loo.extend(z * np.float32(np.sqrt(z.shape[1])))
        for obj, vec, hid, spl in zip(emb["object_ids"], model_states(emb, state), emb["object_hidden"],
                                      emb["object_split"]):
            state_of[(task, int(obj))] = len(states)
            if spl == "train":
                train_by_theta.setdefault((task, str(hid)), []).append((layout[(task, int(obj))], len(states)))
            states.append(vec)
    dims = {v.shape[0] for v in states}
    if len(dims) != 1:
        raise ValueError(f"canonical embeddings of {tasks} have different sizes {sorted(dims)}")
    frames = load_frames(rows, Path(raw))
    videos, full = [], []
    for key in rows["key"]:
        f = frames.pop(key)
        f = f[subsample_indices(len(f), n_frames)]
        videos.append(resize_video(f, resolution))
        if keep_full:
            full.append(f)
    # per clip: training objects with its θ on other layouts (the clip's own layout excluded)
    cross = []
    for t, h, own in zip(rows["task"], rows["hidden"], layout_of(rows)):
        cand = [(lay, i) for lay, i in train_by_theta.get((t, h), []) if lay != own]
        if cross_nearest:
            dist = {lay: float(np.linalg.norm(first_frame[(t, lay)] - first_frame[(t, own)])) for lay, _ in cand}
            cand = sorted(cand, key=lambda c: (dist[c[0]], c[0]))[:cross_nearest]
        cross.append([i for _, i in cand])
    width = max([len(c) for c in cross] + [1])
    cross_idx = np.full((len(rows), width), -1, dtype=np.int64)
    for r, c in enumerate(cross):
        cross_idx[r, : len(c)] = c
    clips = ClipSet(
        videos=np.stack(videos),
        task=np.array([task_index(t) for t in rows["task"]], dtype=np.int64),
        state_idx=np.array([state_of.get((t, int(o)), -1) for t, o in zip(rows["task"], rows["object_id"])]),
        states=np.stack(states).astype(np.float32),
        success=rows["success"].to_numpy(bool),
        keys=list(rows["key"]),
        object_id=rows["object_id"].to_numpy(),
        cross_idx=cross_idx,
        p_cross=p_cross,
        cross_nearest=cross_nearest,
        loo_states=np.stack(loo).astype(np.float32) if p_loo > 0 else None,
        p_loo=p_loo,
    )
    return clips, (np.stack(full) if keep_full else None)


def sampling_weights(task: np.ndarray, success: np.ndarray, balance_tasks: bool,
                     success_share: float | None, task_shares: dict[int, float] | None = None) -> np.ndarray | None:
    """Relative per-clip sampling weights: every task equally likely (``balance_tasks``) and, within
    each group (a task, or all clips), successful clips drawn with total probability ``success_share``
    (None: their natural share). A group with only successes or only failures keeps all its weight on
    them. None when both are off (uniform shuffling). Each group's weights sum to 1 (balancing alone:
    1 / clips of the task).

    ``task_shares`` (task id → share of the draws, with ``balance_tasks``): those tasks get their share,
    the other tasks present split the rest equally (the door's 40 % beside the suite's 60 %); each
    group's weights then sum to its share."""
    if task_shares:
        if not balance_tasks:
            raise ValueError("train.task_shares sets each task's share of the draws: it needs train.balance_tasks: true")
        present = set(np.unique(task).tolist())
        missing = sorted(set(task_shares) - present)
        if missing:
            raise ValueError(f"train.task_shares names task ids {missing} that have no training clips")
        rest, given = present - set(task_shares), float(sum(task_shares.values()))
        if given > 1 + 1e-9 or (not rest and abs(given - 1) > 1e-9):
            raise ValueError(f"train.task_shares sum to {given:g}: they must leave a share for the other tasks "
                             "(sum < 1) or, naming every task, sum to 1")
        w = sampling_weights(task, success, True, success_share)
        share = {**{t: (1 - given) / len(rest) for t in rest}, **task_shares}
        return w * np.array([share[int(t)] for t in task])
    if not balance_tasks and success_share is None:
        return None
    groups = task if balance_tasks else np.zeros_like(task)
    w = np.zeros(len(task))
    for g in np.unique(groups):
        sel = groups == g
        n_s, n_f = int((sel & success).sum()), int((sel & ~success).sum())
        if success_share is None or n_s == 0 or n_f == 0:
            w[sel] = 1.0 / sel.sum()
        else:
            w[sel & success] = success_share / n_s
            w[sel & ~success] = (1.0 - success_share) / n_f
    return w


@dataclasses.dataclass(frozen=True)
class Source:
    """Where some of the training tasks' data lives: an episode store (``index.parquet`` + shards) and
    its embeddings folder (``<emb_dir>/<task>.npz``). The default model reads one (``data/raw``,
    ``data/embeddings/<encoder>``); the door's joint model adds ``data/door/raw`` beside it."""

    raw: Path
    emb_dir: Path
    tasks: tuple[str, ...]


def concat_clips(sets: list[ClipSet]) -> ClipSet:
    """One ClipSet of several (their clips in order; each set's state rows offset past the ones before).
    Same-θ alternatives (``cross_idx``) stay within their own set, as they are within a task."""
    if len(sets) == 1:
        return sets[0]
    first = sets[0]
    for s in sets[1:]:
        if (s.p_cross, s.cross_nearest, s.p_loo) != (first.p_cross, first.cross_nearest, first.p_loo):
            raise ValueError("concat_clips: the sets were loaded with different p_cross / cross_nearest / p_loo")
    if len({s.states.shape[1] for s in sets}) != 1:
        raise ValueError(f"state embeddings of different sizes {sorted({s.states.shape[1] for s in sets})}: "
                         "encode every source with the same encode.pca_dim")
    offsets = np.cumsum([0] + [len(s.states) for s in sets[:-1]])
    width = max(s.cross_idx.shape[1] for s in sets)
    cross = []
    for s, off in zip(sets, offsets):
        c = np.full((len(s), width), -1, dtype=np.int64)
        c[:, : s.cross_idx.shape[1]] = np.where(s.cross_idx >= 0, s.cross_idx + off, -1)
        cross.append(c)
    loo = None if first.loo_states is None else np.concatenate([s.loo_states for s in sets])
    return ClipSet(
        videos=np.concatenate([s.videos for s in sets]), task=np.concatenate([s.task for s in sets]),
        state_idx=np.concatenate([np.where(s.state_idx >= 0, s.state_idx + off, -1) for s, off in zip(sets, offsets)]),
        states=np.concatenate([s.states for s in sets]), success=np.concatenate([s.success for s in sets]),
        keys=[k for s in sets for k in s.keys], object_id=np.concatenate([s.object_id for s in sets]),
        cross_idx=np.concatenate(cross), p_cross=first.p_cross, cross_nearest=first.cross_nearest,
        loo_states=loo, p_loo=first.p_loo)


def has_split(source: Source, split: str | list[str]) -> bool:
    """Whether ``source`` holds episodes of its tasks in ``split``."""
    splits = [split] if isinstance(split, str) else list(split)
    index = read_index(Path(source.raw) / "index.parquet")
    return bool((index["task"].isin(source.tasks) & index["split"].isin(splits)).any())


def load_source_clips(sources: list[Source], split: str | list[str], resolution: int, keep_full: bool = False,
                      **kw) -> tuple[ClipSet, np.ndarray | None]:
    """:func:`load_clips` of each source, concatenated. A source without episodes in ``split`` is skipped
    (the door has no val split), unless no source has any."""
    have = [s for s in sources if has_split(s, split)]
    if not have:
        raise ValueError(f"no episodes in split {split} in any of {[str(s.raw) for s in sources]}")
    loaded = [load_clips(s.raw, s.emb_dir, split, list(s.tasks), resolution, keep_full=keep_full, **kw) for s in have]
    full = np.concatenate([f for _, f in loaded]) if keep_full else None
    return concat_clips([c for c, _ in loaded]), full


def make_datamodule(raw: Path, emb_dir: Path, tasks: list[str], resolution: int, batch_size: int,
                    num_workers: int = default("train", "num_workers"), seed: int = default("train", "seed"),
                    state: str = default("train", "state"), balance_tasks: bool = default("train", "balance_tasks"),
                    success_share: float | None = default("train", "success_share"),
                    p_cross: float = default("train", "p_cross"), cross_nearest: int = default("train", "cross_nearest"),
                    p_loo: float = default("train", "p_loo"), extra: tuple[Source, ...] = (),
                    draw_shares: dict[str, float] | None = None):
    """A LightningDataModule with the train split for fitting and the val split for val/loss (keyword
    defaults: the `train` params', ``ise.params.default``).

    ``balance_tasks``: training clips are drawn with replacement, each task equally likely (with
    ``draw_shares``, task → share of the draws (`train.task_shares`), the named tasks at their share). ``extra``: further
    sources whose tasks train beside ``tasks`` (from ``raw`` / ``emb_dir``).
    """
    import lightning as L

    sources = [Source(Path(raw), Path(emb_dir), tuple(tasks)), *extra]
    shares = {task_index(t): float(v) for t, v in (draw_shares or {}).items()} or None

    class VideoDataModule(L.LightningDataModule):
        def setup(self, stage: str | None = None) -> None:
            if not hasattr(self, "train_set"):
                self.train_set, _ = load_source_clips(sources, "train", resolution, state=state, p_cross=p_cross,
                                                      cross_nearest=cross_nearest, p_loo=p_loo)
                self.val_set, _ = load_source_clips(sources, "val", resolution, state=state,
                                                    cross_nearest=cross_nearest)

        def train_dataloader(self):
            g = torch.Generator().manual_seed(seed)
            w = sampling_weights(self.train_set.task, self.train_set.success, balance_tasks, success_share, shares)
            if w is not None:
                w = torch.as_tensor(w, dtype=torch.double)
                sampler = torch.utils.data.WeightedRandomSampler(w, len(w), replacement=True, generator=g)
                return torch.utils.data.DataLoader(self.train_set, batch_size=batch_size, sampler=sampler,
                                                   drop_last=True, num_workers=num_workers,
                                                   persistent_workers=num_workers > 0)
            return torch.utils.data.DataLoader(self.train_set, batch_size=batch_size, shuffle=True, drop_last=True,
                                               num_workers=num_workers, generator=g, persistent_workers=num_workers > 0)

        def val_dataloader(self):
            return torch.utils.data.DataLoader(self.val_set, batch_size=batch_size, shuffle=False,
                                               num_workers=num_workers)

    return VideoDataModule()
