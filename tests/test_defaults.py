"""Robot knowledge with the robot: registered arms read their defaults from robot.toml; any
other arm gets defaults computed from its model, stable by construction (robots.defaults)."""

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import robots
from robots import defaults
from robots.errors import InvalidValueError, UnknownNameError

ERD = robots.example_robot_data_urdf
ARMS = [
    ("xarm_description/urdf/xarm7.urdf", "link_eef", ()),
    ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
    ("panda_description/urdf/panda.urdf", "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
]
PLANAR3_URDF = Path(robots.__file__).parent / "planar3" / "planar3.urdf"


def _quiet(*args, **kw):
    """``robots.from_urdf`` without its warnings (a computed home may say how it was chosen)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robots.from_urdf(*args, **kw)


def euler_spectral_radius(M, kp, kd, dt):
    """Spectral radius of the semi-implicit Euler map of M qdd = -Kp e - Kd v (the oracle)."""
    n = len(M)
    Minv = np.linalg.inv(M)
    A = np.eye(2 * n)
    # v' = v + dt a, e' = e + dt v' with a = -M^-1 (Kp e + Kd v)
    Av = np.hstack([-dt * Minv @ np.diag(kp), np.eye(n) - dt * Minv @ np.diag(kd)])
    Ae = np.hstack([np.eye(n), np.zeros((n, n))]) + dt * Av
    A = np.vstack([Ae, Av])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@pytest.mark.parametrize("relative, frame, lock", ARMS)
def test_computed_posture_gains_are_stable_for_the_full_inertia(relative, frame, lock):
    # margins hold at the home and at seeded states; the Euler map's spectral radius (an
    # independent oracle: eigenvalues of the 2n x 2n step) is < 1 there and at other states
    arm = robots.from_urdf(ERD(relative), frame, lock_joints=lock, defaults=None)
    if "panda" in relative:  # the registered defaults are data; recompute from the model
        arm.defaults = defaults.computed(arm, arm.q_home)
    post = arm.defaults.posture
    s = arm.defaults.stability
    assert s["damping"] <= defaults.DAMPING_MARGIN + 1e-12 and s["stiffness"] <= defaults.STIFFNESS_MARGIN + 1e-12
    for seed in range(5):
        q, _ = arm.random_state(100 + seed, margin=0.05)
        M = arm.kinematics(q).M
        assert euler_spectral_radius(M, post.kp, post.kd, 1e-3) < 1.0, f"{relative=} {seed=}"


def test_the_diagonal_rule_it_replaces_breaks_the_euler_bound_on_the_xarm7():
    # kd_i = min(10, 0.2 M_ii / dt) ignores the off-diagonal terms of M: a = eig(dt Kd, M) > 2
    arm = _quiet(ERD("xarm_description/urdf/xarm7.urdf"), "link_eef")
    M = arm.kinematics(0.5 * (arm.q_min + arm.q_max)).M  # at the middle of the limits
    kd = np.minimum(10.0, 0.2 * np.diag(M) / 1e-3)
    a = 1e-3 * scipy.linalg.eigh(np.diag(kd), M, eigvals_only=True)[-1]
    assert a > 2.0, f"{a=}"


def test_registered_defaults_come_from_the_robot_folder():
    panda = robots.load("panda")
    assert panda.defaults.source == "robots/panda/robot.toml"
    assert np.array_equal(panda.defaults.posture.kd, [10, 10, 10, 10, 2, 2, 0.5])
    kp, _ = panda.defaults.posture.gains("min_torque")
    assert np.all(kp == 100.0) and np.all(panda.defaults.posture.gains("khatib")[0] == 25.0)
    assert np.allclose(panda.defaults.reference.center, panda.kinematics(panda.q_home).x)
    # the same URDF under another name is the same arm: its defaults depend on the model, not the name
    other = robots.from_urdf(ERD(ARMS[2][0]), ARMS[2][1], lock_joints=ARMS[2][2], name="my_panda", q_home=panda.q_home)
    assert other.defaults.source == "computed from the model"


def test_a_singular_middle_of_the_limits_is_replaced_with_a_warning():
    # planar3 without its home: the middle of the limits is the stretched, singular arm
    with pytest.warns(UserWarning, match="near-singular"):
        arm = robots.from_urdf(PLANAR3_URDF, "ee", task_rows=(0, 1), gravity=(0, -9.81, 0))
    assert defaults.singular_ratio(arm.kinematics(arm.q_home).J) >= defaults.SINGULAR_RATIO


def test_a_regular_home_gives_no_warning():
    # the Panda's middle of the limits: well conditioned, its region inside the workspace
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robots.from_urdf(ERD(ARMS[2][0]), ARMS[2][1], lock_joints=ARMS[2][2], name="my_panda")


def test_default_reference_is_sized_from_the_reach_in_a_vertical_plane():
    arm = robots.from_urdf(ERD("xarm_description/urdf/xarm7.urdf"), "link_eef")
    ref = arm.defaults.reference
    assert 0.02 <= ref.a <= 0.15 and ref.b == pytest.approx(ref.a / 2)
    assert np.allclose(ref.e2, [0, 0, 1]) and abs(ref.e1 @ ref.e2) < 1e-12


URDF_HEAD = '<?xml version="1.0"?>\n<robot name="t">\n'
LINK = (
    '<link name="{n}"><inertial><mass value="1"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>\n'
)


def _urdf(tmp_path, joints: str, links=("base", "l1")) -> Path:
    path = tmp_path / "arm.urdf"
    path.write_text(URDF_HEAD + "".join(LINK.format(n=n) for n in links) + joints + "</robot>\n")
    return path


def test_continuous_joints_are_refused_clearly(tmp_path):
    path = _urdf(
        tmp_path,
        '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>\n',
    )
    with pytest.raises(InvalidValueError, match=r"nq = 2 != nv = 1.*lock them"):
        robots.from_urdf(path, "l1")


def test_malformed_and_missing_urdfs_raise_from_the_package(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(InvalidValueError, match="could not be parsed"):
        robots.from_urdf(bad, "a")
    with pytest.raises(InvalidValueError, match="does not exist"):
        robots.from_urdf(tmp_path / "none.urdf", "a")


def test_frame_names_are_resolved_or_reported(tmp_path):
    joint = (
        '<joint name="{n}" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="{o} 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>\n'
    )
    # a link and a joint of the same name at the same place: the link is taken
    same = _urdf(tmp_path, joint.format(n="l1", o=0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # one joint: whatever its conditioning, the frame is the point
        arm = robots.from_urdf(same, "l1", task_rows=(0, 1))
    assert arm.model.frames[arm.frame_id].type.name == "BODY"
    with pytest.raises(UnknownNameError, match="valid: .*l1"):
        robots.from_urdf(same, "tool")


def test_a_users_spatial_arm_starts_learning_over_the_region_behind_the_nominal_law():
    """The derived region settings reach a URDF arm: over the region the nominal law drives
    immature states while it learns (both kinds), 9 samples per coefficient of a field's model
    (3n + 1 = 22 on 7 joints), the projected weighting on this light-wristed arm; the
    figure-eight preset is untouched."""
    from opspace.experiments.learning import Spec, plan

    arm = robots.from_urdf(ERD("xarm_description/urdf/xarm7.urdf"), "link_eef")
    osc = plan(arm, Spec())
    settings = (osc.train_fallback, osc.maturity, osc.maturity_context, osc.config.width_q, osc.config.weighting)
    assert settings == ("nominal", 9.0 * 22, True, 0.1, "projected")
    rv = plan(arm, Spec(kind="resolved_velocity"))
    assert (rv.train_fallback, rv.maturity) == ("nominal", 200.0)
    preset = plan(arm, Spec(curriculum="figure8", heldout=0))
    assert (preset.train_fallback, preset.maturity, preset.config.width_q) == ("none", 0.0, 0.05)


# -- the region inside the well-conditioned workspace ----------------------------------------------
XARM7 = ERD("xarm_description/urdf/xarm7.urdf")


def reach_bound(robot) -> float:
    """Upper bound [m] on the task point's distance from the first joint's origin: the sum of
    the (configuration-independent) distances between consecutive joint origins and the tool
    (triangle inequality along the chain)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_home)
    points = [data.oMi[i].translation for i in range(1, robot.model.njoints)]
    points.append(data.oMf[robot.frame_id].translation)
    return float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:], strict=False)))


def _far_corner(robot, region, q):
    """The corner of ``region``'s box farthest from the first joint's origin at ``q`` [rad], and that distance [m]."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    base = data.oMi[1].translation
    signs = np.array(list(np.ndindex(2, 2, 2))) * 2.0 - 1.0
    corners = region.center + 0.5 * signs * region.size
    d = np.linalg.norm(corners - base, axis=1)
    return corners[int(np.argmax(d))], float(np.max(d))


def test_rest_configuration_is_where_the_khatib_null_space_torque_vanishes():
    # oracle: at rest N^T u1 = 0 with N^T = I - J^T Jbar^T (Khatib 1987) and x(q) = target,
    # both computed here from the full model (M enters N, not the solver)
    arm = robots.load("panda")
    kp = arm.defaults.posture.kp
    target = arm.kinematics(arm.q_home).x + np.array([0.1, -0.12, 0.08])
    q, miss, ratio = defaults.rest_configuration(arm, arm.q_home, kp, target)
    snap = arm.kinematics(q)
    J, Minv = snap.J, snap.Minv
    Jbar = Minv @ J.T @ np.linalg.inv(J @ Minv @ J.T)
    u1 = -kp * (q - arm.q_home)
    null_torque = u1 - J.T @ (Jbar.T @ u1)
    assert miss < 1e-8 and np.linalg.norm(snap.x - target) < 1e-8, f"{miss=}"
    assert np.linalg.norm(null_torque) < 1e-8 * np.linalg.norm(u1), f"{null_torque=} {u1=}"
    assert 0.05 < ratio <= 1.0


def test_the_middle_of_the_xarm7_limits_has_a_region_partly_out_of_reach():
    # oracle: the region's farthest corner is beyond the triangle-inequality bound on the reach,
    # so the check must report a miss of at least the difference
    arm = _quiet(XARM7, "link_eef")
    mid = 0.5 * (arm.q_min + arm.q_max)
    old = defaults.computed(arm, mid, check_region=False)
    _, far = _far_corner(arm, old.region, mid)
    bound = reach_bound(arm)
    assert far > bound, f"{far=} {bound=}"
    check = defaults.region_check(arm, mid, old.posture.kp, old.region.center, old.region.size)
    assert not check.passed and check.miss_m >= far - bound - 1e-6, f"{check=} {far - bound=}"


@pytest.mark.parametrize("relative, frame", [(ARMS[0][0], ARMS[0][1]), (ARMS[1][0], ARMS[1][1])])
def test_a_home_near_the_edge_of_the_workspace_is_pulled_in_with_a_warning(relative, frame):
    # xArm7 (middle of the limits at 89 % of the reach) and UR5 (stretched): the computed home
    # is moved until its region passes; every corner then within the reach bound
    with pytest.warns(UserWarning, match="pulled in"):
        arm = robots.from_urdf(ERD(relative), frame)
    d = arm.defaults
    check = defaults.region_check(arm, d.home, d.posture.kp, d.region.center, d.region.size)
    assert check.passed and check.ratio >= defaults.SINGULAR_RATIO, f"{relative=} {check=}"
    _, far = _far_corner(arm, d.region, d.home)
    assert far < reach_bound(arm), f"{relative=} {far=}"
    assert np.all(d.home >= arm.q_min) and np.all(d.home <= arm.q_max)
    assert np.allclose(d.region.center, arm.kinematics(d.home).x) and np.allclose(d.reference.center, d.region.center)


def test_a_given_home_near_the_edge_keeps_its_home_and_shrinks_its_region():
    arm = _quiet(XARM7, "link_eef")
    mid = 0.5 * (arm.q_min + arm.q_max)
    full = defaults.computed(arm, mid, check_region=False)
    with pytest.warns(UserWarning, match="shrunk by"):
        d = defaults.computed(arm, mid)
    factor = d.region.size[0] / full.region.size[0]
    assert np.array_equal(d.home, mid) and factor in defaults.REGION_SHRINK
    assert d.reference.a == pytest.approx(factor * full.reference.a) and d.reference.b == pytest.approx(
        factor * full.reference.b
    )
    check = defaults.region_check(arm, mid, d.posture.kp, d.region.center, d.region.size)
    assert check.passed, f"{check=}"


@pytest.mark.parametrize("name", ["planar3", "panda"])
def test_registered_regions_pass_the_check_and_are_their_tables(name):
    arm = robots.load(name)
    d = arm.defaults
    table = defaults.read_table(Path(robots.__file__).parent / name / "robot.toml")["defaults"]
    assert np.allclose(d.region.size, table["region"]["size"]) and np.allclose(d.home, table["home"])
    check = defaults.region_check(arm, d.home, d.posture.kp, d.region.center, d.region.size)
    assert check.passed and check.ratio > 0.3, f"{name=} {check=}"


def test_the_xarm7_khatib_loop_reaches_the_far_corner_of_its_computed_region():
    # the worst point of the region (farthest corner from the first joint), from home at rest by
    # a 2 s minimum-jerk move: sub-millimetre tracking within the torque limits (the middle of the
    # limits' region put this corner 12 cm out of reach)
    from osc.controller import Controller
    from osc.evaluation import track
    from osc.laws import PointwiseOptimal
    from osc.references import MinimumJerk

    arm = _quiet(XARM7, "link_eef")
    corner, _ = _far_corner(arm, arm.defaults.region, arm.q_home)
    ref = MinimumJerk(arm.kinematics(arm.q_home).x, corner, 2.0)
    m = track(arm, Controller(arm, PointwiseOptimal("khatib"), ref), ref, 1, cycle_s=2.5).metrics
    assert m["rmse_m"] < 0.5e-3 and m["max_abs_torque_over_limit"] < 1.0, (
        f"{m['rmse_m']=} {m['max_abs_torque_over_limit']=}"
    )
