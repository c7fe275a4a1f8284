r"""opspace learning: what is LEARNED from data.

Operational-space control learned online, without the analytic dynamics, by locally weighted
reward-weighted regression (Peters & Schaal, RSS 2006 / ICML 2007 / IJRR 2008; algorithms.md
section 4), and checked for global consistency against the analytic point-wise optimal law:

* :mod:`learning.rwr` -- reward-weighted regression of a Gaussian linear policy: batch and
  recursive weighted least squares, the reward transformation with adaptive temperature, the
  floored variance update (:class:`~learning.rwr.RewardWeightedRegression`, scikit-learn style);
* :mod:`learning.fields` -- Gaussian receptive fields with affine local models, allocated
  online, updated by forgotten ridge-regularised weighted statistics
  (:class:`~learning.fields.ReceptiveFields`; generic in input, context and output sizes, so a
  velocity-level learner ``qd = f(q, xd)`` reuses it with ``z = q``, context ``xd``);
* :mod:`learning.learner` -- the online learner of the law ``u = mu(q, qd, xdd)``
  (:class:`~learning.learner.LearnedOSC`, :func:`~learning.learner.train`);
* :mod:`learning.consistency` -- diagnostics (a)-(e): learned vs analytic torques, closed-loop
  task RMS and joint paths, two-learner disagreement, the no-reward ablation;
* :mod:`learning.velocity` -- the online learner of resolved-velocity control ``qd = f(q, xd)``
  (the PA-10 analogue; relabelled measured velocities, null-space cost weight, J^T bootstrap);
* :mod:`learning.panda` -- the operational-space learner scaled to 7 DoF (projected null-space
  weight, Cartesian-impedance babbler with an optional wrong null-space pull);
* :mod:`learning.experiments7` -- the 7-DoF experiments (Khatib, consistency from a wrong
  bootstrap, wrong model and payload change, learned resolved velocity) and the Fig. 1b plot;
* :mod:`learning.experiment` -- the planar3 experiment behind ``opspace learn``;
* :mod:`learning.policy_search` -- episodic policy search (the seed's other family).

The learned controller uses the robot's kinematics (x, J, Jdot v: the task definition) and, for
the metrics ``khatib`` (N = M^-1) and ``resolved_acceleration`` (N = M^-2), the *nominal*
inertia M in its cost and exploration shape -- no other analytic dynamics (no h, no g).

Notation (besides the glossary of :mod:`robots`):

=============  ==================================================================  ============
symbol         meaning                                                             shape
=============  ==================================================================  ============
z              receptive-field input: ``(q, qd)`` or ``q``                          (dz,)
s              context the local models are linear in (``xdd``, optionally + qd)   (n_ctx,)
c_k, D         centre of field k; diagonal metric ``diag(width^-2)``               (dz,)
w_k            activation ``exp(-(z - c_k)^T D (z - c_k) / 2)``                    scalar
phi_k          local features ``[s; z - c_k; 1]``                                  (d,)
theta_k        local model, ``mu_k = theta_k^T phi_k``                              (d, n)
N, u1          metric and posture preference of the cost ``(u - u1)^T N (u - u1)``  (n, n), (n,)
c, b           sample cost; context baseline (the model's cost at the realised xdd)  scalar
tau            reward temperature; weight ``omega = exp(-tau (c - b))``             scalar
sigma, L       exploration scale and shape, ``eps = sigma L xi``, ``L L^T = N^-1``   scalar, (n, n)
lambda, rho    forgetting of the field statistics; ridge toward the initial theta   scalar
=============  ==================================================================  ============
"""
