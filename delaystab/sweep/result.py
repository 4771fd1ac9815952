"""``SweepResult``: the samples of a Monte Carlo sweep and what they say about instability."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .._deps import require
from .._json import jsonable
from ._evaluate import METHODS

__all__ = ["SweepResult", "binomial_interval"]


def binomial_interval(k: int, n: int, level: float = 0.95, method: str = "clopper-pearson"):
    """Two-sided confidence interval of a binomial proportion k/n.

    Parameters
    ----------
    k, n : int
        Successes (unstable samples) and trials (valid samples), 0 <= k <= n.
    level : float
        Confidence level in (0, 1).
    method : {'clopper-pearson', 'wilson'}
        ``clopper-pearson``: the exact interval from beta quantiles (coverage >= level for every
        true p); ``wilson``: the score interval (coverage close to level on average).

    Returns
    -------
    (float, float)
        (nan, nan) when n == 0.

    Raises
    ------
    ValueError
        k outside [0, n], level outside (0, 1), or an unknown method.

    Examples
    --------
    >>> from delaystab.sweep import binomial_interval
    >>> lo, hi = binomial_interval(0, 1000)       # no unstable sample in 1000
    >>> lo, round(hi, 5)                          # 1 - 0.025 ** (1 / 1000)
    (0.0, 0.00368)
    """
    if not (0 <= k <= n):
        raise ValueError(f"k must be in [0, n], got k={k}, n={n}")
    if not (0.0 < level < 1.0):
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if n == 0:
        return (math.nan, math.nan)
    a = 1.0 - level
    if method == "clopper-pearson":
        lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
        hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
        return (lo, hi)
    if method == "wilson":
        z = float(stats.norm.ppf(1 - a / 2))
        p = k / n
        den = 1 + z * z / n
        c = (p + z * z / (2 * n)) / den
        h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
        return (0.0 if k == 0 else max(0.0, c - h), 1.0 if k == n else min(1.0, c + h))
    raise ValueError(f"method must be 'clopper-pearson' or 'wilson', got {method!r}")


@dataclass
class SweepResult:
    """Samples of a parameter sweep with their spectral abscissas and stability verdicts.

    Returned by :func:`delaystab.sweep.sweep`; the per-sample arrays are plain data, the
    verdicts (``probability_unstable``, ``confidence_interval``, ``worst``, ``influence``) are
    properties computed from them.

    Parameters
    ----------
    names : tuple of str
        The swept parameters, in the order of ``distributions``.
    parameters : dict of ndarray
        ``{name: (n,) values}``.
    abscissa : ndarray, shape (n,)
        Spectral abscissa (largest real part of a characteristic root) of each sample; NaN where
        the family refused the parameters.
    root : complex ndarray, shape (n,)
        The rightmost root (Im >= 0) of each sample.
    n_unstable : int ndarray, shape (n,)
        Number of roots with Re s > 0 (with multiplicity; -1 where refused).
    on_axis : bool ndarray, shape (n,)
        A root within rounding of the imaginary axis (neither stable nor unstable: counted as
        not stable).
    certified : bool ndarray, shape (n,)
        The sample's listing is proven complete right of a line below its rightmost root (so the
        abscissa is the rightmost root's) and its unstable count is proven (batch argument
        principle with a priori rounding bounds, or ``count_roots``/``spectrum``'s certificate).
    method : int8 ndarray, shape (n,)
        Index into ``methods`` of how each sample was decided.
    methods : tuple of str
        ``('batch', 'repaired', 'count_roots', 'spectrum', 'failed')`` (see
        :mod:`delaystab.sweep._evaluate`).
    errors : list of (int, str)
        The first messages of refused samples (sample index, message).
    distributions : dict
        ``{name: {"name", "args", "kwds"}}`` of the frozen distributions.
    box : dict
        ``{name: (lo, hi)}``: the support, or the 0.1 % / 99.9 % quantiles of unbounded ones.
    seed, sampling : int, str
    model : str or None
        The model's name (None for a plain family).
    fixed : dict
        Keyword arguments given to every family call.
    settings : dict
        Chunk size, number of chunks, executor, reference points, elapsed time.
    units : dict
        ``{name: SI unit}`` of the swept parameters (a model's units; empty for a family).
    methods : tuple of str
        Names of the method codes.

    Examples
    --------
    >>> import scipy.stats as st
    >>> import delaystab as ds
    >>> from delaystab.sweep import sweep
    >>> r = sweep(ds.models.get("ehs-primary"), {"k": st.uniform(15, 10)}, 500, seed=2)
    >>> r.count_unstable, r.confidence_interval[1] < 0.01     # k tau0 = 0.25 max: all stable
    (0, True)
    >>> sorted(r.worst)
    ['abscissa', 'certified', 'index', 'n_unstable', 'parameters', 'root']
    """

    names: tuple
    parameters: dict
    abscissa: np.ndarray
    root: np.ndarray
    n_unstable: np.ndarray
    on_axis: np.ndarray
    certified: np.ndarray
    method: np.ndarray
    errors: list = field(default_factory=list)
    distributions: dict = field(default_factory=dict)
    box: dict = field(default_factory=dict)
    seed: int = 0
    sampling: str = "random"
    model: str | None = None
    fixed: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    methods: tuple = METHODS

    # -- verdicts ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.abscissa.size)

    @property
    def failed(self) -> np.ndarray:
        """Samples the family refused (no value)."""
        return self.method == self.methods.index("failed")

    @property
    def unstable(self) -> np.ndarray:
        """Samples with a root in Re s > 0 or on the axis."""
        return ~self.failed & ((self.n_unstable > 0) | self.on_axis)

    @property
    def n_valid(self) -> int:
        """Samples with a verdict."""
        return int(np.count_nonzero(~self.failed))

    @property
    def count_unstable(self) -> int:
        """Number of unstable (or marginal) samples."""
        return int(np.count_nonzero(self.unstable))

    @property
    def uncertified(self) -> np.ndarray:
        """Valid samples whose verdict is not proven (e.g. ``spectrum`` could not certify its
        listing): their ``unstable`` is a best guess."""
        return ~self.failed & ~self.certified

    @property
    def n_uncertified(self) -> int:
        """Number of valid samples without a proven verdict."""
        return int(np.count_nonzero(self.uncertified))

    @property
    def probability_unstable(self) -> float:
        """Fraction of the valid samples that are not stable (the Monte Carlo estimate).

        Uncertified samples count with their unproven verdict here; ``probability_bounds`` and
        ``confidence_interval`` count them either way.
        """
        return self.count_unstable / self.n_valid if self.n_valid else math.nan

    @property
    def probability_bounds(self) -> tuple:
        """(lowest, highest) fraction of unstable samples over every verdict of the uncertified
        samples: equal to ``probability_unstable`` twice when every sample is certified."""
        if not self.n_valid:
            return (math.nan, math.nan)
        k = int(np.count_nonzero(self.unstable & self.certified))
        return (k / self.n_valid, (k + self.n_uncertified) / self.n_valid)

    @property
    def standard_error(self) -> float:
        """sqrt(p (1 - p) / n_valid) of the estimate (the sigma of independent sampling)."""
        p, m = self.probability_unstable, self.n_valid
        return math.sqrt(p * (1 - p) / m) if m else math.nan

    @property
    def confidence_interval(self) -> tuple:
        """95 % Clopper-Pearson (exact binomial) interval of the probability of instability.

        Uncertified samples are counted as stable for the lower end and as unstable for the upper
        end, so an unproven verdict never narrows the interval.  It assumes independent samples
        (``sampling='random'``); Latin hypercube designs have at most the variance of independent
        sampling asymptotically, so it is conservative there; for Sobol points it is a guide
        only.
        """
        return self.interval()

    def interval(self, level: float = 0.95, method: str = "clopper-pearson") -> tuple:
        """Confidence interval of the probability of instability (uncertified samples counted
        as stable for the lower end, as unstable for the upper end).

        Parameters
        ----------
        level : float
            Confidence level in (0, 1).
        method : {'clopper-pearson', 'wilson'}

        Returns
        -------
        (float, float)
        """
        u = self.n_uncertified
        if u == 0:
            return binomial_interval(self.count_unstable, self.n_valid, level, method)
        k = int(np.count_nonzero(self.unstable & self.certified))
        return (binomial_interval(k, self.n_valid, level, method)[0],
                binomial_interval(k + u, self.n_valid, level, method)[1])

    @property
    def worst(self) -> dict:
        """The sample with the largest abscissa: index, parameters, abscissa, root, certified."""
        ok = np.flatnonzero(~self.failed & np.isfinite(self.abscissa))
        if ok.size == 0:
            return {"index": None, "parameters": {}, "abscissa": math.nan, "root": math.nan,
                    "n_unstable": None, "certified": False}
        i = int(ok[np.argmax(self.abscissa[ok])])
        return {"index": i, "parameters": {k: float(v[i]) for k, v in self.parameters.items()},
                "abscissa": float(self.abscissa[i]), "root": complex(self.root[i]),
                "n_unstable": int(self.n_unstable[i]), "certified": bool(self.certified[i])}

    def worst_samples(self, k: int = 3) -> list:
        """Indices of the k samples with the largest abscissas, largest first.

        Parameters
        ----------
        k : int

        Returns
        -------
        list of int
        """
        ok = np.flatnonzero(~self.failed & np.isfinite(self.abscissa))
        order = ok[np.argsort(-self.abscissa[ok], kind="stable")]
        return [int(i) for i in order[:k]]

    @property
    def influence(self) -> dict:
        """Spearman rank correlation of each parameter with the abscissa (valid samples), largest
        magnitude first: which tolerances move the stability margin."""
        ok = ~self.failed & np.isfinite(self.abscissa)
        out = {}
        for k in self.names:
            x, y = self.parameters[k][ok], self.abscissa[ok]
            if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
                out[k] = 0.0
            else:
                out[k] = float(stats.spearmanr(x, y).statistic)
        return dict(sorted(out.items(), key=lambda kv: -abs(kv[1])))

    @property
    def method_counts(self) -> dict:
        """``{method: number of samples}``."""
        return {m: int(np.count_nonzero(self.method == i)) for i, m in enumerate(self.methods)}

    # -- output --------------------------------------------------------------------------------
    def summary(self) -> dict:
        """The headline numbers (no per-sample arrays)."""
        lo, hi = self.confidence_interval
        return {"model": self.model, "n": self.n, "n_valid": self.n_valid,
                "n_failed": int(np.count_nonzero(self.failed)),
                "n_unstable_samples": self.count_unstable,
                "probability_unstable": self.probability_unstable,
                "standard_error": self.standard_error,
                "confidence_interval": [lo, hi], "interval_method": "clopper-pearson",
                "confidence_level": 0.95,
                "n_certified": int(np.count_nonzero(self.certified)),
                "n_uncertified": self.n_uncertified,
                "probability_bounds": list(self.probability_bounds),
                "methods": self.method_counts, "worst": self.worst, "influence": self.influence,
                "distributions": self.distributions, "box": self.box, "seed": self.seed,
                "sampling": self.sampling, "fixed": self.fixed, "settings": self.settings,
                "units": self.units,
                "errors": self.errors}

    def to_dict(self, samples: bool = True) -> dict:
        """JSON-ready dict: ``summary()`` plus, with ``samples``, every sample.

        Parameters
        ----------
        samples : bool
            Include the per-sample arrays (parameters, abscissa, root, n_unstable, on_axis,
            certified, method names).

        Returns
        -------
        dict
        """
        d = self.summary()
        if samples:
            d["samples"] = {"parameters": self.parameters, "abscissa": self.abscissa,
                            "root": self.root, "n_unstable": self.n_unstable,
                            "on_axis": self.on_axis, "certified": self.certified,
                            "method": [self.methods[i] for i in self.method]}
        return jsonable(d)

    def to_dataframe(self):
        """The samples as a ``pandas.DataFrame`` (one row per sample).

        Returns
        -------
        pandas.DataFrame
            Columns: the parameters, ``abscissa``, ``root_real``, ``root_imag``, ``n_unstable``,
            ``on_axis``, ``unstable``, ``certified``, ``method``.

        Raises
        ------
        ImportError
            pandas is not installed.
        """
        pd = require("pandas", "pandas", "SweepResult.to_dataframe")
        cols = {k: self.parameters[k] for k in self.names}
        cols.update(abscissa=self.abscissa, root_real=self.root.real, root_imag=self.root.imag,
                    n_unstable=self.n_unstable, on_axis=self.on_axis, unstable=self.unstable,
                    certified=self.certified,
                    method=pd.Categorical.from_codes(self.method.astype(int), self.methods))
        return pd.DataFrame(cols)

    def plot(self, **kwargs):
        """Histogram of the abscissa and a scatter of the two most influential parameters.

        Parameters
        ----------
        **kwargs
            Passed to :func:`delaystab.plotting.sweep.plot_sweep` (``bins``, ``figsize``,
            ``max_points``, ``rasterized``).

        Returns
        -------
        PlotResult
        """
        from ..plotting.sweep import plot_sweep
        return plot_sweep(self, **kwargs)

    def __repr__(self) -> str:
        lo, hi = self.confidence_interval
        return (f"<SweepResult {self.model or 'family'}: n={self.n}, P(unstable)="
                f"{self.probability_unstable:.4g} [{lo:.4g}, {hi:.4g}] (95 % Clopper-Pearson), "
                f"certified {int(np.count_nonzero(self.certified))}/{self.n}>")
