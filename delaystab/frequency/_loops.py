r"""The open loops: ``DelayedLoop`` (rational G times a loop delay) and, in ``_ddeloop``, ``DDELoop``
(a plant with internal delays), both behind one private interface, ``Loop``.

Every frequency algorithm (crossings, margins, Nyquist, Bode, Padé) is written once against that
interface (as ControlSystems.jl's ``DelayLtiSystem`` serves input/output and internal delays alike):

==========================  =========================================================================
``__call__(s)``             L(s) at complex s (vectorised)
``_value_and_derivative``   (L(s), dL/ds)
``_rate_bounds(a, b)``      upper bounds of |d log|L(iw)|/dw| and |d arg L(iw)/dw| over [a, b]
``_disk_bound(m, rho)``     an upper bound of |dL/ds| over the disk |s - m| <= rho
``_tail_frequency(level)``  W with |L(iw) - D e^{-iw tau}| < level for w >= W (and on large arcs)
``_scales()``               characteristic frequencies (seed grids)
``_resonances()``           (|Im q|, |Re q|) of lightly damped poles/zeros (seed grids)
``_singular_points()``      w >= 0 of poles/zeros on the imaginary axis (segments)
``_axis_poles()``           w >= 0 of poles on the imaginary axis (Nyquist indentations)
``_indent_scale(y)``        distance from iy to the nearest other feature (indentation radius)
``_axis_order(y)``          net pole order at iy (phase jump across it, -pi per pole)
``_low_frequency_phase()``  the phase as w -> 0+ (Bode convention)
``_pade_system(n)``         the rational loop with every delay replaced by control.pade(tau, n)
``_pade_response(n, w)``    its frequency response
==========================  =========================================================================

For ``DelayedLoop`` the bounds are proven from the factored G (``_factored``); for ``DDELoop`` they
come from a Neumann-series bound on Delta(s)^-1 evaluated in floating point (``certified = False``).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from .. import _checks
from .._json import jsonable
from .._linalg import balance_scaling
from ..systems import LinearDDE, QuasiPolynomial
from ._factored import Factored

__all__ = ["DelayedLoop"]


def loop_delays(tau) -> tuple:
    """The loop delay(s) as a tuple of floats >= 0 (a sequence of delays in series is allowed)."""
    if isinstance(tau, (str, bytes)):
        raise TypeError(f"tau must be a real number or a sequence of real numbers, got {tau!r}")
    if np.ndim(tau) == 0:
        return (_checks.nonnegative(tau, "tau"),)
    items = list(np.ravel(np.asarray(tau, dtype=object)))
    if not items:
        raise ValueError("tau must be a delay >= 0 or a non-empty sequence of delays")
    return tuple(_checks.nonnegative(t, f"tau[{j}]") for j, t in enumerate(items))


def pade_order(order) -> int:
    """A Padé order n in [1, MAX_PADE_ORDER] (``control.pade`` is useless beyond)."""
    n = _checks.integer(order, "Pade order", lo=1)
    if n > _checks.MAX_PADE_ORDER:
        raise ValueError(f"Pade order must be <= {_checks.MAX_PADE_ORDER}, got {order!r}: control.pade "
                         "loses all accuracy beyond (its coefficients overflow near order 30) and "
                         "order 20 already matches the exact delay to rounding over 20/tau rad/s")
    return n


def pade_coefficients(tau: float, order: int) -> tuple:
    """(num, den) of ``control.pade(tau, order)`` as float arrays (descending powers)."""
    import control
    num, den = control.pade(tau, order)
    return np.asarray(num, float), np.asarray(den, float)


def pade_tf(tau: float, order: int):
    """``control.pade(tau, order)`` as a ``control.TransferFunction`` (1 for tau = 0)."""
    import control
    if tau == 0.0:
        return control.tf([1.0], [1.0])
    return control.tf(*pade_coefficients(tau, order))


def close_loop(A0, delays, b, c, d: float, tau: float, *, name, source: str) -> LinearDDE:
    """The plant x' = A0 x + sum_j Aj x(t - tau_j) + b u, y = c^T x + d u closed by u(t) = -y(t - tau).

    tau > 0: x' = A0 x + sum_j Aj x(t - tau_j) - b c^T x(t - tau) (retarded only for d = 0);
    tau = 0: the undelayed matrix A0 - b c^T / (1 + d).  ``DelayedLoop`` (no internal delays) and
    ``DDELoop`` both close their loop here.
    """
    meta = {"source": source, "tau": tau}
    bc = np.outer(b, c)
    if tau == 0.0:
        if 1.0 + d == 0.0:
            raise ValueError("the loop is ill-posed: 1 + G(inf) = 1 + d = 0")
        return LinearDDE(A0 - bc / (1.0 + d), delays, name=name, meta=meta)
    if d != 0.0:
        raise ValueError(f"G is not strictly proper (G(inf) = d = {d:g}) and tau > 0: the closed loop is a "
                         "neutral delay equation, which LinearDDE (retarded) cannot represent")
    return LinearDDE(A0, list(delays) + [(tau, -bc)], name=name, meta=meta)


def as_loop(loop):
    """A DelayedLoop or DDELoop as given, or a model's open loop (``model.loop()``)."""
    if isinstance(loop, Loop):
        return loop
    if _checks.is_model(loop) and callable(getattr(loop, "loop", None)):
        return loop.loop()
    raise TypeError(f"loop must be a DelayedLoop or DDELoop (or a model with .loop()), got "
                    f"{type(loop).__name__}")


class Loop:
    """The private interface shared by ``DelayedLoop`` and ``DDELoop`` (see the module docstring).

    Subclasses set ``tau`` (total loop delay), ``taus``, ``name`` and ``certified`` and implement the
    hooks; the public evaluation methods below are written once.
    """

    certified = True
    internal_delays: tuple = ()

    def __setattr__(self, name, value):
        # loops are immutable (results and grids are cached on them); private caches may be set
        if self.__dict__.get("_frozen") and not name.startswith("_"):
            raise AttributeError(f"{type(self).__name__} is immutable: use with_gain / with_delay "
                                 "for a changed loop")
        object.__setattr__(self, name, value)

    def _memo(self, key, compute):
        """compute() once per key for this (immutable) loop: the results of margins and nyquist
        are shared by every caller asking with the same options."""
        cache = self.__dict__.setdefault("_results", {})
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    # -- evaluation (public, written once) --------------------------------------------------------
    def __call__(self, s):
        """L(s) at complex s (vectorised).

        Parameters
        ----------
        s : complex or array_like of complex

        Returns
        -------
        complex or complex ndarray
        """
        out = self._eval(np.asarray(s, dtype=complex))
        return out if np.ndim(out) else complex(out)

    def frequency_response(self, omega):
        """L(i omega), exact (the delays are not approximated).

        Parameters
        ----------
        omega : float or array_like
            Frequencies (rad/s).

        Returns
        -------
        complex or complex ndarray
        """
        return self(1j * np.asarray(omega, dtype=float))

    def derivative(self, s):
        """dL/ds at complex s (vectorised).

        Parameters
        ----------
        s : complex or array_like of complex

        Returns
        -------
        complex or complex ndarray
        """
        _, d = self._value_and_derivative(np.asarray(s, dtype=complex))
        return d if np.ndim(d) else complex(d)

    def phase(self, omega):
        """Continuous (unwrapped) phase of L(i omega) in radians, omega >= 0.

        Lifted along a grid on which every step of the phase is proved below 1 rad (by the loop's
        rate bound), starting from the Bode convention at omega -> 0+ (-pi/2 per integrator, -pi for
        a negative static gain); across a pole on the imaginary axis it drops by pi.

        Parameters
        ----------
        omega : float or array_like
            Frequencies (rad/s, >= 0).

        Returns
        -------
        float or ndarray
        """
        from ._crossings import continuous_phase
        w = np.asarray(omega, dtype=float)
        out = continuous_phase(self, w.ravel()).reshape(w.shape)
        return out if out.ndim else float(out)

    def rational_response(self, omega):
        """The response without the loop delay: G(i omega), or the delayed plant's response.

        Parameters
        ----------
        omega : float or array_like
            Frequencies (rad/s).

        Returns
        -------
        complex ndarray
        """
        return self._plant(1j * np.asarray(omega, dtype=float))

    def with_gain(self, k: float):
        """The loop k L(s).

        Parameters
        ----------
        k : float
            Gain factor.

        Returns
        -------
        DelayedLoop or DDELoop
        """
        return self._scaled(_checks.real(k, "k"))

    def with_delay(self, tau):
        """The same loop with another loop (input/output) delay.

        Parameters
        ----------
        tau : float or sequence of float
            New loop delay(s), s.

        Returns
        -------
        DelayedLoop or DDELoop
        """
        return self._delayed(tau)

    def _eval(self, s):  # pragma: no cover - interface
        raise NotImplementedError

    def _value_and_derivative(self, s):  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def kind(self) -> str:
        """'loop delay' (rational G times e^{-s tau}) or 'internal delays' (a delayed plant)."""
        return "internal delays" if self.internal_delays else "loop delay"

    @property
    def strictly_proper(self) -> bool:
        """L(i inf) = 0 (no direct feedthrough)."""
        return self.high_frequency_gain == 0.0

    @property
    def _retarded_closed_loop(self) -> bool:
        """``closed_loop_dde()`` exists: the loop has a state and is not neutral or ill-posed."""
        D = self.high_frequency_gain
        return self._n_states > 0 and (D == 0.0 or (self.tau == 0.0 and 1.0 + D != 0.0))

    @property
    def delay_scale(self) -> float:
        """Sum of every delay the loop contains (loop and internal), s."""
        return self.tau + float(sum(self.internal_delays))


class DelayedLoop(Loop):
    r"""Open loop L(s) = G(s) exp(-s tau) closed by negative unity feedback.

    Parameters
    ----------
    G : control.TransferFunction, control.StateSpace, (num, den) tuple or real number
        Continuous-time SISO rational part, proper (deg num <= deg den).  Coefficients in
        descending powers of s, as ``control.tf``.
    tau : float or sequence of float, default 0
        Loop delay(s) >= 0 (s); several delays in series are summed (a pure delay commutes).
    name : str, optional
        A label carried into results and reports.

    Attributes
    ----------
    G : control.TransferFunction or control.StateSpace
        The rational part as a python-control object (a tuple is converted to a transfer function).
    tau : float
        Total delay (s).
    taus : tuple of float
        The delays as given.
    poles, zeros : complex ndarray
        Of G (for a state-space G the eigenvalues of A, including any uncontrollable or
        unobservable modes, since these are closed-loop roots too).
    n_unstable_poles : int
        P, the poles with Re > 0 (poles on the imaginary axis are not counted: the Nyquist contour
        is indented around them).
    high_frequency_gain : float
        D = G(i inf) (0 for a strictly proper G).

    Raises
    ------
    TypeError
        G is not SISO or not a supported type; tau is not real.
    ValueError
        G improper, discrete-time, identically zero or with NaN/inf; tau < 0 or not finite.

    Notes
    -----
    The closed loop is x' = A x + B u, y = C x + D u, u(t) = -y(t - tau).  For a strictly proper G
    this is the retarded equation x' = A x - B C x(t - tau) (``closed_loop_dde``), whose
    characteristic function is det(sI - A) (1 + L(s)).  With D != 0 and tau > 0 the loop is of
    neutral type (y(t) = C x(t) - D y(t - tau)): its essential spectrum has Re s -> ln|D| / tau, so
    |D| > 1 is unstable for every delay and |D| = 1 is undecided (see ``margins``).  A loop is
    immutable (grids and results are cached on it): ``with_gain`` / ``with_delay`` make new ones.

    Examples
    --------
    >>> import delaystab as ds
    >>> loop = ds.DelayedLoop(([25.0], [1.0, 10.0, 10.0, 10.0]), 0.1)
    >>> round(abs(loop.frequency_response(1.0)), 6)   # 25 / |(i)^3 + 10 i^2 + 10 i + 10| = 25/9
    2.777778
    """

    def __init__(self, G, tau=0.0, *, name: str | None = None):
        import control

        self.taus = loop_delays(tau)
        self.tau = float(sum(self.taus))
        self.name = name
        if isinstance(G, Loop):
            raise TypeError("G is already a loop; use loop.with_delay(tau) to change its delay")
        if isinstance(G, (control.TransferFunction, control.StateSpace)):
            if G.ninputs != 1 or G.noutputs != 1:
                raise TypeError(f"G must be SISO (one input, one output); got {G.ninputs} inputs and "
                                f"{G.noutputs} outputs")
            if not G.isctime():
                raise ValueError(f"G must be continuous-time; got a discrete-time system (dt={G.dt})")
        self._sp_cache = None
        if isinstance(G, control.StateSpace):
            A, B, C, D = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D))
            if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
                raise ValueError("G contains NaN or inf entries")
            self.G = G
            self._ss = (A, B, C, float(D[0, 0]))
            poles = np.linalg.eigvals(A) if A.size else np.zeros(0)
            self._fac = _factored_from_ss(A, B, C, float(D[0, 0]), poles)
            self._tf = None
            f = self._fac
            self._num = f.K * np.real(np.poly(f.zeros)) if len(f.zeros) else np.array([f.K])
            self._den = np.real(np.poly(f.poles)) if len(f.poles) else np.array([1.0])
        else:
            if isinstance(G, control.TransferFunction):
                num, den = G.num[0][0], G.den[0][0]
            elif isinstance(G, tuple):
                if len(G) != 2:
                    raise TypeError("G as a tuple must be (num, den)")
                num, den = G
            elif np.ndim(G) == 0 and not isinstance(G, (str, bytes, bool, np.bool_)):
                num, den = [_checks.real(G, "G")], [1.0]
            else:
                raise TypeError("G must be a control.TransferFunction, control.StateSpace, a (num, den) "
                                f"tuple or a real number; got {type(G).__name__}")
            num, den = _coefficients(num, "G numerator"), _coefficients(den, "G denominator")
            if not np.any(den):
                raise ValueError("G denominator is identically zero")
            if not np.any(num):
                raise ValueError("G is identically zero: a loop without gain has no margins")
            if len(num) > len(den):
                raise ValueError(f"G is improper: numerator degree {len(num) - 1} > denominator degree "
                                 f"{len(den) - 1}; a physical loop needs deg num <= deg den")
            self._num, self._den = num / den[0], den / den[0]
            self.G = G if isinstance(G, control.TransferFunction) else control.tf(num, den)
            self._tf = self.G
            self._ss = _companion(self._num, self._den)
            self._fac = Factored(self._num[0], np.roots(self._num), np.roots(self._den))
        self._frozen = True

    # -- structure -------------------------------------------------------------------------------
    @property
    def poles(self) -> np.ndarray:
        """Poles of G (complex ndarray)."""
        return self._fac.poles.copy()

    @property
    def zeros(self) -> np.ndarray:
        """Zeros of G (complex ndarray)."""
        return self._fac.zeros.copy()

    @property
    def n_unstable_poles(self) -> int:
        """P: poles of G with Re > 0."""
        return int(np.sum(self._fac.poles.real > 0))

    @property
    def imaginary_axis_poles(self) -> np.ndarray:
        """Poles of G on the imaginary axis."""
        p = self._fac.poles
        return p[p.real == 0]

    @property
    def high_frequency_gain(self) -> float:
        """D = G(i inf)."""
        return self._fac.K if self._fac.relative_degree == 0 else 0.0

    @property
    def tf(self):
        """G as a ``control.TransferFunction``."""
        import control
        if self._tf is None:
            self._tf = control.tf(self.G)
        return self._tf

    def _delayed(self, tau) -> "DelayedLoop":
        return DelayedLoop(self.G, tau, name=self.name)

    def _scaled(self, k: float) -> "DelayedLoop":
        return DelayedLoop(k * self.G, self.taus, name=self.name)

    def __repr__(self) -> str:
        return (f"DelayedLoop(G of order {len(self._fac.poles)}, relative degree "
                f"{self._fac.relative_degree}, tau={self.tau:g}, P={self.n_unstable_poles})")

    def _plant(self, s):
        return self._fac(s)

    # -- closed loop -----------------------------------------------------------------------------
    def closed_loop_dde(self) -> LinearDDE:
        """The negative unity feedback loop as a ``LinearDDE``.

        x' = A x - B C x(t - tau) for a strictly proper G; for tau = 0 the ODE
        x' = (A - B C / (1 + D)) x.

        Returns
        -------
        LinearDDE

        Raises
        ------
        ValueError
            G is a static gain, the loop is ill-posed (1 + D = 0), or D != 0 with tau > 0 (a
            neutral equation, which ``LinearDDE`` (retarded) cannot represent).
        """
        A, B, C, D = self._ss
        if A.shape[0] == 0:
            raise ValueError("G is a static gain: the closed loop y(t) = -G y(t - tau) has no state "
                             "(a difference equation, not a LinearDDE)")
        return close_loop(A, (), B[:, 0], C[0], D, self.tau, name=self.name, source="DelayedLoop")

    def closed_loop_quasipolynomial(self) -> QuasiPolynomial:
        """den(s) + num(s) exp(-s tau): the closed-loop characteristic function (monic den).

        Returns
        -------
        QuasiPolynomial
        """
        return QuasiPolynomial([(0.0, self._den), (self.tau, self._num)])

    # -- Pade ------------------------------------------------------------------------------------
    def pade_delay(self, order: int):
        """``control.pade(tau, order)`` of exp(-s tau) as a ``control.TransferFunction``.

        Parameters
        ----------
        order : int
            Padé order in [1, ``delaystab._checks.MAX_PADE_ORDER``].

        Returns
        -------
        control.TransferFunction
        """
        return pade_tf(self.tau, pade_order(order))

    def pade(self, order: int):
        """The rational loop G(s) Pade_order(s) as a ``control.TransferFunction``.

        Parameters
        ----------
        order : int
            Padé order in [1, ``delaystab._checks.MAX_PADE_ORDER``].

        Returns
        -------
        control.TransferFunction
        """
        return self.tf * self.pade_delay(order)

    def to_dict(self) -> dict:
        """Plain data: coefficients, delays, poles, zeros.

        Returns
        -------
        dict
        """
        return jsonable({"type": "DelayedLoop", "num": self._num, "den": self._den, "tau": self.tau,
                         "taus": list(self.taus), "poles": self.poles, "zeros": self.zeros,
                         "n_unstable_poles": self.n_unstable_poles, "name": self.name})

    # -- the private interface -------------------------------------------------------------------
    @property
    def _n_states(self) -> int:
        return self._ss[0].shape[0]

    def _eval(self, s):
        with np.errstate(over="ignore", invalid="ignore"):
            return self._fac(s) * np.exp(-self.tau * s)

    def _value_and_derivative(self, s):
        L = self._eval(s)
        with np.errstate(invalid="ignore", over="ignore"):
            return L, L * (self._fac.log_derivative(s) - self.tau)

    def _rate_bounds(self, a, b):
        return self._fac.logmag_rate_bound(a, b), self._fac.phase_rate_bound(a, b) + self.tau

    def _disk_bound(self, m, rho):
        return self._fac.disk_derivative_bound(self.tau, m, rho)

    def _tail_frequency(self, level: float) -> float:
        if self.high_frequency_gain == 0.0:
            return self._fac.tail_frequency(level)
        sp = self._strictly_proper_part()
        return 0.0 if sp is None else sp.tail_frequency(level)

    def _strictly_proper_part(self):
        """G - G(inf) in factored form (None if G is constant)."""
        if self._sp_cache is None:
            D = self.high_frequency_gain
            rem = np.polysub(self._num, D * self._den)[1:]  # the s^n coefficient cancels
            nz = np.flatnonzero(np.abs(rem) > 1e-14 * np.max(np.abs(self._num)))
            self._sp_cache = (Factored(rem[nz[0]], np.roots(rem[nz[0]:]), self._fac.poles)
                              if nz.size else False)
        return self._sp_cache or None

    def _features(self):
        return np.concatenate([self._fac.poles, self._fac.zeros])

    def _scales(self) -> np.ndarray:
        q = self._features()
        s = list(np.abs(q[np.abs(q) > 0]))
        if self.tau > 0:
            s.append(1.0 / self.tau)
        return np.array(s) if s else np.array([1.0])

    def _resonances(self):
        q = self._features()
        q = q[(q.real != 0) & (q.imag != 0)]
        return np.abs(q.imag), np.abs(q.real)

    def _singular_points(self) -> np.ndarray:
        q = self._features()
        return np.unique(np.abs(q[q.real == 0].imag))

    def _axis_poles(self) -> np.ndarray:
        p = self._fac.poles
        return np.unique(np.abs(p[p.real == 0].imag))

    def _axis_order(self, y: float) -> int:
        f = self._fac
        return int(np.sum(f.poles == 1j * y) - np.sum(f.zeros == 1j * y))

    def _indent_scale(self, y: float) -> float:
        other = np.abs(self._features() - 1j * y)
        other = other[other > 1e-9 * max(y, 1.0)]
        cand = list(other) + ([2 * y] if y > 0 else []) + ([1.0 / self.tau] if self.tau > 0 else [])
        return min(cand) if cand else 1.0

    def _low_frequency_phase(self) -> float:
        return self._fac.low_frequency_phase()

    def _pade_system(self, order: int):
        return self.pade(order)

    def _pade_response(self, order: int, omega):
        P = self.pade_delay(order)
        w = np.asarray(omega, dtype=float)
        return self.rational_response(w) * P(1j * w)


def _coefficients(p, name) -> np.ndarray:
    """Polynomial coefficients (descending powers), leading zeros removed."""
    arr = _checks.real_vector(np.atleast_1d(p) if np.ndim(p) == 0 else p, name)
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    nz = np.flatnonzero(arr)
    return arr[nz[0]:] if nz.size else np.zeros(1)


def _balanced_pencil(A, B, C, D) -> np.ndarray:
    """[[A, B], [C, D]] under the diagonal similarity (powers of 2) that balances it.

    The similarity leaves G = C (sI - A)^-1 B + D and the pencil's eigenvalues unchanged; the
    hydraulic models' entries span 1e-11 to 1e12, and unbalanced, both the zeros and a direct
    evaluation of G beyond the fastest pole lose up to 6 digits.
    """
    L = np.block([[A, B], [C, np.array([[D]])]])
    d = balance_scaling([L])
    return L / d[:, None] * d[None, :]


def _zero_candidates(Lb, n: int) -> np.ndarray:
    """Generalised eigenvalues of the (balanced) Rosenbrock pencil Lb - s [[I, 0], [0, 0]] (SISO,
    n states), by increasing modulus, exact infinities dropped.

    The finite ones are the roots of det(sI - A) G(s), cancelled modes included.  An infinite
    eigenvalue of multiplicity k (relative degree k - 1) comes out of QZ as a finite number of
    modulus ~ |pencil| / eps^(1/k): no threshold tells it from a large zero, so
    ``_factored_from_ss`` decides how many of these are zeros.
    """
    M = np.zeros_like(Lb)
    M[:n, :n] = np.eye(n)
    alpha, beta = scipy.linalg.eigvals(Lb, M, homogeneous_eigvals=True)
    ok = beta != 0
    z = (alpha[ok] / beta[ok]).astype(complex)
    z = z[np.isfinite(z)]
    return z[np.argsort(np.abs(z), kind="stable")]


def _conjugate_closed(z) -> bool:
    if not len(z):
        return True
    tol = 1e-8 * (1.0 + np.abs(z))
    return bool(np.all(np.min(np.abs(z[:, None] - np.conj(z)[None, :]), axis=1) <= tol))


def _factored_from_ss(A, B, C, D, poles) -> Factored:
    """The factored form K prod(s - z)/prod(s - p) of C (sI - A)^-1 B + D (poles given).

    G is evaluated in the balanced coordinates.  The zeros are the m smallest candidates of
    ``_zero_candidates`` for the smallest m (closed under conjugation) whose K, fitted at three points of different modulus beyond every pole and
    chosen zero, reproduces the directly evaluated G at all three to 1e-6.  A missing zero z makes
    that K vary like (s - z) between the points (unless |z| > 1e6 times every other pole and zero,
    where it does not change G in the band), so the smallest such m keeps every true zero and
    drops the spurious ones: infinite eigenvalues perturbed by rounding (-6.9e18 for the loaded
    aileron EHS with velocity feedback, whose entries span 1e-11 to 1e12; ``control``'s QZ
    fallback keeps it as a zero).
    """
    n = A.shape[0]
    if n == 0:
        if D == 0:
            raise ValueError("G is identically zero: a loop without gain has no margins")
        return Factored(D, np.zeros(0), np.zeros(0))
    Lb = _balanced_pencil(A, B, C, D)
    Ab, Bb, Cb = Lb[:n, :n], Lb[:n, n:], Lb[n:, :n]

    def direct(s):
        return complex((Cb @ np.linalg.solve(s * np.eye(n) - Ab, Bb))[0, 0]) + D

    cand = _zero_candidates(Lb, n)
    for m in range(min(len(cand), n) + 1):
        zeros = cand[:m]
        if not _conjugate_closed(zeros):
            continue
        q = np.concatenate([poles, zeros])
        scale = 1.0 + (np.abs(q).max() if q.size else 0.0)
        pts = [1j * 3.1 * scale + 0.7 * scale, 1j * 7.3 * scale + 1.3 * scale, 5.9 * scale]
        Ks = np.array([direct(s0) * np.prod(s0 - poles) / np.prod(s0 - zeros) for s0 in pts])
        if np.all(Ks == 0):
            raise ValueError("G is identically zero: a loop without gain has no margins")
        K = np.median(Ks.real)
        if np.max(np.abs(Ks - K)) <= 1e-6 * abs(K):
            return Factored(K, zeros, poles)
    raise ValueError("could not factor the state-space G (its transmission zeros do not "
                     "reproduce the frequency response); pass a transfer function or a minimal "
                     "realisation")


def _companion(num, den):
    """Controllable canonical realisation (A, B, C, D) of num/den (den monic)."""
    n = len(den) - 1
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(num[-1])
    nump = np.concatenate([np.zeros(n + 1 - len(num)), num])
    D = float(nump[0])
    rem = nump - D * den  # degree < n
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[1:][::-1]
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = rem[1:][::-1].reshape(1, n)
    return A, B, C, D
