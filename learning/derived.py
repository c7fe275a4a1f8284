r"""Learner settings over a training region, derived from the arm's model instead of tuned per arm.

One set of rules for every arm (a registered one or a user's from URDF); a robot's own
``[learner.<kind>.region]`` table still goes on top of them (a per-arm override), but no
registered arm carries one. Measured (BENCHMARKS.md) on planar3 and the Panda, and checked on an
arm never used to choose them (the xArm7 from URDF):

* **the local model** (any arm): the bias as a learned rigid-body model (the kinematic regressor of
  Atkeson, An & Hollerbach 1986, :mod:`learning.priors`) beside fields over ``q`` whose local
  models are linear in the point-wise optimal law's own features (Peters & Schaal, IJRR 2008,
  :mod:`learning.inputs`);
* **field width** :data:`WIDTH` and **forgetting** :data:`FORGETTING`: shared (a wider field needs
  fewer samples to mature; narrower fields did not lower the error of this local model);
* **exploration** ``sigma`` from the nominal inertia and the metric: the shaped exploration
  ``eps = sigma L xi`` (``L L^T = N^-1``) accelerates the joints by ``M^-1 eps``, of covariance
  ``sigma^2 M^-1 N^-1 M^-1``; ``sigma`` is chosen so that its RMS per joint at the home is
  :data:`EXPLORATION_ACCEL`:

  .. math:: \sigma = a \sqrt{n} / \| M^{-1} L \|_F .

  Too little exploration leaves the fields' task part unexcited, too much is the null-space error
  the learned law is left with (it is proportional to the noise); the tuned values of planar3
  (0.3) and the Panda (0.1) are the same acceleration (0.60 and 0.56 rad/s^2), while on the
  xArm7, whose wrist is 70 times lighter than the Panda's, the Panda's ``sigma`` is 3.3 rad/s^2;
* **reward weighting** by the noise the context baseline's cost carries: at a state the baseline
  cost ``||u - u1||_N^2 - ||mu - u1||_N^2`` has the cross term ``2 (mu - u1)^T N eps``, of standard
  deviation about ``2 sigma ||g||_N`` at rest, against the null-space signal ``sigma^2 (n - m)``
  it weights by; their ratio at the home

  .. math:: \rho = 2 \|g\|_N / (\sigma \sqrt{n - m})

  is 78 on planar3, 254 on the Panda and 1133 on the xArm7 (whose Khatib metric ``M^-1`` is
  dominated by a wrist 70 times lighter). Up to :data:`BASELINE_NOISE_LIMIT` the context baseline
  with its adaptive temperature (``"baseline"``), above it the exact null-space cost under the
  nominal model (``"projected"``, fixed ``tau sigma^2``). Measured: the projected cost on planar3
  4.3 % of ``||u*||`` against 0.10 %, the baseline on the xArm7 14 % of ``||u* - h||`` against
  3.6 % (3 minutes, seed 1); the limit lies between the arms measured, so a fourth arm near it
  is the rule's weakest case;
* **support**: the nominal analytic law drives (explored and recorded) where too few effective
  samples stand behind a prediction: for a torque law :data:`SAMPLES_PER_PARAMETER` per
  coefficient of a field's local model (``3n + 1``: 90 on a 3-joint arm, 198 on a 7-joint one),
  counted at the query's context (a field drives only at contexts like those it saw); for the
  velocity law :data:`RATE_MATURITY` of the field's samples.
"""

from __future__ import annotations

import math

import numpy as np

WIDTH = 0.1
"""Field width over ``q`` [rad]."""
FORGETTING = 0.9999
"""Forgetting factor of the local fits per sample [-] (a memory of about 10^4 samples)."""
EXPLORATION_ACCEL = 0.58
"""RMS per joint [rad/s^2] of the joint acceleration the exploration causes at the home."""
SAMPLES_PER_PARAMETER = 9.0
"""Effective samples per coefficient of a field's local model before the learned torque law drives."""
BASELINE_NOISE_LIMIT = 500.0
"""Largest ratio ``rho`` [-] of the baseline cost's cross-term noise to its null-space signal at
which the context baseline weights the samples (the module docstring)."""
RATE_MATURITY = 200.0
"""Effective samples of a field before the learned velocity law drives there."""


def exploration_scale(robot, metric) -> float:
    """``sigma`` [units of ``L xi``: N m for a torque law] whose shaped exploration accelerates
    ``robot``'s joints by :data:`EXPLORATION_ACCEL` RMS per joint at its home, for ``metric`` (an
    :class:`osc.metrics.Metric`)."""
    snap = robot.kinematics(robot.q_home)
    spread = np.linalg.norm(snap.Minv @ metric.inv_factor(snap)) / np.sqrt(robot.nv)
    return float(EXPLORATION_ACCEL / spread)


def baseline_noise(robot, metric, sigma: float) -> float:
    """``rho = 2 ||g||_N / (sigma sqrt(n - m))`` at ``robot``'s home (module docstring) for the
    metric ``metric`` and exploration scale ``sigma``; infinite without a null space."""
    snap = robot.kinematics(robot.q_home)
    free = robot.nv - robot.m
    if free <= 0:
        return math.inf
    g = snap.g
    return float(2.0 * np.sqrt(g @ metric.matrix(snap) @ g) / (sigma * math.sqrt(free)))


def region_settings(robot, kind: str, metric=None) -> dict:
    """The derived settings of the learned law ``kind`` over ``robot``'s training region:
    :class:`~learning.config.LearnerConfig` fields and the support rule's schedule keys
    (``train_fallback``, ``maturity``, ``maturity_context``). ``metric``: the torque law's metric
    (an :class:`osc.metrics.Metric`, default Khatib's); unused for a velocity law."""
    if kind == "resolved_velocity":
        return {"train_fallback": "nominal", "maturity": RATE_MATURITY}
    if metric is None:
        from osc.metrics import get_metric

        metric = get_metric("khatib")
    sigma = exploration_scale(robot, metric)
    quiet = baseline_noise(robot, metric, sigma) <= BASELINE_NOISE_LIMIT
    return {
        "prior": "rigid_body",
        "field_space": "q_features",
        "width_q": WIDTH,
        "forgetting": FORGETTING,
        "weighting": "baseline" if quiet else "projected",
        "sigma": sigma,
        "train_fallback": "nominal",
        "maturity": SAMPLES_PER_PARAMETER * (3 * robot.nv + 1),  # the q_features context and a constant
        "maturity_context": True,
    }
