"""Atomic file writing and checked reading: a crash never leaves half a file, and a corrupt
file gives a :class:`~robots.errors.ModelFileError`, not garbage."""

from __future__ import annotations

import io
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .errors import ModelFileError


def _write_atomic(path, payload: bytes) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_text_atomic(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: readers see the old or the new file."""
    _write_atomic(path, text.encode("utf-8"))


def save_npz_atomic(path, arrays: dict) -> None:
    """Write ``arrays`` to ``path`` (.npz) atomically: readers see the old or the new file."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _write_atomic(path, buf.getvalue())


def load_npz(path, required) -> dict:
    """Read an .npz file and check it holds ``required`` keys; errors are ModelFileError."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError as exc:
        raise ModelFileError(f"{path}: no such file") from exc
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable .npz file ({exc})") from exc
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ModelFileError(f"{path}: missing arrays {missing}; expected {list(required)}")
    return arrays
