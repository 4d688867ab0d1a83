"""
Tests of the core's per-step fast paths against the public functions they stand in for.

The controller's step uses private helpers that compute, once per configuration, what the
public functions recompute at every call (docs/riccati.md, "Per-step cost"). Each helper is
checked here against the public function on random and paper models, and the whole controller
step against a step assembled from the public functions alone.
"""

import math

from alqg_ros.core import riccati
from alqg_ros.core.controller import AdaptiveLqgController, ControllerConfig
from alqg_ros.core.errors import NonFiniteError, ParameterError, ShapeError
from alqg_ros.core.kalman import (_discretise_observer, _expm, _ObserverDiscretiser,
                                  discretise_observer, kalman_gain, PAPER_W)
from alqg_ros.core.lqr import (_FeedforwardMaps, _GainFormula, control_law,
                               feedforward_matrices, lqr_gain, PAPER_Q, PAPER_R)
from alqg_ros.core.model import (_inverse_inertia, _state_matrix, _trusted_theta, C_MATRIX,
                                 check_theta, DEFAULT_CONSTANTS, input_matrix, NOMINAL_THETA,
                                 RobotConstants, system_matrices)
from alqg_ros.core.plant import Plant, PlantConfig, TruthSchedule
from alqg_ros.core.riccati import WarmCareSolver
from alqg_ros.core.validation import as_array
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import scipy.linalg

THETAS = st.tuples(st.floats(1e-4, 5.0), st.floats(0.1, 2000.0), st.floats(0.1, 2000.0))
B = input_matrix()


def _paper_gain(theta):
    """Return the Kalman gain of the paper's filter at ``theta`` (eqs. 1.20-1.22)."""
    a, _ = system_matrices(theta)
    p = riccati.solve_care(a.T, C_MATRIX.T, np.eye(4), PAPER_W).X
    return a, kalman_gain(p, C_MATRIX, PAPER_W)


# ------------------------------------------------------------------------------------------
# matrix exponential and observer discretisation
# ------------------------------------------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(theta=THETAS, dt=st.floats(1e-5, 1e-2))
def test_expm_equals_scipy_bit_for_bit_on_observer_matrices(theta, dt):
    a, g = _paper_gain(theta)
    augmented = np.zeros((10, 10))
    augmented[:4, :4] = (a - g) * dt
    augmented[:4, 4:6] = B * dt
    augmented[:4, 6:] = g * dt
    np.testing.assert_array_equal(_expm(augmented), scipy.linalg.expm(augmented))


@pytest.mark.parametrize('scale', [1e-6, 0.1, 1.0, 30.0])
def test_expm_equals_scipy_on_random_and_structured_matrices(scale):
    rng = np.random.default_rng(7)
    for _ in range(10):
        m = scale * rng.standard_normal((6, 6))
        np.testing.assert_array_equal(_expm(m), scipy.linalg.expm(m))
    # triangular and diagonal inputs take scipy's own special branches
    m = scale * np.triu(rng.standard_normal((5, 5)))
    np.testing.assert_array_equal(_expm(m), scipy.linalg.expm(m))
    d = np.diag(scale * rng.standard_normal(4))
    np.testing.assert_array_equal(_expm(d), scipy.linalg.expm(d))


def test_expm_of_a_nilpotent_matrix_is_its_finite_series():
    # closed-form oracle: N^3 = 0, so exp(N) = I + N + N^2 / 2
    n = np.array([[0.0, 2.0, 3.0], [0.0, 0.0, 5.0], [0.0, 0.0, 0.0]])
    n = n + n.T * 0.0
    rotated = n[::-1, ::-1].T  # lower triangular, also nilpotent
    for m in (n, rotated):
        np.testing.assert_allclose(_expm(m), np.eye(3) + m + m @ m / 2.0, rtol=0, atol=1e-14)
    # a rotation generator (both bands non-zero): exp = [[cos, -sin], [sin, cos]]
    angle = 0.7
    gen = np.array([[0.0, -angle], [angle, 0.0]])
    np.testing.assert_allclose(_expm(gen), [[math.cos(angle), -math.sin(angle)],
                                            [math.sin(angle), math.cos(angle)]], atol=1e-15)


@pytest.mark.parametrize('method', ['zoh', 'euler'])
@pytest.mark.parametrize('theta', [NOMINAL_THETA, [0.1, 2 * math.pi, 2 * math.pi],
                                   [5.0, 0.1, 2000.0]])
def test_discretiser_equals_discretise_observer(method, theta):
    a, g = _paper_gain(theta)
    fast = _ObserverDiscretiser(B, C_MATRIX, 1e-3, method).discretise(a, g)
    slow = discretise_observer(a, B, g, C_MATRIX, 1e-3, method)
    for name in ('phi', 'gamma_u', 'gamma_y'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))


def test_discretiser_with_a_non_identity_output_matrix():
    a, g = _paper_gain(NOMINAL_THETA)
    c = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])
    g = g[:, :3]
    fast = _ObserverDiscretiser(B, c, 1e-3, 'zoh').discretise(a, g)
    slow = _discretise_observer(a, B, g, c, 1e-3, 'zoh')
    for name in ('phi', 'gamma_u', 'gamma_y'):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=1e-14,
                                   atol=1e-17)
    # and against the definition: phi = exp((A - G C) dt)
    np.testing.assert_allclose(fast.phi, scipy.linalg.expm((a - g @ c) * 1e-3), rtol=1e-13)


# ------------------------------------------------------------------------------------------
# gains and feedforward
# ------------------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(theta=THETAS)
def test_gain_formulas_equal_lqr_gain_and_kalman_gain(theta):
    a, _ = system_matrices(theta)
    m = riccati.solve_care(a, B, PAPER_Q, PAPER_R).X
    p = riccati.solve_care(a.T, C_MATRIX.T, np.eye(4), PAPER_W).X
    k_fast = _GainFormula(B.T, PAPER_R, negate=True).gain(m)
    g_fast = _GainFormula(C_MATRIX, PAPER_W, negate=False).gain(p).T
    # diagonal weights: reciprocal products, as LAPACK's solve does (one rounding at most)
    np.testing.assert_allclose(k_fast, lqr_gain(m, B, PAPER_R), rtol=4e-16, atol=0)
    np.testing.assert_allclose(g_fast, kalman_gain(p, C_MATRIX, PAPER_W), rtol=4e-16, atol=0)


def test_gain_formula_with_a_full_weight_solves_it():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((4, 4))
    x = x + x.T
    r = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(_GainFormula(B.T, r, negate=True).gain(x),
                               -np.linalg.solve(r, B.T @ x), rtol=1e-14)
    # closed form for a diagonal weight: K = -diag(1 / r) B^T X
    np.testing.assert_allclose(_GainFormula(B.T, PAPER_R, negate=True).gain(x),
                               -(B.T @ x) / np.diag(PAPER_R)[:, None], rtol=1e-15)


@settings(max_examples=40, deadline=None)
@given(theta=THETAS)
def test_feedforward_maps_equal_feedforward_matrices(theta):
    a, b = system_matrices(theta)
    fast = _FeedforwardMaps(_inverse_inertia(DEFAULT_CONSTANTS), b).maps(a)
    slow = feedforward_matrices(a, b)
    np.testing.assert_allclose(fast[0], slow[0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(fast[1], slow[1], rtol=1e-15, atol=0)
    # closed form of eqs. 1.13-1.14 for this model: tau_ref = k_f omega_ref,
    # u_ref = -(s k_bw / k_g) tau_ref with s the sign of eq. 1.8
    k_f, k_bw_r, k_bw_l = theta
    np.testing.assert_allclose(fast[0][2:], k_f * np.eye(2), rtol=1e-12, atol=1e-12 * k_f)
    np.testing.assert_allclose(np.diag(fast[1]), [k_f * k_bw_r / 0.5, k_f * k_bw_l / 0.5],
                               rtol=1e-12)


def test_feedforward_maps_refuse_a_bad_input_matrix():
    with pytest.raises(ParameterError, match='B1'):
        _FeedforwardMaps(_inverse_inertia(DEFAULT_CONSTANTS), np.ones((4, 2)))
    with pytest.raises(ParameterError, match='B2'):
        _FeedforwardMaps(_inverse_inertia(DEFAULT_CONSTANTS), np.zeros((4, 2)))


# ------------------------------------------------------------------------------------------
# validation fast paths accept and refuse exactly what the full checks do
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('theta', [[0.1, 1.0, 1.0], [0.0, 0.0, 0.0], [1e300, 1e300, 1e300]])
def test_trusted_theta_accepts_what_check_theta_accepts(theta):
    array = np.array(theta)
    np.testing.assert_array_equal(_trusted_theta(array), check_theta(array))
    np.testing.assert_array_equal(_state_matrix(_trusted_theta(array), DEFAULT_CONSTANTS),
                                  system_matrices(array)[0])


@pytest.mark.parametrize('theta, error', [
    ([float('nan'), 1.0, 1.0], NonFiniteError),
    ([0.1, float('inf'), 1.0], NonFiniteError),
    ([0.1, -1.0, 1.0], ParameterError),
    ([0.1, 1.0], ShapeError),
])
def test_trusted_theta_refuses_what_check_theta_refuses(theta, error):
    with pytest.raises(error):
        _trusted_theta(np.array(theta))
    with pytest.raises(error):
        check_theta(np.array(theta))


def test_finiteness_checks_survive_overflowing_squares():
    huge = np.full((4, 4), 1e200)  # finite, but the sum of squares overflows
    assert riccati._matrix(huge, 'A', rows=4, cols=4) is huge
    np.testing.assert_array_equal(as_array(huge[0], 'y', (4,)), huge[0])
    for bad in (float('nan'), float('inf'), -float('inf')):
        matrix = np.eye(4)
        matrix[2, 1] = bad
        with pytest.raises(NonFiniteError):
            riccati._matrix(matrix, 'A', rows=4, cols=4)
        with pytest.raises(NonFiniteError):
            as_array(matrix[2], 'y', (4,))
    with pytest.raises(ShapeError):
        riccati._matrix(np.eye(3), 'A', rows=4, cols=4)


# ------------------------------------------------------------------------------------------
# warm Riccati: every solution still verified independently
# ------------------------------------------------------------------------------------------

def test_warm_solutions_along_the_adapted_ramp_are_stabilising_and_accurate():
    lqr = WarmCareSolver(PAPER_Q, PAPER_R)
    kalman = WarmCareSolver(np.eye(4), PAPER_W)
    start = np.array([0.1, 2 * math.pi, 2 * math.pi])
    for i in range(300):
        theta = start + (NOMINAL_THETA - start) * min(1.0, i / 200.0)
        a, b = system_matrices(theta)
        for solver, (aa, bb, q, r) in ((lqr, (a, b, PAPER_Q, PAPER_R)),
                                       (kalman, (a.T, C_MATRIX.T, np.eye(4), PAPER_W))):
            sol = solver.solve(aa, bb)
            g = bb @ np.linalg.solve(r, bb.T)
            assert riccati.relative_residual(aa, g, q, sol.X) <= riccati.RESIDUAL_TOLERANCE
            assert np.max(np.linalg.eigvals(aa - g @ sol.X).real) < 0.0
            np.testing.assert_allclose(sol.X, sol.X.T, rtol=0, atol=0)
            if i % 50 == 0:
                reference = scipy.linalg.solve_continuous_are(aa, bb, q, r, balanced=False)
                assert np.linalg.norm(sol.X - reference) <= 1e-8 * np.linalg.norm(reference)


def test_verify_still_rejects_a_non_stabilising_candidate_when_told_it_is_definite():
    # X = -M (M the stabilising solution) is not stabilising: the S > 0 certificate fails and
    # the eigenvalue test rejects it even though the caller claims X > 0.
    a, b = system_matrices(NOMINAL_THETA)
    g = b @ np.linalg.solve(PAPER_R, b.T)
    m = riccati.solve_care(a, b, PAPER_Q, PAPER_R).X
    x, _, reason = riccati._verify(a, g, PAPER_Q, -m, iterate=True, definite=True)
    assert x is None and reason


# ------------------------------------------------------------------------------------------
# the controller step against one built from the public functions alone
# ------------------------------------------------------------------------------------------

def _reference_step(state, config, y, r):
    """One controller step from public functions only (docs/architecture.md, steps 1-5)."""
    gamma = np.asarray(config.adapter.gamma)
    e = state['x_hat'] - y
    drive = np.array([0.5 * (e[0] + e[1]), e[2], e[3]])
    theta, _, _ = config.adapter.bounds.project(state['theta'] + gamma * drive * state['theta'])
    a, b = system_matrices(theta, config.constants)
    m = state['lqr'].solve(a, b).X
    p = state['kalman'].solve(a.T, C_MATRIX.T).X
    k = lqr_gain(m, b, config.r)
    g = kalman_gain(p, C_MATRIX, config.w)
    observer = discretise_observer(a, b, g, C_MATRIX, config.dt, 'zoh')
    state_map, input_map = feedforward_matrices(a, b)
    u = control_law(k, state['x_hat'], state_map @ r, input_map @ r)
    x_hat = state['x_hat']
    state['x_hat'] = observer.propagate(x_hat, u, y)
    state['theta'] = theta
    return u, x_hat, theta


@pytest.mark.parametrize('constants', [DEFAULT_CONSTANTS, RobotConstants(m_b=4.0, k_g=0.8)])
def test_controller_step_equals_the_public_functions_composed(constants):
    config = ControllerConfig(constants=constants)
    controller = AdaptiveLqgController(config)
    plant = Plant(PlantConfig(constants=constants, truth=TruthSchedule()))
    y = plant.measure()
    controller.reset(y)
    state = {'x_hat': y.copy(), 'theta': config.theta0.copy(),
             'lqr': WarmCareSolver(config.q, config.r),
             'kalman': WarmCareSolver(config.process_noise, config.w)}
    worst = 0.0
    for k in range(300):
        r = np.array([2.0, 2.0]) if (k // 125) % 2 == 0 else np.array([1.0, 1.0])
        step = controller.step(y, r)
        u, x_hat, theta = _reference_step(state, config, y, r)
        np.testing.assert_array_equal(step.x_hat, x_hat)
        np.testing.assert_array_equal(step.theta, theta)
        worst = max(worst, float(np.max(np.abs(step.u - u)) / np.max(np.abs(u))))
        plant.step(step.u)
        y = plant.measure()
    # The same arithmetic but for reciprocal-vs-division and dot-vs-matmul roundings.
    assert worst <= 1e-12
