import casadi as ca
import numpy as np
import pytest

from twistwalk.errors import ParameterError
from twistwalk.hzd.bezier import bezier, bezier_derivative_coefficients

ALPHA = np.random.default_rng(3).normal(size=(4, 6))


def test_endpoints_are_the_first_and_last_columns():
    np.testing.assert_allclose(bezier(ALPHA, 0.0), ALPHA[:, 0], atol=1e-15)
    np.testing.assert_allclose(bezier(ALPHA, 1.0), ALPHA[:, -1], atol=1e-15)


def test_endpoint_derivatives():
    d = bezier_derivative_coefficients(ALPHA)
    M = ALPHA.shape[1] - 1
    np.testing.assert_allclose(bezier(d, 0.0), M * (ALPHA[:, 1] - ALPHA[:, 0]), atol=1e-13)
    np.testing.assert_allclose(bezier(d, 1.0), M * (ALPHA[:, -1] - ALPHA[:, -2]), atol=1e-13)


@pytest.mark.parametrize("s", [0.1, 0.37, 0.5, 0.93])
def test_derivatives_match_finite_differences(s):
    d1 = bezier_derivative_coefficients(ALPHA)
    d2 = bezier_derivative_coefficients(d1)
    h = 1e-5
    fd1 = (bezier(ALPHA, s + h) - bezier(ALPHA, s - h)) / (2 * h)
    fd2 = (bezier(ALPHA, s + h) - 2 * bezier(ALPHA, s) + bezier(ALPHA, s - h)) / h**2
    np.testing.assert_allclose(bezier(d1, s), fd1, atol=1e-8)
    np.testing.assert_allclose(bezier(d2, s), fd2, atol=1e-4)


def test_array_casadi_and_scalar_agree():
    s = np.linspace(0, 1, 7)
    cols = bezier(ALPHA, s)
    x = ca.SX.sym("s")
    f = ca.Function("b", [x], [bezier(ca.DM(ALPHA), x)])
    for k, sk in enumerate(s):
        np.testing.assert_allclose(cols[:, k], bezier(ALPHA, sk), atol=1e-14)
        np.testing.assert_allclose(np.array(f(sk)).ravel(), cols[:, k], atol=1e-14)


def test_constant_coefficients_give_a_constant_and_a_partition_of_unity():
    c = np.tile([[1.0], [-2.0]], (1, 5))
    np.testing.assert_allclose(bezier(c, np.linspace(0, 1, 11)), np.tile([[1.0], [-2.0]], 11))
    np.testing.assert_allclose(bezier_derivative_coefficients(c), 0.0)


def test_degree_zero_is_rejected():
    with pytest.raises(ParameterError):
        bezier(np.ones((4, 1)), 0.5)
    with pytest.raises(ParameterError):
        bezier_derivative_coefficients(np.ones((4, 1)))
