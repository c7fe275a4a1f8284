"""Atomic file writing and checked reading: a crash never leaves half a file, and a corrupt
file gives a :class:`~robots.errors.ModelFileError`, not garbage.

Writing (:func:`save_text_atomic`, :func:`save_npz_atomic`):

* The payload goes to a temporary file in the destination's folder, is flushed and fsynced,
  then renamed over the destination (``os.replace``, atomic on POSIX): a reader sees the old
  file or the new one, never a mix. The temporary file is removed on any failure, including
  ``KeyboardInterrupt``. On Linux it is first an unnamed ``O_TMPFILE`` that only gets a name
  just before the rename, so even ``kill -9`` during the write leaves nothing behind.
* Symbolic links are followed deliberately: saving to a link replaces the file the link
  points to and keeps the link (a dangling link gets its target created).
* Only a regular file or a new name is written over. A folder, device, FIFO or socket at the
  destination, or a missing destination folder, is a :class:`ModelFileError` raised before
  anything is written.
* Permissions: a new file gets ``0o666 & ~umask`` (what ``open(path, "w")`` gives); a
  replaced file keeps its mode.

Reading (:func:`load_npz`): every failure of the archive or of its members (bad zip
structure, CRC mismatch, truncation, object arrays, unsupported dtypes, non-finite values) is a
:class:`ModelFileError` naming the file and what was expected.
"""

from __future__ import annotations

import io
import os
import secrets
import stat
import tempfile
from pathlib import Path

import numpy as np

from .errors import InvalidValueError, ModelFileError

_TMPFILE_OK = [hasattr(os, "O_TMPFILE")]
"""Whether the unnamed ``O_TMPFILE`` path works here (cleared at its first failure, so that a
file system without it does not pay for two writes per save)."""

KINDS = {"real": "biuf", "int": "biu", "str": "U"}
"""Array kinds :func:`load_npz` accepts, by name: numpy ``dtype.kind`` letters of each."""


def _destination(path) -> Path:
    """The file a save to ``path`` writes: symlinks resolved, checked to be writable over."""
    path = Path(os.path.realpath(os.fspath(path)))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot inspect the destination ({exc})") from exc
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file (device, FIFO or socket)"
        raise ModelFileError(f"{path}: expected a regular file or a new file name, got {kind}")
    if not path.parent.is_dir():
        raise ModelFileError(f"{path}: the folder {str(path.parent)!r} does not exist")
    return path


def _new_file_mode() -> int:
    # os.umask can only be read by setting it; /proc tells it without the race where available
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _write_atomic(path, payload: bytes, use_tmpfile: bool = True) -> None:
    """Write ``payload`` to ``path`` atomically (see the module docstring).

    ``use_tmpfile=False`` skips the Linux ``O_TMPFILE`` path; the named temporary file is also
    what runs wherever ``O_TMPFILE`` or naming it through ``/proc`` is not supported.
    """
    path = _destination(path)
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = _new_file_mode()
    tmp = None
    try:
        tmp = _write_unnamed(path, payload, mode) if use_tmpfile else None
        if tmp is None:
            tmp = _write_named(path, payload, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            _unlink_quietly(tmp)
        if isinstance(exc, OSError):
            raise ModelFileError(f"{path}: could not be written ({exc})") from exc
        raise


def _fill(fd: int, payload: bytes, mode: int) -> None:
    with os.fdopen(fd, "wb", closefd=False) as fh:
        fh.write(payload)
        fh.flush()
        os.fchmod(fh.fileno(), mode)
        os.fsync(fh.fileno())


def _unlink_quietly(name: str) -> None:
    try:
        os.unlink(name)
    except FileNotFoundError:
        pass


def _write_named(path: Path, payload: bytes, mode: int) -> str:
    """``payload`` in a new named temporary file beside ``path`` (removed if this fails)."""
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        _fill(fd, payload, mode)
    except BaseException:
        _unlink_quietly(tmp)
        raise
    finally:
        os.close(fd)
    return tmp


def _write_unnamed(path: Path, payload: bytes, mode: int) -> str | None:
    """``payload`` in an unnamed ``O_TMPFILE`` file beside ``path``, named only once complete;
    None where the kernel or the file system does not support it."""
    if not _TMPFILE_OK[0]:
        return None
    try:
        fd = os.open(path.parent, os.O_TMPFILE | os.O_WRONLY, 0o600)
    except OSError:
        _TMPFILE_OK[0] = False
        return None
    try:
        _fill(fd, payload, mode)
        for _ in range(100):
            name = str(path.parent / f"{path.name}.{secrets.token_hex(4)}.tmp")
            try:
                os.link(f"/proc/self/fd/{fd}", name, follow_symlinks=True)
                return name
            except FileExistsError:
                continue
            except OSError:  # no /proc, or linkat refused (some sandboxes): use a named file
                _TMPFILE_OK[0] = False
                return None
        return None
    finally:
        os.close(fd)


def save_bytes_atomic(path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` atomically: readers see the old or the new file (a figure,
    a video, any bytes)."""
    _write_atomic(path, payload)


def save_text_atomic(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: readers see the old or the new file."""
    _write_atomic(path, text.encode("utf-8"))


def save_npz_atomic(path, arrays: dict) -> None:
    """Write ``arrays`` to ``path`` (.npz) atomically: readers see the old or the new file."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _write_atomic(path, buf.getvalue())


def load_npz(path, required, kinds=None, nonfinite=()) -> dict:
    """Read an .npz file and check what it holds; every failure is a ModelFileError.

    Args:
        path: the file.
        required: names of arrays that must be present.
        kinds: optional ``{name: kind}`` with kind one of :data:`KINDS` (``"real"``: bool,
            integer or float; ``"int"``: bool or integer; ``"str"``: unicode).
        nonfinite: names of float arrays allowed to hold NaN or infinity; every other float
            array must be finite.

    Arrays not named in ``kinds`` must be real (bool, integer, float) or unicode strings;
    complex, object, structured, bytes and date arrays are refused.

    Returns:
        ``{name: array}`` of every array in the file.
    """
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ModelFileError(f"{path}: a single .npy array, expected an .npz archive")
        with z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError as exc:
        raise ModelFileError(f"{path}: no such file") from exc
    except ModelFileError:
        raise
    except Exception as exc:  # zipfile, zlib, numpy's format parser: whatever a corrupt byte triggers
        raise ModelFileError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from exc
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ModelFileError(f"{path}: missing arrays {missing}; expected {list(required)}")
    kinds = dict(kinds or {})
    unknown = {k: v for k, v in kinds.items() if v not in KINDS}
    if unknown:
        raise InvalidValueError(f"kinds: unknown kinds {unknown}; valid: {', '.join(KINDS)}")
    for name, arr in arrays.items():
        if not isinstance(arr, np.ndarray):  # a zip member that is not an .npy array: numpy hands its bytes
            raise ModelFileError(f"{path}: member {name!r} is not an .npy array")
        kind = kinds.get(name)
        allowed = KINDS[kind] if kind else KINDS["real"] + KINDS["str"]
        if arr.dtype.kind not in allowed:
            want = f"{kind} ({allowed})" if kind else "real or str"
            raise ModelFileError(f"{path}: array {name!r} has dtype {arr.dtype}, expected {want}")
        if arr.dtype.kind == "f" and name not in nonfinite and not np.all(np.isfinite(arr)):
            raise ModelFileError(f"{path}: array {name!r} holds NaN or infinity, expected finite values")
    return arrays
