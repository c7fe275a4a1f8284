"""MuJoCo simulation of a :class:`~robots.robot.Robot` under joint torques.

Integration is MuJoCo's semi-implicit Euler at ``dt`` (default 1 ms). After :meth:`Simulation.step`,
:attr:`Simulation.qacc` is the joint acceleration the applied command produced at the state it
was applied in: ``M(q) qacc + h(q, v) = u (+ mismatch terms)``. This is the signal learners
relabel their samples with.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable

import mujoco
import numpy as np

from .checks import as_flag, as_float, as_generator, as_vector, broadcast_vector, nonnegative
from .errors import InvalidValueError, ModelFileError, OpspaceError, SimulationError
from .files import load_npz, save_npz_atomic
from .robot import Robot


class Simulation:
    """Torque-controlled MuJoCo simulation of ``robot``.

    The mismatch options are all off by default; then the simulated dynamics are exactly those
    of ``robot.model``. Each option makes the plant differ from the nominal Pinocchio model:

    Args:
        robot: the robot (its ``mj_model`` is the plant unless an option changes it).
        dt: time step [s].
        payload: mass [kg] of a sphere rigidly attached at the task point.
        friction: joint viscous friction coefficient [N m s/rad]; scalar or shape (n,).
            Applied explicitly as ``-friction * v``, so ``qacc`` stays exact under Euler.
        armature: rotor inertia [kg m^2] added on every joint.
        torque_noise: standard deviation [N m] of Gaussian noise added to every command.
        joint_limits: let MuJoCo enforce the position limits (constraint forces then enter qacc).
        seed: seed or ``numpy.random.Generator`` of the torque noise.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        payload: float = 0.0,
        friction=0.0,
        armature: float = 0.0,
        torque_noise: float = 0.0,
        joint_limits: bool = False,
        seed=None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidValueError(f"robot: expected a robots.Robot (robots.load or robots.from_urdf), got {robot!r}")
        dt = as_float(dt, "dt", low=0.0, low_open=True, unit=" [s]")
        payload = as_float(payload, "payload", low=0.0, unit=" [kg]")
        armature = as_float(armature, "armature", low=0.0, unit=" [kg m^2]")
        torque_noise = as_float(torque_noise, "torque_noise", low=0.0, unit=" [N m]")
        joint_limits = as_flag(joint_limits, "joint_limits")
        self.robot = robot
        n = robot.nv
        self.friction = nonnegative(broadcast_vector(friction, n, "friction"), "friction", " [N m s/rad]")
        self.payload, self.armature, self.torque_noise = payload, armature, torque_noise
        rng = as_generator(seed)
        plant = robot.with_payload(payload) if payload > 0 else robot
        # a private copy: the robot's compiled model is shared, and the time step is ours alone
        self.model = copy.copy(plant.mujoco_model(joint_limits=joint_limits, armature=armature))
        self.model.opt.timestep = dt
        self.data = mujoco.MjData(self.model)
        self.dt = dt
        self._rng = rng
        self._steps = 0
        self.qacc = np.zeros(n)
        self.last_u = np.zeros(n)
        self.reset(robot.q_home)

    @property
    def mismatched(self) -> bool:
        """True when the plant differs from the nominal ``robot.model``."""
        return bool(self.payload or self.armature or self.torque_noise or np.any(self.friction))

    def reset(self, q=None, v=None) -> None:
        """Set the state (default: home configuration at rest) and time 0."""
        n = self.robot.nv
        q = self.robot.q_home if q is None else as_vector(q, n, "q")
        v = np.zeros(n) if v is None else as_vector(v, n, "v")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        self.data.qvel[:] = v
        mujoco.mj_forward(self.model, self.data)
        self.qacc = np.zeros(n)
        self._steps = 0

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad], shape (n,) (a copy)."""
        return self.data.qpos.copy()

    @property
    def v(self) -> np.ndarray:
        """Joint velocities [rad/s], shape (n,) (a copy)."""
        return self.data.qvel.copy()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def n_constraints(self) -> int:
        """Active constraint rows in the last step (joint limits, when enabled)."""
        return int(self.data.nefc)

    def step(self, u) -> None:
        """Apply joint torques ``u`` [N m], shape (n,), for one step of ``dt``.

        Raises :class:`~robots.errors.NonFiniteError` for a non-finite command and
        :class:`~robots.errors.SimulationError` if the state becomes non-finite or MuJoCo warns.
        """
        u = as_vector(u, self.robot.nv, "u")
        self.last_u = u
        qpos, qvel, qacc, applied, warnings, no_warning = self._buffers()
        # in place on MuJoCo's own buffers: each MjData attribute read builds a new array view
        if self.friction.tobytes() == bytes(self.friction.nbytes):
            applied[:] = u
        else:
            np.multiply(self.friction, qvel, out=applied)
            np.subtract(u, applied, out=applied)
        if self.torque_noise:
            applied += self.torque_noise * self._rng.standard_normal(u.shape)
        t = self.data.time
        mujoco.mj_step(self.model, self.data)
        self._steps += 1
        self.qacc = qacc.copy()
        # the counters' bytes against zeros, and Python sums of short lists: ~1 us each, where a
        # NumPy reduction on a 7-vector costs ~2-4 us and iterating the warning structs ~80 us
        # (a NaN or an infinity anywhere makes the sum non-finite)
        if warnings.tobytes() != no_warning or not math.isfinite(sum(qpos.tolist()) + sum(qvel.tolist())):
            self._raise_step_error(t, u)

    def _buffers(self):
        """Views of ``data``'s qpos, qvel, qacc, qfrc_applied and warning counters, and the bytes
        of zero counters; made once per MjData (views stay valid across ``mj_resetData`` and
        ``mj_step``)."""
        cached = self.__dict__.get("_views")
        if cached is None or cached[0] is not self.data:
            d = self.data
            counts = d.warning.number
            cached = self._views = (d, (d.qpos, d.qvel, d.qacc, d.qfrc_applied, counts, bytes(counts.nbytes)))
        return cached[1]

    def _raise_step_error(self, t: float, u: np.ndarray):
        counts = self.data.warning.number
        warned = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)]
        what = f"MuJoCo warning {', '.join(warned)}" if warned else "non-finite state"
        raise SimulationError(f"{what} at step {self._steps} (t = {t:.4f} s) after applying u = {u}")


@dataclasses.dataclass
class Log:
    """A recorded run. Arrays have one row per control step ``k``: the state ``(q, v)`` at
    time ``t`` when ``u`` was applied, the acceleration ``qacc`` it produced, and the task
    coordinates ``x`` of that state.

    Attributes:
        t: times [s], shape (K,).
        q, v, qacc, u: shape (K, n).
        x: task coordinates [m], shape (K, m).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qacc: np.ndarray
    u: np.ndarray
    x: np.ndarray

    FIELDS = ("t", "q", "v", "qacc", "u", "x")

    def save(self, path) -> None:
        """Write to ``.npz`` atomically (a temporary file in the same folder, then rename)."""
        save_npz_atomic(path, {f: getattr(self, f) for f in self.FIELDS})

    @classmethod
    def load(cls, path) -> Log:
        """Read a log written by :meth:`save`; a corrupt or foreign file raises ModelFileError."""
        arrays = load_npz(path, cls.FIELDS)
        k = len(arrays["t"])
        if any(len(arrays[f]) != k for f in cls.FIELDS):
            raise ModelFileError(f"{path}: arrays of unequal length {[arrays[f].shape for f in cls.FIELDS]}")
        return cls(**arrays)


def rollout(
    sim: Simulation,
    controller: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    duration: float,
    progress: Callable[[float], None] | None = None,
) -> Log:
    """Run ``u = controller(t, q, v)`` on ``sim`` for ``duration`` [s] from its current state.

    Returns a :class:`Log` of every step. ``progress(dt_sim)`` is called every 100 steps with
    the simulated seconds done since the last call (a progress bar's ``update``, say).

    Raises:
        InvalidValueError: a ``duration`` shorter than one step, a non-callable controller.
        ShapeError, NonFiniteError: a controller output that is not a finite vector of shape
            (n,) (named with the step and time; a scalar is not broadcast).
    """
    if not isinstance(sim, Simulation):
        raise InvalidValueError(f"sim: expected a robots.Simulation, got {sim!r}")
    for label, fn in (("controller", controller), ("progress", progress)):
        if not callable(fn) and not (label == "progress" and fn is None):
            raise InvalidValueError(f"{label}: expected a callable, got {fn!r}")
    duration = as_float(duration, "duration", low=0.0, low_open=True, unit=" [s]")
    steps = int(round(duration / sim.dt))
    if steps < 1:
        raise InvalidValueError(f"duration: expected at least one step of dt = {sim.dt:g} s, got {duration:g} s")
    n, robot = sim.robot.nv, sim.robot
    t = np.empty(steps)
    q, v, qacc, u = (np.empty((steps, n)) for _ in range(4))
    x = np.empty((steps, robot.m))
    for k in range(steps):
        t[k], q[k], v[k] = sim.time, sim.q, sim.v
        x[k] = robot.forward(q[k])[list(robot.task_rows)] if max(robot.task_rows) < 3 else robot.kinematics(q[k]).x
        uk = controller(t[k], q[k].copy(), v[k].copy())
        # checked before the row is written, so a scalar or a short vector is never broadcast
        if type(uk) is not np.ndarray or uk.shape != (n,) or uk.dtype != np.float64:
            uk = _controller_output(uk, n, k, t[k])
        u[k] = uk
        sim.step(u[k])
        qacc[k] = sim.qacc
        if progress is not None and k % 100 == 99:
            progress(100 * sim.dt)
    return Log(t=t, q=q, v=v, qacc=qacc, u=u, x=x)


def _controller_output(u, n: int, k: int, t: float) -> np.ndarray:
    """The controller's output ``u`` as a vector of shape (n,), or the error naming the step."""
    try:
        return as_vector(u, n, "u")
    except OpspaceError as exc:
        raise type(exc)(f"controller output at step {k} (t = {t:.4f} s): {exc}") from exc
