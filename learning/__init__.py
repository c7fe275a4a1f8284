r"""opspace learning: what is LEARNED from data.

Control laws learned online, without the analytic dynamics, by locally weighted
reward-weighted regression (Peters & Schaal, RSS 2006 / ICML 2007 / IJRR 2008; Peters &
Nguyen-Tuong, ICRA 2008), checked for global consistency against the analytic point-wise
optimal law, and the episodic members of the same family (Peters, Kober & Nguyen-Tuong 2008):

* :mod:`learning.rwr` -- the one reward-weighted regression step (batch and recursive weighted
  least squares, the reward transformation and its temperature, the ESS), shared by the online
  learner and by episodic eRWR and PoWER;
* :mod:`learning.fields` -- Gaussian receptive fields with affine local models, allocated
  online, updated by forgotten ridge-regularised weighted statistics;
* :mod:`learning.learner` -- :class:`~learning.learner.OnlineRWR`, the one online learner
  (torque or joint-velocity output); :mod:`learning.config` -- its one configuration,
  :class:`~learning.config.LearnerConfig`; :mod:`learning.persistence` -- save/load;
* :mod:`learning.parts` -- the registry its parts are built from by name:
  :mod:`learning.inputs` (field input and context), :mod:`learning.relabelling` (task
  acceleration, measured velocity), :mod:`learning.weighting` (its rewards: context baseline,
  projected null-space cost, velocity null-space cost), :mod:`learning.exploration`
  (shaped/isotropic Gaussian, held white), :mod:`learning.priors` (a global rigid-body bias
  model beside the fields);
* :mod:`learning.laws` -- learned laws in the law protocol of :mod:`osc.laws`;
* :mod:`learning.babbling` -- the bootstraps (joint PID, Cartesian impedance, J^T rate);
* :mod:`learning.training` -- the one training loop, its history, the hand-over schedule;
* :mod:`learning.consistency` -- learned vs analytic: errors, closed loops, joint deviation,
  two-learner disagreement;
* :mod:`learning.policy_search` -- episodic policy search (the other family of Peters, Kober &
  Nguyen-Tuong 2008);
* :mod:`learning.skills` -- its motor-skill applications in MuJoCo (ball-in-a-cup with PoWER,
  T-ball with eNAC, from an imitation start);
* :mod:`learning.support` -- the one support rule of a receptive-field prediction (largest
  activation, effective samples, where they are counted).

The learned controller uses the robot's kinematics (x, J, Jdot v: the task definition) and,
for metrics that need it (``khatib`` N = M^-1, ``resolved_acceleration`` N = M^-2), the
*nominal* inertia M in its cost and exploration shape -- no other analytic dynamics (no h, no g).

Notation (besides the glossary of :mod:`robots`):

=============  ==================================================================  ============
symbol         meaning                                                             shape
=============  ==================================================================  ============
z              receptive-field input: ``(q, qd)`` or ``q``                          (dz,)
s              context the local models are linear in (``xdd`` or ``xd``, maybe qd)  (n_ctx,)
c_k, D         centre of field k; diagonal metric ``diag(width^-2)``               (dz,)
w_k            activation ``exp(-(z - c_k)^T D (z - c_k) / 2)``                    scalar
phi_k          local features ``[s; z - c_k; 1]``                                  (d,)
theta_k        local model, ``mu_k = theta_k^T phi_k``                              (d, n)
N, u1          metric and posture preference of the cost ``(u - u1)^T N (u - u1)``  (n, n), (n,)
c              excess cost of a sample (what the reward weighs)                    scalar
tau            reward temperature; weight ``omega = exp(-tau c)``                   scalar
sigma, L       exploration scale and shape, ``eps = sigma L xi``, ``L L^T = N^-1``   scalar, (n, n)
lambda, rho    forgetting of the field statistics; ridge toward the initial theta   scalar
=============  ==================================================================  ============

Words (each concept, and the names it goes by in the CLI, :class:`~learning.config.LearnerConfig`
and the code):

====================  =====================================================================
word                  meaning
====================  =====================================================================
learned law           what a learner replaces: ``osc`` (a torque law ``u = mu(q, qd, xdd)``,
                      ``LearnerConfig.output = "torque"``) or ``resolved_velocity`` (a joint-
                      velocity law ``qd = mu(q, xd)`` behind a servo, output ``"velocity"``);
                      ``opspace learn --law``, the keys of ``LEARNED_LAWS`` and
                      :func:`~learning.config.kind_config`'s ``kind`` name it
metric                the cost metric ``N`` of a torque law (``--metric``, ``khatib`` ...)
rate_weight           the cost weight ``W`` of a velocity law (not the reward)
weighting             the reward that weighs each sample (``omega``), a learner part
field_space           what the receptive fields are placed over and their context (inputs)
relabelling           how a sample's target and context are formed from what was measured
exploration, prior    the other learner parts (exploration noise; a global bias model)
support               whether a prediction is trusted (:class:`~learning.support.SupportRule`:
                      activation, and ``maturity`` effective samples, maybe at the context)
fallback              the law that drives where the learner is not supported
curriculum, region    what training tracks: the robot's figure-eight preset, or random paths
                      in its task-space training region
====================  =====================================================================
"""

# the parts of the online learner register themselves by name (learning.parts)
from . import exploration, inputs, priors, relabelling, weighting  # noqa: E402, F401
