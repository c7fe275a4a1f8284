"""Atomic saves and checked loads (robots.files).

Oracles: the file system itself (modes, link targets, folder listings); the original arrays
(a load either reproduces them bit for bit or raises ModelFileError).
"""

import io
import os
import stat
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robots import files
from robots.errors import InvalidValueError, ModelFileError
from robots.files import load_npz, save_npz_atomic, save_text_atomic

ARRAYS = {
    "w": np.linspace(-1.0, 1.0, 24).reshape(4, 6),
    "n": np.arange(5, dtype=np.int64),
    "name": np.array("planar3"),
    "flag": np.array([True, False]),
}
PATHS = ("unnamed", "named")  # the O_TMPFILE path and the portable one


@pytest.fixture(params=PATHS)
def write_path(request, monkeypatch):
    if request.param == "named":
        monkeypatch.setattr(files, "_TMPFILE_OK", [False])
    return request.param


@pytest.fixture
def umask():
    def set_mask(mask):
        os.umask(mask)

    old = os.umask(0o022)
    os.umask(old)
    yield set_mask
    os.umask(old)


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_a_new_file_respects_the_umask(tmp_path, umask, write_path, mask):
    umask(mask)
    save_text_atomic(tmp_path / "a.txt", "hello")
    mode = stat.S_IMODE(os.stat(tmp_path / "a.txt").st_mode)
    assert mode == 0o666 & ~mask, f"{write_path=} {oct(mode)=} {oct(mask)=}"
    assert (tmp_path / "a.txt").read_text() == "hello"


def test_a_replaced_file_keeps_its_mode(tmp_path, write_path):
    target = tmp_path / "a.npz"
    save_npz_atomic(target, ARRAYS)
    os.chmod(target, 0o640)
    save_npz_atomic(target, {"x": np.zeros(2)})
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640
    assert list(load_npz(target, ["x"])) == ["x"]


def test_a_symlink_is_followed_and_kept(tmp_path, write_path):
    target, link = tmp_path / "real.npz", tmp_path / "link.npz"
    save_npz_atomic(target, ARRAYS)
    link.symlink_to(target)
    save_npz_atomic(link, {"x": np.ones(3)})
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert _same(load_npz(target, ["x"]), {"x": np.ones(3)})
    dangling = tmp_path / "dangling.npz"
    dangling.symlink_to(tmp_path / "new.npz")
    save_npz_atomic(dangling, {"x": np.ones(1)})
    assert dangling.is_symlink() and (tmp_path / "new.npz").is_file()
    assert _leftovers(tmp_path) == []


def test_only_a_regular_file_is_written_over(tmp_path):
    (tmp_path / "folder").mkdir()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for dest, what in ((tmp_path / "folder", "a folder"), (fifo, "not a regular file")):
        with pytest.raises(ModelFileError, match=what):
            save_text_atomic(dest, "x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and (tmp_path / "folder").is_dir()
    if os.path.exists("/dev/null"):  # a character device, also through a symlink to it
        link = tmp_path / "null_link"
        link.symlink_to("/dev/null")
        with pytest.raises(ModelFileError, match="not a regular file"):
            save_npz_atomic(link, ARRAYS)
        assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    with pytest.raises(ModelFileError, match="does not exist"):
        save_text_atomic(tmp_path / "missing" / "a.txt", "x")
    expected = ["fifo", "folder"] + (["null_link"] if os.path.exists("/dev/null") else [])
    assert sorted(p.name for p in tmp_path.iterdir()) == expected, "nothing may be created"


@pytest.mark.parametrize("fault", [KeyboardInterrupt, OSError(28, "No space left on device")])
def test_a_failed_save_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, write_path, fault):
    target = tmp_path / "a.npz"
    save_npz_atomic(target, ARRAYS)
    before = target.read_bytes()

    def broken_fsync(fd):
        raise fault

    monkeypatch.setattr(os, "fsync", broken_fsync)
    expected = KeyboardInterrupt if fault is KeyboardInterrupt else ModelFileError
    with pytest.raises(expected):
        save_npz_atomic(target, {"x": np.zeros(1000)})
    monkeypatch.undo()
    assert target.read_bytes() == before, f"{write_path=}: the old file changed"
    assert _leftovers(tmp_path) == [], f"{write_path=}: temporary files left"


def test_a_failed_rename_leaves_no_temporary(tmp_path, monkeypatch, write_path):
    def broken_replace(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(ModelFileError, match="could not be written"):
        save_text_atomic(tmp_path / "a.txt", "x")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


# -- loading ---------------------------------------------------------------------------------------
def _npz_bytes(arrays=ARRAYS, compressed=False) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


PAYLOADS = {"stored": _npz_bytes(), "compressed": _npz_bytes(compressed=True)}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(sorted(PAYLOADS)),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=3),
    cut=st.one_of(st.none(), st.floats(0.0, 1.0, exclude_max=True)),
)
def test_a_corrupt_file_is_a_model_file_error_never_garbage(tmp_path, kind, flips, cut):
    data = bytearray(PAYLOADS[kind])
    for where, xor in flips:
        data[int(where * len(data))] ^= xor
    if cut is not None:
        data = data[: int(cut * len(data))]
    path = tmp_path / "corrupt.npz"
    path.write_bytes(bytes(data))
    try:
        got = load_npz(path, tuple(ARRAYS))
    except ModelFileError:
        return
    # a flip the archive does not depend on (a timestamp, a central-directory field zipfile
    # ignores) may load: then exactly the original arrays
    assert _same(got, ARRAYS), f"{kind=} {flips=} {cut=}: garbage loaded"


def _saved(tmp_path, name, payload: bytes):
    path = tmp_path / name
    path.write_bytes(payload)
    return path


CRAFTED = {
    "complex": {"w": np.ones(3) + 1j},
    "bytes": {"name": np.array(b"planar3")},
    "structured": {"w": np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])},
    "datetime": {"t": np.array(["2026-01-01"], dtype="datetime64[D]")},
    "nan": {"w": np.array([1.0, np.nan])},
    "inf": {"w": np.array([-np.inf, 0.0])},
    "nan_float32": {"w": np.array([np.nan], dtype=np.float32)},
}


@pytest.mark.parametrize("case", CRAFTED)
def test_crafted_fields_are_model_file_errors(tmp_path, case):
    path = _saved(tmp_path, "crafted.npz", _npz_bytes({**ARRAYS, **CRAFTED[case]}))
    with pytest.raises(ModelFileError, match="expected"):
        load_npz(path, ("w",))


def test_other_crafted_files_are_model_file_errors(tmp_path):
    obj = io.BytesIO()
    np.savez(obj, w=np.array([{"a": 1}], dtype=object))  # pickled: refused without allow_pickle
    npy = io.BytesIO()
    np.save(npy, np.ones(3))
    zipped = io.BytesIO()
    with zipfile.ZipFile(zipped, "w") as zf:
        zf.writestr("w.npy", b"not an array")
    cases = {
        "object": obj.getvalue(),
        "npy": npy.getvalue(),
        "empty": b"",
        "text": b"t,x\n0,1\n",
        "zip_of_junk": zipped.getvalue(),
        "pickle": b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00K\x01.",
    }
    for name, payload in cases.items():
        with pytest.raises(ModelFileError):
            load_npz(_saved(tmp_path, f"{name}.npz", payload), ())
    with pytest.raises(ModelFileError, match="no such file"):
        load_npz(tmp_path / "missing.npz", ())
    with pytest.raises(ModelFileError, match="a folder|not a readable"):
        load_npz(tmp_path, ())


def test_kinds_nonfinite_and_required(tmp_path):
    path = tmp_path / "a.npz"
    save_npz_atomic(path, {**ARRAYS, "gap": np.array([np.nan, 1.0])})
    assert np.isnan(load_npz(path, ("w",), nonfinite=("gap",))["gap"][0])
    with pytest.raises(ModelFileError, match="NaN or infinity"):
        load_npz(path, ("w",))
    with pytest.raises(ModelFileError, match=r"'name' has dtype <U7, expected real"):
        load_npz(path, (), kinds={"name": "real"}, nonfinite=("gap",))
    with pytest.raises(ModelFileError, match=r"'w' has dtype float64, expected str"):
        load_npz(path, (), kinds={"w": "str"}, nonfinite=("gap",))
    with pytest.raises(ModelFileError, match=r"'w' has dtype float64, expected int"):
        load_npz(path, (), kinds={"w": "int"}, nonfinite=("gap",))
    with pytest.raises(ModelFileError, match=r"missing arrays \['tau'\]"):
        load_npz(path, ("w", "tau"), nonfinite=("gap",))
    with pytest.raises(InvalidValueError, match="valid: real, int, str"):
        load_npz(path, (), kinds={"w": "float"}, nonfinite=("gap",))
