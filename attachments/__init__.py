"""tmpgen's semantic-attachment library: EKF belief tables for a roadmap (numpy + stdlib only).

Independent of PDDL, of any planner and of tmpgen's scenario types: it takes plain numbers,
arrays and callables.  ``tmpgen.belief.belief`` adapts a Scenario / Roadmap / WorldMap to it.

Public API
----------
models (``tmpgen.attachments.models``)
    ``MotionNoise(trans_var, drift, turn)``; ``BeliefModel(landmarks, noise, max_range, fov,
    range_std, bearing_std, line_of_sight=None, sigma_ref=..., trace_range=(lo, hi))`` with
    ``.Q``; ``motion(x, u)``, ``jacobian_F(x, u)``, ``jacobian_V(x, u)``,
    ``control_noise(u, noise) -> M``, ``motion_noise(x, u, noise) -> R = V M V^T``,
    ``measure(x, lm) -> (range, bearing)``, ``jacobian_H(x, lm)``, ``information(x, lms, Q)``;
    stacked over leading axes: ``motion_many``, ``jacobians_many -> (F, V)``,
    ``control_noise_many`` (diagonal of M), ``motion_noise_many(V, m)``, ``measure_many``,
    ``jacobian_H_many``.
ekf (``tmpgen.attachments.ekf``)
    ``predict(mu, Sigma, u, noise)``, ``update(mu, Sigma, z, lm, Q)`` (Joseph form, wrapped
    bearing), ``update_all``, ``update_nominal``, ``kalman_cov_update(Sigma, H, Q)``,
    ``rank1_update(Sigma, ws)``, ``predict_cov(Sigma, F, R)``, ``check_covariance``,
    ``check_covariances``; stacked over N filters: ``predict_many``, ``update_many``.
edges (``tmpgen.attachments.edges``)
    ``StepBelief`` (index, length, u, pose_before, pose_after, F, R, visible, H, W, w, P, r,
    trace_coeffs; ``.apply(Sigma)``), ``EdgeBelief`` (start, end, length, heading, delta_trans,
    dfactor, steps, A, B, C, D, trace_coeffs; ``n_steps``, ``n_observed``, ``nominal_time``,
    ``blocks``, ``visible``, ``.apply(Sigma)`` via the linear-fractional map,
    ``.propagate(Sigma)`` step by step, ``.apply_trace(tr)``, ``.checkpoints(Sigma, spacing, noise)``
    and ``.checkpoint_maps(spacing, noise) -> [Checkpoint]``: the belief between measurements,
    what the validator checks), ``align_end`` (turn to the end pose's heading: the goal),
    ``edge_belief(model, start, end, delta_trans, dfactor=1.0)``,
    ``edge_tables(model, [(start, end), ...], delta_trans, dfactor=1.0)`` (vectorised),
    ``EdgeCache(model)`` with ``.get(start, end, delta_trans, dfactor)`` and ``.get_many(pairs, ...)``,
    ``refit_traces(edges, priors, scales=DEFAULT_SCALES)`` (trace fit on actual priors),
    ``roadmap_tables(model, poses, pairs, delta_trans, dfactor, *, start, Sigma0, rng, trees=8,
    max_per_node=4, scales=DEFAULT_SCALES) -> {(i, j): EdgeBelief}`` (one vectorised pass, trace
    fit on arrival priors: what ``tmpgen.belief.belief.edge_beliefs`` uses),
    ``edge_controls``, ``step_lengths``, ``propagate_path(Sigma0, edges, steps=False)``,
    ``trace_path(tr0, edges, steps=False)``, ``apply_lft``, ``apply_trace``, ``fit_trace``,
    ``predict_table``, ``rank1_factors``, ``sym_vec``, ``sym_mat``, ``SYM_INDEX``.
priors (``tmpgen.attachments.priors``)
    ``arrival_priors(tables, start, Sigma0, rng, trees=8, max_per_node=4) -> {node: (Sigma, ...)}``,
    ``arrival_priors_arrays(src, dst, lengths, Phi, n_nodes, start, Sigma0, rng, ...)``,
    ``apply_lft_stack(Phi, S)``.
chance (``tmpgen.attachments.chance``)
    the collision chance constraint: ``chance_tables(tables, refs, segments, *, radius, k_sigma=3,
    near=2.0, margin=1e-3, bins=8) -> ChanceTables`` (``.edges[(i, j)] -> EdgeChance``,
    ``.blocked``); ``EdgeChance`` (rows (m, 6) with ``rows @ sym_vec(Sigma) <= 1`` on the entry
    covariance, trace_bound, blocked, reference, clearance; ``.value``, ``.allows``,
    ``.allows_many``), ``chance_arrays`` (vectorised core), ``tangent_bound``,
    ``step_covariances``, ``k_from_probability``, ``probability_from_k``.
batch (``tmpgen.attachments.batch``)
    the vectorised array kernels behind ``edge_tables`` (internal, but importable).
simulate (``tmpgen.attachments.simulate``)
    ``simulate(model, controls, mu0, Sigma0, rng, runs=1, targets=None) -> SimulationResult``
    (all runs at once; true_poses, estimates, covariances, n_measurements, controls; ``errors``,
    ``nees()``), ``control_to_many(mu, target)``, ``path_controls(steps)``.
sensing (``tmpgen.attachments.sensing``)
    ``wrap_angle``, ``wrap_many``, ``visible``, ``visible_landmarks``.
errors
    ``AttachmentError(ValueError)``.

Conventions: poses (x, y, theta), controls (rot1, trans, rot2), covariance entries in the
order ``SYM_INDEX`` = (s11, s12, s13, s22, s23, s33).  See ``docs/attachments.md``.
"""

from __future__ import annotations

from .edges import (
    DEFAULT_SCALES,
    Checkpoint,
    SYM_INDEX,
    EdgeBelief,
    EdgeCache,
    StepBelief,
    apply_lft,
    apply_lft_matrix,
    apply_trace,
    edge_belief,
    edge_controls,
    edge_tables,
    fit_trace,
    predict_table,
    propagate_path,
    rank1_factors,
    refit_traces,
    roadmap_tables,
    step_lengths,
    sym_mat,
    sym_vec,
    trace_path,
)
from .chance import ChanceTables, EdgeChance, chance_tables, k_from_probability, probability_from_k
from .ekf import check_covariance, check_covariances, kalman_cov_update, predict, predict_cov, rank1_update, update, update_all, update_nominal
from .errors import AttachmentError
from .models import (
    BeliefModel,
    MotionNoise,
    control_noise,
    information,
    jacobian_F,
    jacobian_H,
    jacobian_V,
    measure,
    motion,
    motion_noise,
)
from .priors import arrival_priors
from .sensing import visible, visible_landmarks, wrap_angle
from .simulate import SimulationResult, path_controls, simulate

__all__ = [
    "ChanceTables", "EdgeChance", "chance_tables", "k_from_probability", "probability_from_k",
    "DEFAULT_SCALES", "Checkpoint", "arrival_priors", "roadmap_tables", "check_covariances", "edge_tables", "refit_traces", "SYM_INDEX", "AttachmentError", "BeliefModel", "EdgeBelief", "EdgeCache", "MotionNoise",
    "SimulationResult", "StepBelief", "apply_lft", "apply_lft_matrix", "apply_trace", "check_covariance", "control_noise",
    "edge_belief", "edge_controls", "fit_trace", "information", "jacobian_F", "jacobian_H",
    "jacobian_V", "kalman_cov_update", "measure", "motion", "motion_noise", "path_controls",
    "predict", "predict_cov", "predict_table", "propagate_path", "rank1_factors", "rank1_update",
    "simulate", "step_lengths", "sym_mat", "sym_vec", "trace_path", "update", "update_all",
    "update_nominal", "visible", "visible_landmarks", "wrap_angle",
]
