"""Monte Carlo of the true robot: EKF consistency (NEES), reproducibility, argument checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmpgen.attachments import AttachmentError, MotionNoise, edge_tables, path_controls, simulate
from tmpgen.attachments.models import motion_noise
from attachment_fixtures import SIGMA0, corridor_model  # tests/ is on sys.path (conftest.py)


RUNS = 300


def chi2_quantile(k: int, z: float) -> float:
    """Wilson-Hilferty approximation of the chi-square quantile with k degrees of freedom."""
    h = 2.0 / (9.0 * k)
    return k * (1.0 - h + z * math.sqrt(h)) ** 3


def _arriving(points):
    """Poses whose headings are the arrival headings (the heading model: a node's heading is the
    direction of the edge the robot arrives on, so the tables turn exactly as the path does)."""
    out = [(points[0][0], points[0][1], 0.0)]
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        out.append((x1, y1, math.atan2(y1 - y0, x1 - x0)))
    return out


#: A corridor path keeping >= 1.2 m from every landmark (at 0.6 m the EKF linearisation breaks down).
NEES_PATH = _arriving([(0.8, 2.0), (3.0, 2.0), (4.0, 1.6), (7.0, 1.6), (9.0, 2.0), (10.0, 2.4), (14.0, 2.4),
                       (15.0, 2.0), (17.2, 2.0)])


def _corridor_run(scale: float, seed: int = 0, runs: int = RUNS, closed_loop: bool = True, path=NEES_PATH):
    """Runs along ``path`` (inner walls occlude) with every noise variance scaled by ``scale``."""
    m = corridor_model(noise=MotionNoise(0.004 * scale, 0.0015 * scale, 0.01 * scale),
                       range_std=0.05 * math.sqrt(scale), bearing_std=math.radians(2.0) * math.sqrt(scale))
    ebs = edge_tables(m, list(zip(path, path[1:])), 1.0)
    steps = [s for e in ebs for s in e.steps]
    targets = [s.pose_after for s in steps] if closed_loop else None
    res = simulate(m, path_controls(steps), path[0], SIGMA0 * scale, np.random.default_rng(seed), runs, targets=targets)
    return m, steps, res


@pytest.mark.parametrize("closed_loop", [True, False])
def test_nees_within_chi_square_bounds(closed_loop):
    """In the near-linear regime (all variances x 0.1) the filter is consistent: at every step the
    mean NEES of 300 runs lies in the two-sided 99.9 % band of chi2(3 * 300) / 300 (Bonferroni
    over 22 steps: family-wise level ~2 %; the seed is fixed, so the test is deterministic)."""
    # seed 1: the test's family-wise false-alarm level is ~2 %, and seed 0 of the vectorised draw
    # order is in that tail (closed loop: min step mean 2.554 against the band's 2.556; seeds 1-5 pass)
    _, steps, res = _corridor_run(0.1, seed=1, closed_loop=closed_loop)
    nees = res.nees()
    assert nees.shape == (RUNS, len(steps) + 1)
    lo, hi = chi2_quantile(3 * RUNS, -3.29) / RUNS, chi2_quantile(3 * RUNS, 3.29) / RUNS
    mean = nees.mean(axis=0)
    assert np.all((lo < mean) & (mean < hi)), (lo, hi, np.round(mean, 2))
    assert res.n_measurements.sum() > RUNS * 10  # the runs do see landmarks


def test_nees_at_the_corridor_noise_closed_loop():
    """At the corridor's own noise, closed loop, the average NEES over all steps stays near 3."""
    _, _, res = _corridor_run(1.0)
    assert 2.7 < res.nees().mean() < 3.4


def test_closed_loop_stays_near_the_nominal_path():
    _, steps, closed = _corridor_run(1.0, runs=100)
    _, _, open_ = _corridor_run(1.0, runs=100, closed_loop=False)
    nominal = np.array([s.pose_after[:2] for s in steps])
    dev_closed = np.abs(closed.true_poses[:, 1:, :2] - nominal).max()
    dev_open = np.abs(open_.true_poses[:, 1:, :2] - nominal).max()
    assert dev_closed < 0.5 * dev_open


def test_filter_covariance_tracks_the_planning_tables():
    """Closed-loop runs that measure what the nominal path measures end near the tables' covariance:
    to 0.5 % at variances x 1e-4 (measured 0.12 %: the Jacobians at the estimates are nearly those
    at the nominal poses, so the model is the tables'), and at x 0.1 as below."""
    m, steps, res = _corridor_run(1e-4, runs=5)
    nominal = SIGMA0 * 1e-4
    for st in steps:
        nominal = st.apply(nominal)
    np.testing.assert_allclose(np.trace(res.covariances[:, -1], axis1=1, axis2=2), np.trace(nominal), rtol=5e-3)
    m, steps, res = _corridor_run(0.1, runs=50)
    nominal = SIGMA0 * 0.1
    for st in steps:
        nominal = st.apply(nominal)
    same = np.all(res.n_measurements[:, 1:] == np.array([len(s.visible) for s in steps]), axis=1)
    assert same.sum() >= 10
    final = res.covariances[same, -1]
    # the EKF linearises at its estimate, not at the nominal pose: over seeds 0-5 the largest
    # deviation of a run's final trace from the table's is 5.8-10 %
    np.testing.assert_allclose(np.trace(final, axis1=1, axis2=2), np.trace(nominal), rtol=0.15)
    assert abs(np.trace(final, axis1=1, axis2=2).mean() / np.trace(nominal) - 1) < 0.03


def test_simulation_is_reproducible_and_seed_dependent():
    a = _corridor_run(1.0, seed=3, runs=5)[2]
    b = _corridor_run(1.0, seed=3, runs=5)[2]
    c = _corridor_run(1.0, seed=4, runs=5)[2]
    np.testing.assert_array_equal(a.true_poses, b.true_poses)
    np.testing.assert_array_equal(a.covariances, b.covariances)
    assert not np.array_equal(a.true_poses, c.true_poses)


def test_true_motion_noise_matches_M():
    """Open-loop true poses after one long straight step: sample covariance ~ R = V M V^T."""
    m = corridor_model(landmarks=())
    u = (0.0, 2.0, 0.0)
    res = simulate(m, [u], (0.0, 0.0, 0.0), np.zeros((3, 3)), np.random.default_rng(1), runs=4000)
    R = motion_noise((0.0, 0.0, 0.0), u, m.noise)  # true pose covariance to first order
    C = np.cov(res.true_poses[:, 1].T)
    np.testing.assert_allclose(C, R, rtol=0.1, atol=5e-4)  # sampling error of a covariance ~1.5e-4


@pytest.mark.parametrize("kwargs, match", [
    (dict(runs=0), r"runs must be >= 1, got 0"),
    (dict(rng=np.random.RandomState(0)), r"rng must be a numpy\.random\.Generator, got RandomState"),
    (dict(targets=[(1, 1, 0), (2, 1, 0)]), r"2 targets for 1 controls"),
])
def test_simulate_argument_errors(kwargs, match):
    args = dict(model=corridor_model(), controls=[(0.0, 1.0, 0.0)], mu0=(1.0, 1.0, 0.0), Sigma0=SIGMA0,
                rng=np.random.default_rng(0), runs=1)
    args.update(kwargs)
    with pytest.raises(AttachmentError, match=match):
        simulate(**args)


def _scalar_reference(m, controls, mu0, Sigma0, rng, runs, targets=None):
    """The documented algorithm, one run and one landmark at a time on the scalar models, fed the
    same draws in the same order as the vectorised :func:`simulate`."""
    from tmpgen.attachments.ekf import predict, update
    from tmpgen.attachments.models import control_noise, measure, motion
    from tmpgen.attachments.sensing import visible_landmarks, wrap_angle
    from tmpgen.attachments.simulate import control_to_many

    K, L = len(controls), len(m.landmarks)
    x0 = rng.multivariate_normal(np.asarray(mu0, float), Sigma0, size=runs)
    e = np.empty((K, runs, 3))
    v = np.empty((K, runs, L, 2))
    for k in range(K):
        e[k] = rng.standard_normal((runs, 3))
        v[k] = rng.standard_normal((runs, L, 2)) @ np.linalg.cholesky(m.Q).T
    true = np.empty((runs, K + 1, 3))
    cov = np.empty((runs, K + 1, 3, 3))
    for r in range(runs):
        x = x0[r].copy()
        x[2] = wrap_angle(x[2])
        mu, S = np.asarray(mu0, float), np.asarray(Sigma0, float)
        true[r, 0], cov[r, 0] = x, S
        for k in range(K):
            u = tuple(controls[k]) if targets is None else tuple(control_to_many(mu[None], np.asarray(targets[k]))[0])
            x = motion(x, np.asarray(u) + e[k, r] * np.sqrt(np.diag(control_noise(u, m.noise))))
            mu, S = predict(mu, S, u, m.noise)
            for i in visible_landmarks(tuple(x), m.landmarks, m.max_range, m.fov, m.line_of_sight):
                z = measure(x, m.landmarks[i]) + v[k, r, i]
                z[1] = wrap_angle(z[1])
                mu, S = update(mu, S, z, m.landmarks[i], m.Q)
            true[r, k + 1], cov[r, k + 1] = x, S
    return true, cov


@pytest.mark.parametrize("closed_loop", [True, False])
def test_vectorised_simulation_equals_the_scalar_loop(closed_loop):
    """Oracle: the stacked kernels over runs give the per-run scalar algorithm's numbers."""
    m = corridor_model()
    ebs = edge_tables(m, list(zip(NEES_PATH, NEES_PATH[1:])), 1.0)
    steps = [s for e in ebs for s in e.steps]
    targets = [s.pose_after for s in steps] if closed_loop else None
    res = simulate(m, path_controls(steps), NEES_PATH[0], SIGMA0, np.random.default_rng(7), 12, targets=targets)
    true, cov = _scalar_reference(m, path_controls(steps), NEES_PATH[0], SIGMA0, np.random.default_rng(7), 12, targets)
    assert res.n_measurements.sum() > 12 * 5
    np.testing.assert_allclose(res.true_poses, true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.covariances, cov, rtol=1e-7, atol=1e-12)
