"""Tests of the verified CARE solvers (alqg_ros.core.riccati)."""

import math

from alqg_ros.core import riccati
from alqg_ros.core.errors import InputTypeError, NonFiniteError, ParameterError, RiccatiError
from alqg_ros.core.errors import ShapeError
from alqg_ros.core.model import system_matrices
from alqg_ros.core.riccati import CareSolution, solve_care, WarmCareSolver
import control
from hypothesis import example, given, settings, strategies as st
import numpy as np
import pytest
import scipy.linalg


# Paper weights: LQR eqs. 1.17-1.18, Kalman eqs. 1.21-1.22 (F = V = C = I).
Q_LQR = np.diag([50.0, 50.0, 1.0, 1.0])
R_LQR = np.diag([1e-4, 1e-3])
W_KF = np.diag([2e-4, 2e-4, 1e-4, 1e-4])
FVF = np.eye(4)
C = np.eye(4)
# The adapter passes through this point; scipy's balanced solver raised there (ENVIRONMENT.md).
FAILING_THETA = [0.098903631785398, 6.408368999664345, 6.398390299891506]
GAIN_TOLERANCE = 1e-8


def scipy_reference(a, b, q, r):
    """Solve with scipy alone (balanced, else unbalanced): the independent cold reference."""
    try:
        return scipy.linalg.solve_continuous_are(a, b, q, r)
    except (ValueError, np.linalg.LinAlgError):
        return scipy.linalg.solve_continuous_are(a, b, q, r, balanced=False)


def lqr_gain(x, b, r):
    """Return the gain R^-1 B^T X."""
    return np.linalg.solve(r, b.T @ x)


def rel(x, y):
    """Return the Frobenius-norm relative difference of x from the reference y."""
    return float(np.linalg.norm(x - y) / np.linalg.norm(y))


def assert_verified(sol, a, b, q, r):
    """Check a solution independently of the module: symmetric, residual, Hurwitz."""
    assert isinstance(sol, CareSolution)
    x = sol.X
    assert x.shape == a.shape
    assert np.array_equal(x, x.T)
    g = b @ np.linalg.solve(r, b.T)
    res = a.T @ x + x @ a - x @ g @ x + q
    scale = 2 * np.linalg.norm(a.T @ x) + np.linalg.norm(x @ g @ x) + np.linalg.norm(q)
    relative = np.linalg.norm(res) / scale if scale > 0 else np.linalg.norm(res)
    assert relative <= riccati.RESIDUAL_TOLERANCE
    assert sol.residual == pytest.approx(relative, rel=1e-3, abs=1e-15)
    assert np.max(np.linalg.eigvals(a - g @ x).real) < 0.0


def paper_lqr(theta):
    """Return (A, B, Q, R) of the paper's LQR equation at theta."""
    a, b = system_matrices(theta)
    return a, b, Q_LQR, R_LQR


def paper_kalman(theta):
    """Return the dual CARE (A^T, C^T, F V F^T, W) of the paper's filter at theta."""
    a, _ = system_matrices(theta)
    return a.T, C.T, FVF, W_KF


# ------------------------------------------------------------------------------------------
# Closed-form oracles
# ------------------------------------------------------------------------------------------

SCALAR_CASES = [
    (-1.0, 1.0, 1.0, 1.0),
    (2.0, 0.5, 3.0, 0.1),
    (0.0, 1.0, 4.0, 2.0),
    (-50.0, 0.5, 50.0, 1e-4),
    (1.0, 1.0, 0.0, 1.0),      # unstable mode unseen by Q: stabilising x = 2 a r / b^2 exists
    (-3.0, 2.0, 0.0, 1.0),     # stable, Q = 0: x = 0
]


@pytest.mark.parametrize('a, b, q, r', SCALAR_CASES)
def test_scalar_care_matches_closed_form(a, b, q, r):
    expected = (a * r + math.sqrt(a * a * r * r + b * b * q * r)) / (b * b)
    args = ([[a]], [[b]], [[q]], [[r]])
    sol = solve_care(*args)
    assert sol.X[0, 0] == pytest.approx(expected, rel=1e-12, abs=1e-14)
    assert_verified(sol, *(np.array(m, dtype=float) for m in args))
    warm = WarmCareSolver([[q]], [[r]])
    warm.solve([[a * 1.001 - 1e-3]], [[b]])
    again = warm.solve([[a]], [[b]])
    assert again.method == 'newton-warm' and not again.fallback
    assert again.X[0, 0] == pytest.approx(expected, rel=10 * riccati.NEWTON_TOLERANCE,
                                          abs=1e-14)


@pytest.mark.parametrize('a, c, f, v, w', [
    (-1.0, 1.0, 1.0, 1.0, 1.0),
    (3.0, 2.0, 0.5, 4.0, 1e-3),
    (-20.0 * math.pi, 1.0, 1.0, 1.0, 1e-4),
])
def test_scalar_kalman_through_duality(a, c, f, v, w):
    # A P + P A^T - P C^T W^-1 C P + F V F^T = 0 is the CARE of (A^T, C^T, F V F^T, W).
    expected = (a * w + math.sqrt(a * a * w * w + c * c * f * f * v * w)) / (c * c)
    sol = solve_care([[a]], [[c]], [[f * v * f]], [[w]])
    assert sol.X[0, 0] == pytest.approx(expected, rel=1e-12)
    gain = sol.X[0, 0] * c / w
    assert a - gain * c < 0.0   # the observer error dynamics are stable


# ------------------------------------------------------------------------------------------
# Paper model
# ------------------------------------------------------------------------------------------

PAPER_THETAS = [
    [0.0522, 20 * math.pi, 20 * math.pi],   # true parameters
    [0.5, 2 * math.pi, 2 * math.pi],        # section 2.2 model
    [0.1, 2 * math.pi, 2 * math.pi],        # section 2.3 start
    [0.0522, 1e-3, 40 * math.pi],           # time-varying case near the trough of the sine
    FAILING_THETA,
]


@pytest.mark.parametrize('theta', PAPER_THETAS[:-1])
def test_paper_model_matches_python_control(theta):
    # python-control's care raises at FAILING_THETA like scipy's balanced solver does; that
    # point is checked against scipy balanced=False below.
    a, b, q, r = paper_lqr(theta)
    sol = solve_care(a, b, q, r)
    assert_verified(sol, a, b, q, r)
    x_ctrl, _, k_ctrl = control.care(a, b, q, r)
    assert rel(lqr_gain(sol.X, b, r), np.asarray(k_ctrl)) <= GAIN_TOLERANCE
    ak, ck, fvf, w = paper_kalman(theta)
    kal = solve_care(ak, ck, fvf, w)
    assert_verified(kal, ak, ck, fvf, w)
    p_ctrl, _, _ = control.care(ak, ck, fvf, w)
    g_ours = kal.X @ C.T @ np.linalg.inv(w)
    g_ctrl = np.asarray(p_ctrl) @ C.T @ np.linalg.inv(w)
    assert rel(g_ours, g_ctrl) <= GAIN_TOLERANCE
    # The filter Riccati equation itself (eqs. 1.20-1.22), written in its own form.
    p = kal.X
    a0 = system_matrices(theta)[0]
    res = a0 @ p + p @ a0.T - p @ C.T @ np.linalg.inv(w) @ C @ p + fvf
    assert np.linalg.norm(res) <= 1e-9 * np.linalg.norm(p @ np.linalg.inv(w) @ p)


def test_known_failing_point_solves_and_reports_fallback():
    a, b, q, r = paper_lqr(FAILING_THETA)
    try:
        scipy.linalg.solve_continuous_are(a, b, q, r)
        balanced_failed = False
    except (ValueError, np.linalg.LinAlgError):
        balanced_failed = True
    sol = solve_care(a, b, q, r)
    assert_verified(sol, a, b, q, r)
    assert sol.fallback == balanced_failed
    assert sol.method != 'scipy' if balanced_failed else sol.method == 'scipy'
    reference = scipy.linalg.solve_continuous_are(a, b, q, r, balanced=False)
    assert rel(lqr_gain(sol.X, b, r), lqr_gain(reference, b, r)) <= GAIN_TOLERANCE
    warm = WarmCareSolver(q, r)
    warm.solve(*paper_lqr([0.1, 6.4, 6.4])[:2])
    at_point = warm.solve(a, b)
    assert at_point.method == 'newton-warm' and not at_point.fallback
    assert rel(lqr_gain(at_point.X, b, r), lqr_gain(reference, b, r)) <= GAIN_TOLERANCE


def test_warm_equals_cold_along_adaptation_ramp_and_sine():
    start = np.array([0.1, 2 * math.pi, 2 * math.pi])
    end = np.array([0.0522, 20 * math.pi, 20 * math.pi])
    thetas = [start + (end - start) * k / 199 for k in range(200)]
    thetas += [end * (1 + math.sin(2 * math.pi * 2 * k * 1e-3)) for k in range(0, 500, 3)]
    lqr = WarmCareSolver(Q_LQR, R_LQR)
    kf = WarmCareSolver(FVF, W_KF)
    fallbacks = 0
    for theta in thetas:
        a, b, q, r = paper_lqr(theta)
        sol = lqr.solve(a, b)
        ak, ck, fvf, w = paper_kalman(theta)
        kal = kf.solve(ak, ck)
        fallbacks += sol.fallback + kal.fallback
        assert rel(lqr_gain(sol.X, b, r), lqr_gain(scipy_reference(a, b, q, r), b, r)) \
            <= GAIN_TOLERANCE
        assert rel(kal.X @ np.linalg.inv(w), scipy_reference(ak, ck, fvf, w) @ np.linalg.inv(w)) \
            <= GAIN_TOLERANCE
        assert sol.residual <= riccati.RESIDUAL_TOLERANCE
    assert fallbacks == 0
    assert 1 <= lqr.order <= 2   # smooth models: the extrapolated starts won


log_kf = st.floats(min_value=-4.0, max_value=1.0)
log_kbw = st.floats(min_value=-1.0, max_value=3.0)
thetas = st.tuples(log_kf, log_kbw, log_kbw).map(lambda t: [10.0 ** v for v in t])


@settings(max_examples=60, deadline=None)
@given(theta=thetas, step=st.floats(min_value=-0.01, max_value=0.01),
       kalman=st.booleans(), history=st.integers(min_value=1, max_value=3))
# Found by hypothesis: Newton's predicted error met its tolerance, the residual (1.4e-10) did
# not, and the warm solver fell back until it learnt to polish such an iterate.
@example(theta=[1.0, 1.0, 316.0], step=0.01, kalman=False, history=1)
def test_property_verified_and_warm_equals_cold(theta, step, kalman, history):
    build = paper_kalman if kalman else paper_lqr
    a, b, q, r = build(theta)
    cold = solve_care(a, b, q, r)
    assert_verified(cold, a, b, q, r)
    reference = lqr_gain(scipy_reference(a, b, q, r), b, r)
    assert rel(lqr_gain(cold.X, b, r), reference) <= GAIN_TOLERANCE
    warm = WarmCareSolver(q, r)
    # Drift towards theta in `history` steps, so that extrapolated starts are used too.
    for k in range(history, 0, -1):
        warm.solve(*build([v * (1.0 + k * step) for v in theta])[:2])
    sol = warm.solve(a, b)
    assert_verified(sol, a, b, q, r)
    same = np.array_equal(build([v * (1.0 + step) for v in theta])[0], a)
    assert not sol.fallback and sol.method == ('cached' if same else 'newton-warm')
    assert rel(lqr_gain(sol.X, b, r), reference) <= GAIN_TOLERANCE


@settings(max_examples=30, deadline=None)
@given(first=thetas, second=thetas)
def test_property_warm_from_far_model_still_correct(first, second):
    a, b, q, r = paper_lqr(second)
    warm = WarmCareSolver(q, r)
    warm.solve(*paper_lqr(first)[:2])
    sol = warm.solve(a, b)
    assert_verified(sol, a, b, q, r)
    reference = lqr_gain(scipy_reference(a, b, q, r), b, r)
    assert rel(lqr_gain(sol.X, b, r), reference) <= GAIN_TOLERANCE


def test_random_walks_warm_equals_cold():
    # Seeded random walks in log10 theta, from tiny steps to jumps that force fallbacks.
    rng = np.random.default_rng(5)
    low, high = np.array([-4.0, -1.0, -1.0]), np.array([1.0, 3.0, 3.0])
    fallbacks = 0
    for walk in range(10):
        sigma = 10.0 ** rng.uniform(-4.0, -0.5)
        log_theta = rng.uniform(low, high)
        lqr = WarmCareSolver(Q_LQR, R_LQR)
        kf = WarmCareSolver(FVF, W_KF)
        for _ in range(20):
            log_theta = np.clip(log_theta + rng.normal(0.0, sigma, 3), low, high)
            theta = 10.0 ** log_theta
            a, b, q, r = paper_lqr(theta)
            sol = lqr.solve(a, b)
            assert rel(lqr_gain(sol.X, b, r), lqr_gain(scipy_reference(a, b, q, r), b, r)) \
                <= GAIN_TOLERANCE
            ak, ck, fvf, w = paper_kalman(theta)
            kal = kf.solve(ak, ck)
            assert rel(kal.X, scipy_reference(ak, ck, fvf, w)) <= GAIN_TOLERANCE
            fallbacks += sol.fallback + kal.fallback
    assert fallbacks <= 20   # at most 5 % of the 400 solves leave the warm path


def test_integral_action_augmented_model():
    # The controller's integral action solves a 6-state CARE (Kronecker path, n = 6).
    a, b = system_matrices([0.1, 2 * math.pi, 2 * math.pi])
    a_aug = np.zeros((6, 6))
    a_aug[:4, :4] = a
    a_aug[4, 0] = a_aug[5, 1] = 1.0
    b_aug = np.vstack([b, np.zeros((2, 2))])
    q_aug = np.diag([50.0, 50.0, 1.0, 1.0, 10.0, 10.0])
    warm = WarmCareSolver(q_aug, R_LQR)
    warm.solve(a_aug, b_aug)
    a_aug[2, 2] *= 1.01
    sol = warm.solve(a_aug, b_aug)
    assert sol.method == 'newton-warm'
    assert_verified(sol, a_aug, b_aug, q_aug, R_LQR)
    reference = lqr_gain(scipy_reference(a_aug, b_aug, q_aug, R_LQR), b_aug, R_LQR)
    assert rel(lqr_gain(sol.X, b_aug, R_LQR), reference) <= GAIN_TOLERANCE


# ------------------------------------------------------------------------------------------
# Building blocks and the fallback chain
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('n', [1, 2, 4, 6, 7, 9])
def test_lyapunov_solver_matches_scipy(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n)) - (n + 2.0) * np.eye(n)
    c = rng.standard_normal((n, n))
    c = c @ c.T
    x = riccati.solve_lyapunov(a, c)
    expected = scipy.linalg.solve_continuous_lyapunov(a.T, -c)
    assert np.allclose(x, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    assert np.array_equal(x, x.T)


def test_lyapunov_solver_singular_raises():
    a = np.diag([1.0, -1.0])   # eigenvalues sum to zero
    with pytest.raises(np.linalg.LinAlgError):
        riccati.solve_lyapunov(a, np.eye(2))


@pytest.mark.parametrize('theta', PAPER_THETAS)
def test_own_schur_and_bass_newton_methods(theta):
    a, b, q, r = paper_lqr(theta)
    g = b @ np.linalg.solve(r, b.T)
    reference = scipy_reference(a, b, q, r)
    x = riccati.schur_care(a, b, g, q, r)
    assert rel(lqr_gain(x, b, r), lqr_gain(reference, b, r)) <= 1e-6
    x0 = riccati.bass_initial(a, g)
    assert np.max(np.linalg.eigvals(a - g @ x0).real) < 0.0
    x, its, why, _ = riccati.newton_kleinman(a, g, q, x0, max_iterations=50)
    assert why == '' and x is not None and its > 1
    assert rel(lqr_gain(x, b, r), lqr_gain(reference, b, r)) <= GAIN_TOLERANCE


def _raise(*args, **kwargs):
    raise ValueError('forced failure')


def test_chain_reaches_schur_then_bass(monkeypatch):
    a, b, q, r = paper_lqr([0.0522, 20 * math.pi, 20 * math.pi])
    reference = lqr_gain(scipy_reference(a, b, q, r), b, r)
    monkeypatch.setattr(riccati.scipy.linalg, 'solve_continuous_are', _raise)
    sol = solve_care(a, b, q, r)
    assert sol.method in ('schur', 'schur+newton') and sol.fallback
    assert_verified(sol, a, b, q, r)
    assert rel(lqr_gain(sol.X, b, r), reference) <= GAIN_TOLERANCE
    monkeypatch.setattr(riccati, 'schur_care', _raise)
    sol = solve_care(a, b, q, r)
    assert sol.method == 'newton-bass' and sol.fallback and sol.iterations > 0
    assert_verified(sol, a, b, q, r)
    assert rel(lqr_gain(sol.X, b, r), reference) <= GAIN_TOLERANCE


def test_inaccurate_direct_result_is_polished(monkeypatch):
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    exact = scipy.linalg.solve_continuous_are(a, b, q, r)
    monkeypatch.setattr(riccati.scipy.linalg, 'solve_continuous_are',
                        lambda *args, **kwargs: exact * (1.0 + 1e-6))
    sol = solve_care(a, b, q, r)
    assert sol.method == 'scipy+newton' and sol.fallback and sol.iterations >= 1
    assert rel(sol.X, exact) <= 1e-11


def test_initial_guess_used_and_bad_guess_ignored():
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    reference = scipy_reference(a, b, q, r)
    sol = solve_care(a, b, q, r, initial=reference * 1.001)
    assert sol.method == 'newton-warm' and not sol.fallback and sol.iterations >= 1
    assert rel(sol.X, reference) <= 1e-10
    bad = solve_care(a, b, q, r, initial=-10.0 * np.eye(4))   # A - G X0 not Hurwitz
    assert bad.method == 'scipy' and bad.fallback
    assert rel(bad.X, reference) <= 1e-10
    with pytest.raises(ShapeError, match=r'initial must have shape \(4, 4\), got shape \(3, 3\)'):
        solve_care(a, b, q, r, initial=np.eye(3))


# ------------------------------------------------------------------------------------------
# Warm solver behaviour
# ------------------------------------------------------------------------------------------

def test_warm_fallback_when_previous_gain_does_not_stabilise():
    warm = WarmCareSolver([[1.0]], [[1.0]])
    first = warm.solve([[-1.0]], [[1.0]])
    assert first.X[0, 0] == pytest.approx(math.sqrt(2.0) - 1.0)
    # Previous gain 0.414 cannot stabilise a = 5: the warm start is rejected.
    jump = warm.solve([[5.0]], [[1.0]])
    assert jump.fallback and jump.method != 'newton-warm'
    assert jump.X[0, 0] == pytest.approx(5.0 + math.sqrt(26.0), rel=1e-12)
    nearby = warm.solve([[5.01]], [[1.0]])
    assert not nearby.fallback and nearby.method == 'newton-warm'
    # Newton stops at a predicted relative error of NEWTON_TOLERANCE (1e-10).
    assert nearby.X[0, 0] == pytest.approx(5.01 + math.sqrt(5.01 ** 2 + 1.0),
                                           rel=10 * riccati.NEWTON_TOLERANCE)


def test_warm_fallback_when_newton_needs_too_many_iterations():
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    warm = WarmCareSolver(q, r, max_iterations=1, max_order=0)
    warm.solve(a, b)
    a2, _, _, _ = paper_lqr([0.1, 4 * math.pi, 4 * math.pi])   # far: one step is not enough
    sol = warm.solve(a2, b)
    assert sol.fallback and sol.method == 'scipy'
    assert rel(sol.X, scipy_reference(a2, b, q, r)) <= 1e-10


def test_warm_solver_follows_a_changing_input_matrix():
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    warm = WarmCareSolver(q, r)
    for scale in (1.0, 1.0, 1.01, 1.02, 1.02):
        sol = warm.solve(a, scale * b)
        reference = scipy_reference(a, scale * b, q, r)
        assert rel(lqr_gain(sol.X, scale * b, r), lqr_gain(reference, scale * b, r)) \
            <= GAIN_TOLERANCE


def test_same_equation_returns_a_copy_of_the_last_solution():
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    warm = WarmCareSolver(q, r)
    first = warm.solve(a, b)
    second = warm.solve(a.copy(), b.copy())
    assert second.method == 'cached' and not second.fallback and second.iterations == 0
    assert np.array_equal(second.X, first.X) and second.X is not first.X
    expected = first.X[0, 0]
    second.X[0, 0] = first.X[0, 0] = 1e6   # the caller's arrays; the solver keeps its own
    assert warm.solve(a, b).X[0, 0] == expected
    a2 = a.copy()
    a2[0, 0] *= 1.0 + 1e-15   # any change is a new equation
    assert warm.solve(a2, b).method == 'newton-warm'
    assert warm.solve(a2, 1.01 * b).method == 'newton-warm'


def test_reset_forgets_the_warm_start():
    a, b, q, r = paper_lqr([0.1, 2 * math.pi, 2 * math.pi])
    warm = WarmCareSolver(q, r)
    assert warm.solution is None
    assert warm.solve(a, b).method == 'scipy'
    again = warm.solve(a * 1.001, b)
    assert again.method == 'newton-warm'
    assert np.array_equal(warm.solution, again.X)
    warm.reset()
    assert warm.solution is None
    sol = warm.solve(a, b)
    assert sol.method == 'scipy' and sol.iterations == 0 and not sol.fallback


def test_extrapolation_order_does_not_change_results():
    rng = np.random.default_rng(7)
    base = np.array([0.1, 2 * math.pi, 2 * math.pi])
    solvers = [WarmCareSolver(Q_LQR, R_LQR, max_order=k) for k in (0, 1, 2)]
    orders = set()
    for k in range(60):
        # Smooth drift for 30 steps, then noisy jumps (extrapolation should be abandoned).
        theta = base * (1 + 0.01 * k) if k < 30 else base * (1.3 + 0.02 * rng.standard_normal(3))
        a, b, q, r = paper_lqr(theta)
        sols = [s.solve(a, b) for s in solvers]
        for sol in sols:
            assert rel(sol.X, sols[0].X) <= 1e-10
        orders.add(solvers[2].order)
    assert solvers[0].order == 0
    assert 0 in orders and 2 in orders


# ------------------------------------------------------------------------------------------
# Bad inputs and equations without a stabilising solution
# ------------------------------------------------------------------------------------------

A4, B4 = system_matrices([0.1, 2 * math.pi, 2 * math.pi])


@pytest.mark.parametrize('args, error, pattern', [
    ((A4[:, :3], B4, Q_LQR, R_LQR), ShapeError, r'A must be square \(n, n\), got shape \(4, 3\)'),
    ((A4, B4[:3], Q_LQR, R_LQR), ShapeError, r'B must have shape \(4, \*\), got shape \(3, 2\)'),
    ((A4, B4, np.eye(3), R_LQR), ShapeError, r'Q must have shape \(4, 4\), got shape \(3, 3\)'),
    ((A4, B4, Q_LQR, np.eye(3)), ShapeError, r'R must have shape \(2, 2\), got shape \(3, 3\)'),
    ((A4[0], B4, Q_LQR, R_LQR), ShapeError, r'A must have shape'),
    ((np.where(np.eye(4) > 0, np.nan, A4), B4, Q_LQR, R_LQR), NonFiniteError, 'A must be finite'),
    ((A4, B4, np.diag([np.inf, 1, 1, 1]), R_LQR), NonFiniteError, 'Q must be finite'),
    ((A4, B4, Q_LQR + np.triu(np.ones((4, 4)), 1), R_LQR), ParameterError, 'Q must be symmetric'),
    ((A4, B4, -Q_LQR, R_LQR), ParameterError, 'Q must be positive semi-definite'),
    ((A4, B4, Q_LQR, np.diag([1.0, 0.0])), ParameterError, 'R must be positive definite'),
    ((A4, B4, Q_LQR, np.diag([1.0, -1.0])), ParameterError, 'R must be positive definite'),
    (('A', B4, Q_LQR, R_LQR), InputTypeError, 'A must be a 2-D array of numbers'),
    ((np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), np.eye(1)), ShapeError,
     r'A must not be empty, got shape \(0, 0\)'),
    ((A4, np.zeros((4, 0)), Q_LQR, R_LQR), ShapeError, r'B must not be empty, got shape \(4, 0\)'),
])
def test_bad_inputs_raise_clear_errors(args, error, pattern):
    with pytest.raises(error, match=pattern):
        solve_care(*args)


def test_bad_inputs_to_warm_solver():
    with pytest.raises(ParameterError, match='R must be positive definite'):
        WarmCareSolver(Q_LQR, np.zeros((2, 2)))
    with pytest.raises(ParameterError, match='max_iterations'):
        WarmCareSolver(Q_LQR, R_LQR, max_iterations=0)
    with pytest.raises(ParameterError, match='tolerance'):
        WarmCareSolver(Q_LQR, R_LQR, tolerance=0.0)
    with pytest.raises(ParameterError, match='max_order'):
        WarmCareSolver(Q_LQR, R_LQR, max_order=3)
    warm = WarmCareSolver(Q_LQR, R_LQR)
    warm.solve(A4, B4)
    with pytest.raises(ShapeError, match=r'A must have shape \(4, 4\), got shape \(3, 3\)'):
        warm.solve(np.eye(3), B4)
    with pytest.raises(ShapeError, match=r'B must have shape \(4, 2\), got shape \(4, 3\)'):
        warm.solve(A4, np.ones((4, 3)))
    with pytest.raises(NonFiniteError, match='A must be finite'):
        warm.solve(A4 * np.nan, B4)
    assert warm.solve(A4 * 1.001, B4).method == 'newton-warm'   # still usable after rejections


def test_unstabilisable_mode_raises_riccati_error():
    a = np.diag([1.0, -1.0])
    b = np.array([[0.0], [1.0]])   # the unstable mode is not reachable
    with pytest.raises(RiccatiError, match='not stabilisable'):
        solve_care(a, b, np.eye(2), [[1.0]])
    warm = WarmCareSolver(np.eye(2), [[1.0]])
    with pytest.raises(RiccatiError):
        warm.solve(a, b)


@pytest.mark.parametrize('a', [[[0.0]], [[0.0, 1.0], [-1.0, 0.0]]])
def test_imaginary_axis_mode_unseen_by_q_raises_riccati_error(a):
    a = np.array(a)
    n = a.shape[0]
    b = np.eye(n)[:, :1] if n == 1 else np.array([[0.0], [1.0]])
    with pytest.raises(RiccatiError, match='imaginary'):
        solve_care(a, b, np.zeros((n, n)), [[1.0]])


def test_warm_solver_raises_when_new_model_has_no_solution():
    warm = WarmCareSolver(np.eye(2), [[1.0]])
    warm.solve(np.diag([-1.0, -2.0]), np.array([[0.0], [1.0]]))
    with pytest.raises(RiccatiError):
        warm.solve(np.diag([1.0, -2.0]), np.array([[0.0], [1.0]]))
