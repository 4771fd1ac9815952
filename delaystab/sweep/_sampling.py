"""Parameter distributions, the sampling plan and its chunks.

The unit-cube design is mapped to the parameters by each distribution's inverse CDF
(``dist.ppf``), for every sampling scheme:

``random``
    Independent uniforms; chunk c draws its own from the c-th child of
    ``numpy.random.SeedSequence(seed).spawn(n_chunks)``, so a chunk's samples depend only on
    (seed, chunk index, chunk size), never on which worker runs it or in which order.
``lhs``
    ``scipy.stats.qmc.LatinHypercube`` over all n points (one stratification of every marginal
    into n cells), generated once from ``seed`` and cut into chunks.
``sobol``
    Scrambled ``scipy.stats.qmc.Sobol`` points 0..n-1 (scipy warns unless n is a power of 2: the
    balance properties need it).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.stats import qmc

from .. import _checks

__all__ = ["SAMPLING", "check_distributions", "describe", "box", "reference_points", "Plan"]

SAMPLING = ("random", "lhs", "sobol")
MAX_SAMPLES = 100_000_000
MAX_QMC_SAMPLES = 10_000_000     # LHS/Sobol designs are generated whole (n x d floats)
MAX_SWEEP_BYTES = 2_000_000_000  # the per-sample arrays of a result, held in the parent


def sample_bytes(d: int) -> int:
    """Bytes per sample of a result with d parameters: d values, abscissa, root (complex),
    n_unstable, on_axis, certified, method."""
    return 8 * d + 8 + 16 + 8 + 3
BOX_TAIL = 1e-3                  # unbounded marginals: the box is their [0.001, 0.999] quantiles


def check_distributions(distributions) -> dict:
    """``{name: frozen univariate scipy.stats distribution}``, checked.

    Raises
    ------
    TypeError
        Not a mapping, a name that is not a string, or a value without ``ppf``/``cdf`` (a frozen
        univariate ``scipy.stats`` distribution such as ``scipy.stats.uniform(0.06, 0.04)``).
    ValueError
        Empty, or a distribution whose median is not finite.
    """
    if not isinstance(distributions, Mapping):
        raise TypeError(f"distributions must be a mapping {{parameter name: frozen scipy.stats "
                        f"distribution}}, got {type(distributions).__name__}")
    if not distributions:
        raise ValueError("distributions must name at least one parameter")
    out = {}
    for name, dist in distributions.items():
        if not isinstance(name, str) or not name:
            raise TypeError(f"distributions keys must be parameter names (str), got {name!r}")
        if not (callable(getattr(dist, "ppf", None)) and callable(getattr(dist, "cdf", None))
                and hasattr(dist, "dist")):
            raise TypeError(f"distributions[{name!r}] must be a frozen univariate scipy.stats "
                            f"distribution (e.g. scipy.stats.uniform(0.06, 0.04)), got {dist!r}")
        med = np.asarray(dist.ppf(0.5), dtype=float)
        if med.shape != () or not math.isfinite(float(med)):
            raise ValueError(f"distributions[{name!r}] must be univariate with a finite median, "
                             f"got median {med!r}")
        out[name] = dist
    return out


def describe(dist) -> dict:
    """The name and arguments of a frozen distribution (fingerprints, JSON, reports)."""
    return {"name": str(getattr(dist.dist, "name", type(dist.dist).__name__)),
            "args": [float(a) for a in getattr(dist, "args", ())],
            "kwds": {str(k): float(v) for k, v in sorted(getattr(dist, "kwds", {}).items())}}


def box(dists: dict):
    """(lo, hi) per parameter: the support where finite, else the [0.001, 0.999] quantiles."""
    lo, hi = [], []
    for d in dists.values():
        a, b = (float(v) for v in d.support())
        lo.append(a if math.isfinite(a) else float(d.ppf(BOX_TAIL)))
        hi.append(b if math.isfinite(b) else float(d.ppf(1.0 - BOX_TAIL)))
    return np.array(lo), np.array(hi)


def reference_points(dists: dict) -> np.ndarray:
    """The medians, then the box corners (d <= 3) or the lowest and the highest corner (d > 3),
    inset to the 5 % / 95 % quantiles: the seeds of Newton come from the spectra at these points
    (a point whose seeds miss a root is repaired from all of them and from its verified
    neighbours)."""
    d = len(dists)
    med = np.array([float(v.ppf(0.5)) for v in dists.values()])
    q_lo = np.array([float(v.ppf(0.05)) for v in dists.values()])
    q_hi = np.array([float(v.ppf(0.95)) for v in dists.values()])
    pts = [med]
    if d <= 3:
        for corner in np.ndindex(*(2,) * d):
            pts.append(np.where(np.array(corner) == 1, q_hi, q_lo))
    else:
        pts += [q_lo, q_hi]
    return np.array(pts)


class Plan:
    """Chunks of a sweep: which samples, with which unit-cube points.

    Parameters
    ----------
    n : int
        Number of samples.
    d : int
        Number of parameters.
    seed : int
    sampling : {'random', 'lhs', 'sobol'}
    chunk_size : int
    """

    def __init__(self, n, d, seed, sampling, chunk_size):
        self.n, self.d, self.seed = n, d, seed
        self.sampling, self.chunk_size = sampling, chunk_size
        self.n_chunks = -(-n // chunk_size)
        self._children = None
        self._design = None

    def bounds(self, c):
        """(start, stop) sample indices of chunk c."""
        a = c * self.chunk_size
        return a, min(self.n, a + self.chunk_size)

    def unit(self, c) -> np.ndarray:
        """The (m, d) unit-cube points of chunk c."""
        a, b = self.bounds(c)
        if self.sampling == "random":
            if self._children is None:
                self._children = np.random.SeedSequence(self.seed).spawn(self.n_chunks)
            return np.random.default_rng(self._children[c]).random((b - a, self.d))
        if self._design is None:
            rng = np.random.default_rng(self.seed)
            eng = (qmc.LatinHypercube(self.d, seed=rng) if self.sampling == "lhs"
                   else qmc.Sobol(self.d, scramble=True, seed=rng))
            self._design = eng.random(self.n)
        return self._design[a:b]

    def values(self, c, dists: dict) -> np.ndarray:
        """The (m, d) parameter values of chunk c (inverse CDFs of the unit points)."""
        u = self.unit(c)
        cols = [np.asarray(dist.ppf(u[:, j]), dtype=float) for j, dist in enumerate(dists.values())]
        return np.column_stack(cols) if cols else np.zeros((len(u), 0))


def check_plan(n, seed, sampling, chunk_size, d=1):
    """Checked (n, seed, sampling, chunk_size) for d parameters."""
    n = _checks.integer(n, "n", lo=1, hi=MAX_SAMPLES)
    if n * sample_bytes(d) > MAX_SWEEP_BYTES:
        raise ValueError(f"n must be <= {MAX_SWEEP_BYTES // sample_bytes(d)} for {d} "
                         f"parameter(s) (the result holds {sample_bytes(d)} bytes per sample, "
                         f"at most {MAX_SWEEP_BYTES / 1e9:g} GB), got {n}; run several sweeps "
                         "with different seeds")
    seed = _checks.integer(seed, "seed", lo=0)
    sampling = _checks.choice(sampling, "sampling", SAMPLING)
    chunk_size = _checks.integer(chunk_size, "chunk_size", lo=1, hi=1_000_000)
    if sampling != "random" and n > MAX_QMC_SAMPLES:
        raise ValueError(f"n must be <= {MAX_QMC_SAMPLES} with sampling={sampling!r} (the design "
                         f"is generated whole), got {n}; use sampling='random' for more")
    return n, seed, sampling, chunk_size
