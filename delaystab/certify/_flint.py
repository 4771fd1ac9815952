"""python-flint, the ball arithmetic behind every certificate (a required dependency), and the
few floating-point helpers whose error is proven from IEEE 754 operations alone."""
from __future__ import annotations

import numpy as np

from .._deps import require
from .._linalg import UNIT_ROUNDOFF as _U

flint = require("flint", "python-flint", "ball arithmetic of the certified root counts")
acb, arb, acb_mat = flint.acb, flint.arb, flint.acb_mat

__all__ = ["flint", "acb", "arb", "acb_mat", "abs_ub", "abs_lb"]


def _abs_scaled(z):
    z = np.asarray(z, dtype=complex)
    a, b = np.abs(z.real), np.abs(z.imag)
    big, small = np.maximum(a, b), np.minimum(a, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.where(big > 0, small / np.where(big > 0, big, 1.0), 0.0)
    return big * np.sqrt(1.0 + q * q)


def abs_ub(z):
    """Upper bound of |z| from +, *, /, sqrt only (relative error of the formula <= 5u)."""
    return _abs_scaled(z) * (1.0 + 8 * _U)


def abs_lb(z):
    """Lower bound of |z| (see :func:`abs_ub`)."""
    return _abs_scaled(z) * (1.0 - 8 * _U)
