"""Argument checks shared by every public function: one place for the rules and the messages.

Every check names the argument and the allowed range, raises ``TypeError`` for a value of the wrong
kind and ``ValueError`` for a value of the right kind outside its range (the scipy ``_ivp/common.py``
convention).  Booleans are never accepted as numbers, strings never as numbers or matrices.
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

__all__ = ["real", "complex_number", "positive", "nonnegative", "integer", "flag", "choice", "real_matrix",
           "real_vector", "is_model", "MAX_STATES", "MAX_GRID_CELLS", "MAX_PADE_ORDER",
           "MAX_EXPANSION_STATES", "MAX_EXPANSION_BYTES", "MAX_COLLOCATION_SIZE", "MAX_BRANCHES",
           "MAX_SAMPLES"]

# Documented size limits: beyond them a call refuses instead of running out of memory or time.
MAX_STATES = 400            # states of a LinearDDE (dense eigenproblems of size N*n)
MAX_GRID_CELLS = 4_000_000  # cells of a stability chart (a 2000 x 2000 grid)
MAX_PADE_ORDER = 20         # control.pade loses all accuracy beyond (coefficients overflow ~ order 30)
# The exact expansion of det Delta costs ~ 2^n n products of (n+1)^(m+1) tensors (n = 14: 2.5 s).
MAX_EXPANSION_STATES = 14
MAX_EXPANSION_BYTES = 200_000_000   # peak memory of the expansion's column-subset tables
# Dense collocation eigenproblems n (N + 1) wide: 2500 takes ~20 s on one core, 6000 ~ 5 min.
MAX_COLLOCATION_SIZE = 2500
MAX_BRANCHES = 100_000       # roots, branches or crossing curves listed by one closed-form call
MAX_SAMPLES = 10_000_000     # grid points of one closed-form curve or bracketing grid


def _is_bool(x) -> bool:
    return isinstance(x, (bool, np.bool_))


def real(x, name: str, *, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False,
         finite: bool = True) -> float:
    """``x`` as a float, checked against [lo, hi] (open ends where asked).

    Parameters
    ----------
    x : object
        The value given by the caller.
    name : str
        The argument's name, used in the message.
    lo, hi : float, optional
        Allowed range; None means unbounded on that side.
    lo_open, hi_open : bool
        Exclude the bound itself.
    finite : bool
        Refuse NaN and +-inf (NaN is refused always).

    Returns
    -------
    float

    Raises
    ------
    TypeError
        ``x`` is not a real scalar (bool, str, complex with nonzero imaginary part, array).
    ValueError
        ``x`` is NaN, infinite (with ``finite``), or outside the range.
    """
    if _is_bool(x) or isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be a real number, got {x!r}")
    if np.ndim(x) != 0:
        raise TypeError(f"{name} must be a real scalar, got an array of shape {np.shape(x)}")
    if isinstance(x, (complex, np.complexfloating)):
        if complex(x).imag != 0:
            raise TypeError(f"{name} must be real, got {x!r}")
        x = complex(x).real
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number, got {x!r}") from exc
    if math.isnan(v) or (finite and math.isinf(v)):
        raise ValueError(f"{name} must be finite, got {x!r}")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        raise ValueError(f"{name} must be {_range_text(lo, hi, lo_open, hi_open)}, got {x!r}")
    return v


def complex_number(x, name: str) -> complex:
    """``x`` as a finite complex scalar (real numbers accepted; bools, strings, arrays are not).

    Parameters
    ----------
    x : object
        The value given by the caller.
    name : str
        The argument's name, used in the message.

    Returns
    -------
    complex

    Raises
    ------
    TypeError
        Not a numeric scalar.
    ValueError
        NaN or infinite real or imaginary part.
    """
    if _is_bool(x) or isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be a complex number, got {x!r}")
    if np.ndim(x) != 0:
        raise TypeError(f"{name} must be a scalar, got an array of shape {np.shape(x)}")
    try:
        z = complex(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a complex number, got {x!r}") from exc
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return z


def _range_text(lo, hi, lo_open, hi_open) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"{'<' if hi_open else '<='} {hi:g}"


def positive(x, name: str) -> float:
    """``x`` as a finite float > 0 (see :func:`real`)."""
    return real(x, name, lo=0.0, lo_open=True)


def nonnegative(x, name: str) -> float:
    """``x`` as a finite float >= 0 (see :func:`real`)."""
    return real(x, name, lo=0.0)


def integer(x, name: str, *, lo=None, hi=None) -> int:
    """``x`` as an int in [lo, hi]; floats with an integral value are accepted, bools are not.

    Raises
    ------
    TypeError
        Not an integer.
    ValueError
        Outside [lo, hi].
    """
    if _is_bool(x) or isinstance(x, (str, bytes)) or x is None or np.ndim(x) != 0:
        raise TypeError(f"{name} must be an integer, got {x!r}")
    if isinstance(x, numbers.Integral):
        v = int(x)
    elif isinstance(x, numbers.Real) and math.isfinite(float(x)) and float(x).is_integer():
        v = int(x)
    else:
        raise TypeError(f"{name} must be an integer, got {x!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{name} must be an integer {_range_text(lo, hi, False, False)}, got {x!r}")
    return v


def flag(x, name: str) -> bool:
    """``x`` as a bool; only True/False (numpy bools included) are accepted."""
    if not _is_bool(x):
        raise TypeError(f"{name} must be True or False, got {x!r}")
    return bool(x)


def choice(x, name: str, options) -> str:
    """``x`` if it is one of ``options`` (strings compared exactly), else ValueError listing them."""
    opts = tuple(options)
    if not isinstance(x, str):
        raise TypeError(f"{name} must be one of {', '.join(map(repr, opts))}, got {x!r}")
    if x not in opts:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, opts))}, got {x!r}")
    return x


def real_matrix(A, name: str, n: int | None = None) -> np.ndarray:
    """``A`` as a finite real square float matrix (a scalar becomes 1x1), of size n when given.

    Raises
    ------
    TypeError
        Not numeric, complex with nonzero imaginary part, or a string.
    ValueError
        Not square, empty, of the wrong size, with NaN/inf entries, or larger than
        :data:`MAX_STATES`.
    """
    if isinstance(A, (str, bytes)) or A is None:
        raise TypeError(f"{name} must be a real square matrix, got {A!r}")
    try:
        arr = np.asarray(A)
    except ValueError as exc:  # ragged nested lists
        raise ValueError(f"{name} must be a square matrix with rows of one length") from exc
    if arr.dtype == object:
        bad = [v for v in arr.ravel() if _is_bool(v) or not isinstance(v, numbers.Number)]
        if bad:
            raise TypeError(f"{name} must be a real numeric matrix; it has the entry {bad[0]!r}")
        try:
            arr = arr.astype(complex if any(isinstance(v, complex) for v in arr.ravel())
                             else float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"{name} must be a real numeric matrix (entries of {name} are "
                            "not all numbers)") from exc
    if np.iscomplexobj(arr):
        if np.any(arr.imag != 0):
            raise TypeError(f"{name} must be real: complex coefficients are not supported")
        arr = arr.real
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name} must be a real numeric matrix, got dtype {arr.dtype}")
    arr = np.array(arr, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} must be at least 1x1")
    if arr.shape[0] > MAX_STATES:
        raise ValueError(f"{name} is {arr.shape[0]}x{arr.shape[0]}; at most {MAX_STATES} states "
                         "are supported (_checks.MAX_STATES)")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has shape {arr.shape}, but A0 is {n}x{n}: all matrices must "
                         "have one size")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf entries; all entries must be finite")
    return arr


def real_vector(v, name: str, n: int | None = None) -> np.ndarray:
    """``v`` as a finite real 1-D float array (of length n when given)."""
    if isinstance(v, (str, bytes)) or v is None:
        raise TypeError(f"{name} must be a real vector, got {v!r}")
    try:
        arr = np.asarray(v)
    except ValueError as exc:
        raise ValueError(f"{name} must be a flat vector") from exc
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name} must be a real numeric vector")
    if np.iscomplexobj(arr):
        if np.any(arr.imag != 0):
            raise TypeError(f"{name} must be real")
        arr = arr.real
    arr = np.array(arr, dtype=float).reshape(-1)
    if n is not None and arr.size != n:
        raise ValueError(f"{name} must have {n} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf entries; all entries must be finite")
    return arr


def is_model(obj) -> bool:
    """True for a delaystab model (built-in or TOML): it builds its linear DDE from parameters.

    The one test used everywhere ("is this a model or a bare system?"); duck-typed so that this
    leaf module does not import the models package.
    """
    return (callable(getattr(obj, "linear_dde", None))
            and isinstance(getattr(obj, "parameters", None), Mapping)
            and callable(getattr(obj, "nonlinear_system", None)))
