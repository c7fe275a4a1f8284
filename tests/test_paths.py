"""References from data: splines against the analytic circle, file round trips, every bad file."""

import numpy as np
import pytest

from osc.paths import Sampled, envelope, horizon, load_reference, sample, save_reference
from osc.references import Circle, Constant, MinimumJerk
from osc.region import Region
from robots.errors import InvalidValueError, ModelFileError, NonFiniteError, OpspaceError, ShapeError

CIRCLE = Circle([1.5, 1.0], 0.4, 0.4, 4.0)  # r = 0.4 m, w = pi/2 rad/s: peaks 0.628 m/s, 0.987 m/s^2
T_DENSE = np.linspace(0.0, 4.0, 4001)


def _circle_samples(dt=0.01):
    t = np.arange(0.0, 4.0 + 1e-9, dt)
    return t, sample(CIRCLE, t)


# tolerances per spline at 100 Hz samples of the r = 0.4 m circle, worst over [0, 4] s including
# the ends (measured 6.8e-10 / 4.4e-7 / 1.7e-4, 6.3e-11 / 1.9e-8 / 2.0e-5, 1.2e-14 / 4.5e-12 / 1.4e-9;
# the quintic's floor is the round-off of its conversion to the power basis)
SPLINE_CASES = {
    "cubic spline through x": ((), (1e-9, 1e-6, 5e-4)),
    "cubic Hermite through x, xd": (("xd",), (1e-10, 1e-7, 1e-4)),
    "quintic Hermite through x, xd, xdd": (("xd", "xdd"), (1e-13, 1e-10, 1e-8)),
}


@pytest.mark.parametrize("case", SPLINE_CASES)
def test_spline_of_a_sampled_circle_reproduces_the_circle(case):
    given, tols = SPLINE_CASES[case]
    t, tg = _circle_samples()
    ref = Sampled(t, tg.x, **{k: getattr(tg, k) for k in given})
    got, want = sample(ref, T_DENSE), sample(CIRCLE, T_DENSE)
    for name, g, w, tol in zip(("x", "xd", "xdd"), got, want, tols, strict=True):
        err = np.abs(g - w).max()
        assert err < tol, f"{case=} {name}: max error {err:.3g} >= {tol}"


def test_sampled_holds_the_ends_at_rest():
    t, tg = _circle_samples(0.05)
    ref = Sampled(t, tg.x)
    before, after = ref.at(-1.0), ref.at(10.0)
    np.testing.assert_array_equal(before.x, tg.x[0])
    np.testing.assert_array_equal(after.x, tg.x[-1])
    for arr in (before.xd, before.xdd, after.xd, after.xdd):
        np.testing.assert_array_equal(arr, 0.0)
    assert ref.period == np.inf and ref.duration == pytest.approx(4.0) and horizon(ref) == pytest.approx(4.0)
    with pytest.raises(ValueError):
        ref.x[0, 0] = 0.0  # stored samples are read-only


def test_envelope_of_the_circle_is_analytic():
    env = envelope(CIRCLE)  # 1 ms samples of one period
    np.testing.assert_allclose(env.lo, [1.1, 0.2], atol=1e-6)  # centre (1.5, 0.6), r = 0.4
    np.testing.assert_allclose(env.hi, [1.9, 1.0], atol=1e-6)
    assert env.speed_peak == pytest.approx(0.4 * np.pi / 2, rel=1e-12)
    assert env.accel_peak == pytest.approx(0.4 * (np.pi / 2) ** 2, rel=1e-12)
    with pytest.raises(InvalidValueError, match="duration"):
        envelope(Constant([1.0, 2.0]))  # neither periodic nor with a duration
    assert envelope(Constant([1.0, 2.0]), duration=1.0).speed_peak == 0.0


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("given", [(), ("xd",), ("xd", "xdd")])
def test_save_load_round_trip(tmp_path, suffix, given):
    t, tg = _circle_samples(0.02)
    arrays = {k: getattr(tg, k) for k in given}
    path = tmp_path / f"path{suffix}"
    saved = save_reference(path, t, tg.x, **arrays)
    loaded = load_reference(path, m=2)
    for k, v in saved.arrays().items():
        np.testing.assert_array_equal(loaded.arrays()[k], v, err_msg=f"{suffix} {k}")  # %.17g is exact
    assert set(loaded.arrays()) == {"t", "x", *given}
    for tt in (0.0, 0.013, 1.7, 3.99):
        for a, b in zip(loaded.at(tt), saved.at(tt), strict=True):
            np.testing.assert_array_equal(a, b)
    assert not list(tmp_path.glob("*.tmp"))  # the atomic writer leaves no temporary file


def test_csv_with_axis_names_comments_and_free_column_order(tmp_path):
    t = np.linspace(0.0, 1.0, 6)
    ref = MinimumJerk([0.3, 0.0, 0.5], [0.3, 0.1, 0.5], 1.0)
    tg = sample(ref, t)
    rows = "\n".join(f"{x[2]},{ti},{x[0]},{x[1]}  # sample {i}" for i, (ti, x) in enumerate(zip(t, tg.x, strict=True)))
    path = tmp_path / "p.csv"
    path.write_text(f"# a 3-D move\nz,t,x,y\n{rows}\n")
    loaded = load_reference(path, m=3)
    np.testing.assert_allclose(loaded.x, tg.x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(loaded.t, t, rtol=0, atol=1e-15)


def _write_csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


SLOW = [(0.0, 1.5, 1.0), (1.0, 1.6, 1.0), (2.0, 1.7, 1.1), (3.0, 1.6, 1.1), (4.0, 1.5, 1.0)]


@pytest.mark.parametrize(
    "header, rows, kwargs, error, match",
    [
        ("t,x,y", [(0.0, 1.5, 1.0), (1.0, 1.6, 1.0), (0.5, 1.7, 1.1), (3.0, 1.6, 1.1)], {}, InvalidValueError,
         "strictly increasing"),
        ("t,x,y", [(0.0, 1.5, 1.0), (1.0, 1.6, 1.0), (1.0, 1.7, 1.1), (3.0, 1.6, 1.1)], {}, InvalidValueError,
         "strictly increasing"),
        ("t,x,y", [(0.0, 1.5, 1.0), (1.0, "nan", 1.0), (2.0, 1.7, 1.1), (3.0, 1.6, 1.1)], {}, NonFiniteError,
         "finite"),
        ("t,x,y", [(0.0, 1.5, 1.0), ("inf", 1.6, 1.0), (2.0, 1.7, 1.1), (3.0, 1.6, 1.1)], {}, NonFiniteError,
         "finite"),
        ("t,x,y", SLOW[:3], {}, InvalidValueError, "at least 4 samples"),
        ("t,x,y,xd,yd", [(0.0, 1.5, 1.0, 0, 0)], {}, InvalidValueError, "at least 2 samples"),
        ("t,x,y", [], {}, InvalidValueError, "at least"),
        ("t,x,y", SLOW, {"m": 3}, ShapeError, "dimension m = 3"),
        ("t,x0,x1,x2", [(r[0], r[1], r[2], 0.0) for r in SLOW], {"m": 2}, ShapeError, "dimension m = 2"),
        ("t,x,y", [(0.0, 1.5, 1.0), (0.1, 1.8, 1.0), (0.2, 1.5, 1.0), (0.3, 1.8, 1.0)], {"speed_max": 1.0},
         InvalidValueError, "too fast.*speed"),
        ("t,x,y", SLOW, {"accel_max": 0.01}, InvalidValueError, "too fast.*acceleration"),
        ("t,x,y", SLOW, {"region": Region([1.5, 1.0], [0.3, 0.3], 1.0, 1.0)}, InvalidValueError,
         "outside the region: expected axis 0"),
        ("t,x,y", SLOW, {"region": Region([1.5, 1.0, 0.0], [0.3, 0.3, 0.3], 1.0, 1.0)}, ShapeError, "the region"),
        ("time,x,y", SLOW, {}, ModelFileError, "no column 't'"),
        ("t,a,b", SLOW, {}, ModelFileError, "no position columns"),
        ("t,x,y,q", [r + (0.0,) for r in SLOW], {}, ModelFileError, "unknown columns \\['q'\\]"),
        ("t,x,y,xd", [r + (0.0,) for r in SLOW], {}, ModelFileError, "all of \\['xd', 'yd'\\] or none"),
        ("t,x,y,xdd,ydd", [r + (0.0, 0.0) for r in SLOW], {}, InvalidValueError, "need velocities"),
        ("t,x,x,y", [(r[0], r[1], r[1], r[2]) for r in SLOW], {}, ModelFileError, "repeated column"),
        ("t,x,y", [(0.0, 1.5), (1.0, 1.6, 1.0)], {}, ModelFileError, "numbers per row"),
        ("t,x,y", [(0.0, 1.5, "one"), (1.0, 1.6, 1.0)], {}, ModelFileError, "numbers per row"),
    ],
)  # fmt: skip
def test_every_bad_csv_gives_its_error(tmp_path, header, rows, kwargs, error, match):
    path = _write_csv(tmp_path / "bad.csv", header, rows)
    with pytest.raises(error, match=match) as info:
        load_reference(path, **kwargs)
    assert isinstance(info.value, OpspaceError)
    assert str(path) in str(info.value), "the message names the file"


def test_bad_files_and_npz_contents(tmp_path):
    with pytest.raises(ModelFileError, match="no such file"):
        load_reference(tmp_path / "missing.csv")
    with pytest.raises(ModelFileError, match="no such file"):
        load_reference(tmp_path / "missing.npz")
    (tmp_path / "empty.csv").write_text("# nothing\n")
    with pytest.raises(ModelFileError, match="empty file"):
        load_reference(tmp_path / "empty.csv")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a readable"):
        load_reference(tmp_path / "junk.npz")
    with pytest.raises(ModelFileError, match="expected a .csv or .npz"):
        load_reference(tmp_path / "path.txt")
    t = np.arange(5.0)
    np.savez(tmp_path / "no_x.npz", t=t)
    with pytest.raises(ModelFileError, match="missing arrays \\['x'\\]"):
        load_reference(tmp_path / "no_x.npz")
    np.savez(tmp_path / "extra.npz", t=t, x=np.zeros((5, 2)), v=np.zeros((5, 2)))
    with pytest.raises(ModelFileError, match="unknown arrays \\['v'\\]"):
        load_reference(tmp_path / "extra.npz")
    np.savez(tmp_path / "short_xd.npz", t=t, x=np.zeros((5, 2)), xd=np.zeros((4, 2)))
    with pytest.raises(ShapeError, match="xd: expected shape \\(5, 2\\)"):
        load_reference(tmp_path / "short_xd.npz")
    np.savez(tmp_path / "x_rows.npz", t=t, x=np.zeros((4, 2)))
    with pytest.raises(ShapeError, match="for 5 times"):
        load_reference(tmp_path / "x_rows.npz")
    np.savez(tmp_path / "t2d.npz", t=np.zeros((5, 1)), x=np.zeros((5, 2)))
    with pytest.raises(ShapeError, match="t: expected shape \\(K,\\)"):
        load_reference(tmp_path / "t2d.npz")
    np.savez(tmp_path / "nan.npz", t=t, x=np.c_[t, np.full(5, np.nan)])
    with pytest.raises(NonFiniteError, match="x: expected finite values"):
        load_reference(tmp_path / "nan.npz")
    np.savez(tmp_path / "text.npz", t=t, x=np.array(["a"] * 5))
    with pytest.raises(ModelFileError, match="dtype"):
        load_reference(tmp_path / "text.npz")
    with pytest.raises(InvalidValueError, match="suffix"):
        save_reference(tmp_path / "p.txt", t, np.zeros((5, 2)))
