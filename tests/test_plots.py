"""The region plot: writes a PNG, draws the box's edges and one line per reference."""

import matplotlib.image
import numpy as np
import pytest

from opspace.plots import plot_region
from osc.region import Region, fit_named, random_references
from robots.errors import ShapeError

PNG = b"\x89PNG\r\n\x1a\n"


def test_plot_region_planar_with_visited_states(tmp_path):
    R = Region([1.5, 1.0], [0.8, 0.5], 1.0, 4.0)
    refs = random_references(R, 3, 0)
    rng = np.random.default_rng(0)
    path = tmp_path / "region.png"
    fig = plot_region(
        R, refs, path, visited_x=R.center + rng.uniform(-0.4, 0.4, (200, 2)) * [1, 0.6],
        visited_q=rng.normal(0, 1, (200, 3)), q_limits=(-np.pi, np.pi), joint_names=["j1", "j2", "j3"],
    )  # fmt: skip
    assert path.read_bytes()[:8] == PNG
    img = matplotlib.image.imread(path)
    assert img.shape[:2] == (550, 1100)  # 11 x 5.5 in at 100 dpi
    assert len(fig.axes) == 2
    assert len(fig.axes[0].lines) == 4 + len(refs)  # the box's 4 edges, one path per reference
    assert not list(tmp_path.glob("*.tmp"))


def test_plot_region_3d_and_bad_input(tmp_path):
    R = Region([0.307, 0.0, 0.487], [0.3, 0.3, 0.2], 0.5, 3.0)
    refs = [fit_named(R, k) for k in ("figure8", "circle", "point")]
    fig = plot_region(R, refs, tmp_path / "panda.png", labels=["figure8", "circle", "point"])
    assert (tmp_path / "panda.png").read_bytes()[:8] == PNG
    assert len(fig.axes[0].lines) == 12 + 3  # a box has 12 edges
    with pytest.raises(ShapeError, match="visited_x: expected shape \\(N, 3\\)"):
        plot_region(R, refs, None, visited_x=np.zeros((5, 2)))
    with pytest.raises(ShapeError, match="labels"):
        plot_region(R, refs, None, labels=["one"])
    with pytest.raises(ShapeError, match="dimension 2 or 3"):
        plot_region(Region([0.0], [1.0], 1.0, 1.0), [], None)


def test_plot_region_map_returns_the_figure_and_writes_only_when_asked(tmp_path):
    from opspace.experiments.learning import Result
    from opspace.experiments.plots import plot_region_map

    rng = np.random.default_rng(0)
    x = rng.uniform([1.1, 0.75], [1.9, 1.25], (50, 2))
    report = {
        "law": "khatib",
        "region": {"center_m": [1.5, 1.0], "size_m": [0.8, 0.5]},
        "heldout": {"trajectories": {"random0": {"median_rel_torque_err": 0.02}, "point": {"median_rel_torque_err": None}}},
    }
    region_map = {"_x": x, "_err": rng.uniform(0, 0.1, 50), "_supported": rng.uniform(size=50) > 0.2, "median": 0.05,
                  "supported_fraction": 0.8}  # fmt: skip
    result = Result(report, runs={}, evaluation={}, region_map=region_map)
    fig = plot_region_map(result)
    assert len(fig.axes) == 3 and not list(tmp_path.iterdir())  # map, colour bar, bars; no file
    assert "supported 80 %" in fig.axes[0].get_title()
    plot_region_map(result, tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 1000
