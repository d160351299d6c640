"""Reading the train stage's checkpoints with errors that name the file and the fix.

A missing checkpoint and an unreadable one (truncated by a full disk, overwritten, a partial copy)
end the same way: a message naming the file and how to get it back, instead of torch's unpickler
failing deep inside (``IndexError: pop from empty list`` for 1000 random bytes).
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

from ise.constants import CKPT_FILE

__all__ = ["CheckpointError", "CKPT_FILE", "fix_hint", "load_module", "read_checkpoint"]

_UNREADABLE = (RuntimeError, EOFError, IndexError, KeyError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile,
               AttributeError, TypeError)
"""What torch.load / Lightning raise on bytes that are not a checkpoint of these modules."""


class CheckpointError(FileNotFoundError):
    """A checkpoint the stage needs is missing or unreadable (the message says how to restore it)."""


def fix_hint(path: Path) -> str:
    """How to get the checkpoint at ``path`` back (restore from the DVC cache, or retrain)."""
    return (f"restore it with `dvc checkout {path.parent.parent}` (the DVC cache keeps the trained one), or delete "
            f"{path.parent} and run `dvc repro train` to train afresh")


def read_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict at ``path`` (torch.load, CPU); CheckpointError if missing or unreadable."""
    import torch

    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} is missing: run `dvc repro train`")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except _UNREADABLE as err:
        raise CheckpointError(f"checkpoint {path} is unreadable ({type(err).__name__}: {err}): the file is corrupt "
                              f"or truncated; {fix_hint(path)}") from err
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise CheckpointError(f"checkpoint {path} is not a Lightning checkpoint (no state_dict); {fix_hint(path)}")
    return ckpt


def load_module(cls: Any, path: str | Path, missing_hint: str = "run `dvc repro train`"):
    """``cls.load_from_checkpoint(path)`` on CPU; CheckpointError naming the file and the fix when the
    file is missing (``missing_hint``) or unreadable."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} is missing: {missing_hint}")
    read_checkpoint(path)  # unreadable bytes fail here, with the fix, rather than in Lightning
    try:
        return cls.load_from_checkpoint(path, map_location="cpu")
    except _UNREADABLE as err:
        raise CheckpointError(f"checkpoint {path} does not hold a {cls.__name__} ({type(err).__name__}: {err}); "
                              f"{fix_hint(path)}") from err
