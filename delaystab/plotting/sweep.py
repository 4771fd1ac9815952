"""Figure of a parameter sweep: the abscissa's histogram and the two most influential parameters."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["plot_sweep", "plot_sensitivity"]

_STABLE, _UNSTABLE = "tab:blue", "tab:red"


def plot_sweep(result, *, bins: int = 60, figsize=(10.0, 4.0), max_points: int = 20000,
               rasterized=None):
    """Histogram of the spectral abscissa and a scatter of the two most influential parameters.

    Parameters
    ----------
    result : SweepResult
        Read through its attributes (``abscissa``, ``unstable``, ``failed``, ``parameters``,
        ``units``, ``influence``, ``probability_unstable``, ``confidence_interval``, ``worst``).
    bins : int
        Histogram bins.
    figsize : (float, float)
    max_points : int
        At most this many samples are drawn in the scatter (every k-th).
    rasterized : bool, optional
        Draw the scatter as an image inside vector output (default: when it has more than 5000
        points).

    Returns
    -------
    PlotResult
        ``lines``: ``"histogram"`` (stable, unstable bar containers), ``"axis"`` (the line
        Re s = 0), ``"scatter"`` (stable, unstable), ``"worst"`` (the worst sample's marker).
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=figsize)
    ax0, ax1 = axes
    ok = ~result.failed & np.isfinite(result.abscissa)
    a = result.abscissa[ok]
    uns = result.unstable[ok]
    lines = {}
    if a.size:
        edges = np.histogram_bin_edges(a, bins=bins)
        # one filled step outline per class (60 bars each would cost ~0.5 s in a report)
        h_s = ax0.hist(a[~uns], bins=edges, color=_STABLE, label="stable", histtype="stepfilled")
        h_u = ax0.hist(a[uns], bins=edges, color=_UNSTABLE, label="unstable",
                       histtype="stepfilled")
        lines["histogram"] = (h_s[2], h_u[2])
    lines["axis"] = ax0.axvline(0.0, color="k", lw=0.8)
    lo, hi = result.confidence_interval
    ax0.set_title(f"P(unstable) = {result.probability_unstable:.4g}  "
                  f"[{lo:.3g}, {hi:.3g}] (95 %)", fontsize=10)
    ax0.set_xlabel("spectral abscissa  max Re s  [1/s]")
    ax0.set_ylabel("samples")
    ax0.legend(loc="best", fontsize=8)

    ranked = list(result.influence)
    step = max(1, int(np.ceil(ok.sum() / max_points)))
    idx = np.flatnonzero(ok)[::step]
    st = ~result.unstable[idx]
    if rasterized is None:
        rasterized = idx.size > 5000
    if len(ranked) >= 2:
        xn, yn = ranked[0], ranked[1]
        X, Y = result.parameters[xn][idx], result.parameters[yn][idx]
        wy = result.worst["parameters"].get(yn) if result.worst["index"] is not None else None
    else:
        xn, yn = ranked[0], None
        X, Y = result.parameters[xn][idx], result.abscissa[idx]
        wy = result.worst["abscissa"]
    s1 = ax1.scatter(X[st], Y[st], s=4, color=_STABLE, label="stable", rasterized=rasterized)
    s2 = ax1.scatter(X[~st], Y[~st], s=4, color=_UNSTABLE, label="unstable",
                     rasterized=rasterized)
    lines["scatter"] = (s1, s2)
    if result.worst["index"] is not None:
        lines["worst"] = ax1.plot([result.worst["parameters"][xn]], [wy], marker="*", ms=12,
                                  color="k", ls="none", label="worst sample")[0]
    units = getattr(result, "units", {}) or {}
    lab = lambda k: f"{k} [{units[k]}]" if units.get(k) else k  # noqa: E731
    ax1.set_xlabel(lab(xn))
    ax1.set_ylabel(lab(yn) if yn is not None else "spectral abscissa [1/s]")
    ax1.set_title("most influential parameters (Spearman)" if yn else xn, fontsize=10)
    ax1.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return PlotResult(fig, np.array([[ax0, ax1]]), lines)


def plot_sensitivity(result, *, ax=None, figsize=(6.0, 3.5)):
    """Bar chart of the elasticities (p / tau_c) d tau_c / d p of a critical delay.

    Parameters
    ----------
    result : DelaySensitivity
        Read through ``elasticities``, ``value``, ``delay``.
    ax : matplotlib Axes, optional
    figsize : (float, float)

    Returns
    -------
    PlotResult
        ``lines["bars"]``: the bar container.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    else:
        fig = ax.figure
    items = sorted(result.elasticities.items(), key=lambda kv: -abs(kv[1]))
    names = [k for k, _ in items]
    vals = [v for _, v in items]
    bars = ax.barh(names[::-1], vals[::-1], color=["tab:red" if v < 0 else "tab:blue"
                                                   for v in vals[::-1]])
    ax.axvline(0.0, color="k", lw=0.8)
    tc = "none" if result.value is None else f"{result.value * 1e3:.4g} ms"
    ax.set_title(f"critical {result.delay} = {tc}: elasticities", fontsize=10)
    ax.set_xlabel(f"(p / {result.delay}_c) d {result.delay}_c / dp")
    fig.tight_layout()
    return PlotResult(fig, np.array([[ax]]), {"bars": bars})
