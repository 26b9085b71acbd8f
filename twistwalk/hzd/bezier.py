"""Bézier polynomials for virtual constraints (numpy and CasADi alike).

A Bézier polynomial of degree ``M`` with coefficient columns ``alpha[:, k]`` is
``b(s) = sum_k alpha[:, k] C(M, k) s^k (1 - s)^(M - k)`` on ``s in [0, 1]``; it starts at
``alpha[:, 0]``, ends at ``alpha[:, M]``, and its derivative is the Bézier polynomial of
degree ``M - 1`` with coefficients ``M (alpha[:, k + 1] - alpha[:, k])``.
"""

from __future__ import annotations

from math import comb

import numpy as np

from twistwalk.errors import ParameterError


def bezier(alpha, s):
    """Evaluate a Bézier polynomial.

    Parameters
    ----------
    alpha : numpy.ndarray or casadi matrix, shape (n, M + 1)
        Coefficient columns, ``M >= 1``.
    s : float, numpy.ndarray or casadi scalar
        Phase in [0, 1]; a 1-D numpy array gives one column per value.

    Returns
    -------
    numpy.ndarray or casadi matrix
        ``(n,)`` for a scalar ``s`` (numpy), ``(n, len(s))`` for an array, ``(n, 1)`` in CasADi.
    """
    degree = alpha.shape[1] - 1
    if degree < 1:
        raise ParameterError(f"Bézier degree must be >= 1, got {degree}")
    if isinstance(alpha, np.ndarray) and np.ndim(s) == 1:
        s = np.asarray(s, dtype=float)
        basis = np.stack(
            [comb(degree, k) * s**k * (1 - s) ** (degree - k) for k in range(degree + 1)]
        )
        return alpha @ basis
    out = 0
    for k in range(degree + 1):
        out = out + alpha[:, k] * (comb(degree, k) * s**k * (1 - s) ** (degree - k))
    return out


def bezier_derivative_coefficients(alpha):
    """Coefficients of ``d b / d s``: ``M (alpha[:, k + 1] - alpha[:, k])``, degree ``M - 1``.

    Parameters
    ----------
    alpha : numpy.ndarray or casadi matrix, shape (n, M + 1)
        Coefficient columns, ``M >= 1``.

    Returns
    -------
    numpy.ndarray or casadi matrix, shape (n, M)
        The derivative's coefficients.
    """
    degree = alpha.shape[1] - 1
    if degree < 1:
        raise ParameterError(f"Bézier degree must be >= 1 to differentiate, got {degree}")
    return degree * (alpha[:, 1:] - alpha[:, :-1])
