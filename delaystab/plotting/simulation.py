"""Figures of time simulations (imports only numpy and matplotlib).

Takes results by their attributes: a ``SimulationResult`` (``t``, ``x``, ``state_names``,
``breaking_points``, ``events``, ``limits``) and the comparison objects of ``delaystab.validate``.
Every function returns a ``PlotResult``.
"""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["plot_simulation", "plot_growth_fit", "plot_small_signal", "plot_validation", "plot_step_metrics"]


def _pyplot():
    import matplotlib.pyplot as plt
    return plt


def _one_panel(ax):
    """(figure, axes): a new 7 x 3.5 in figure, or the figure of the axes given."""
    if ax is None:
        return _pyplot().subplots(figsize=(7, 3.5))
    return ax.figure, ax


def _index(result, s):
    if isinstance(s, (int, np.integer)):
        return int(s)
    return list(result.state_names).index(s)


def _label(name, unit):
    return name + (f" [{unit}]" if unit else "")


def _mark_limits(a, result, i, factor):
    """Dashed line at each bound state i reached, a shaded span where it was there, a dot at first contact."""
    drawn = []
    for h in getattr(result, "limits", ()) or ():
        if h["index"] != i:
            continue
        colour = "tab:red" if h["exceeded"] else "tab:orange"
        b = h["bound"] * factor
        word = "beyond" if h["exceeded"] else "at"
        line = a.axhline(b, color=colour, ls="--", lw=0.9,
                         label=f"{word} {h['side']} bound" + (f" ({h['name']})" if h.get("name") else ""))
        y = result.x[i] * factor
        at = (y >= b - 1e-6 * abs(b)) if h["side"] == "upper" else (y <= b + 1e-6 * abs(b))
        a.fill_between(result.t, 0, 1, where=at, color=colour, alpha=0.12, transform=a.get_xaxis_transform(),
                       linewidth=0)
        a.plot([h["t_first"]], [b], "o", color=colour, ms=4)
        drawn.append(line)
    return drawn


def plot_simulation(result, states=None, ax=None, *, units=None, scale=None, t_unit="s",
                    mark_breaking_points=False, mark_events=True, mark_limits=True, title=None, **line_kw):
    """Plot simulated trajectories, one panel per state (or all on ``ax`` when given).

    Parameters
    ----------
    result : SimulationResult
    states : sequence of names or indices, optional
        Default: every state.
    ax : matplotlib Axes, optional
        Draw every selected state on this one axes instead of stacked panels.
    units : dict or sequence, optional
        Axis label units per state (after ``scale``).
    scale : dict or sequence, optional
        Factors applied per state before plotting (e.g. 1e-6 for Pa -> MPa).
    t_unit : str
        Unit of the time axis label.
    mark_breaking_points, mark_events : bool
        Draw thin vertical lines at the breaking points / located switching events.
    mark_limits : bool
        Mark every declared bound a state reached (``result.limits``): a dashed line at the
        bound, the time spent there shaded, the first contact dotted (red when exceeded).
    title : str, optional
        Default: the system name, with the failure time of a failed run.
    **line_kw
        Passed to ``Axes.plot`` for the trajectories.

    Returns
    -------
    PlotResult
        ``lines``: "states" (list of Line2D), "limits" (the bound lines drawn).
    """
    plt = _pyplot()
    idx = list(range(result.x.shape[0])) if states is None else [_index(result, s) for s in states]

    def per(d, i, default):
        if d is None:
            return default
        if isinstance(d, dict):
            return d.get(result.state_names[i], d.get(i, default))
        return d[idx.index(i)]

    if ax is None:
        fig, axes = plt.subplots(len(idx), 1, sharex=True, figsize=(7, 1.6 + 1.5 * len(idx)), squeeze=False)
        panels = list(axes[:, 0])
    else:
        fig = ax.figure
        axes = np.array([[ax]])
        panels = [ax] * len(idx)
    lines, limit_lines = [], []
    for a, i in zip(panels, idx):
        f = per(scale, i, 1.0)
        lines += a.plot(result.t, result.x[i] * f, label=result.state_names[i], **line_kw)
        if ax is None:
            a.set_ylabel(_label(result.state_names[i], per(units, i, None)))
        a.grid(True, alpha=0.3)
        if mark_breaking_points:
            for tb in np.asarray(result.breaking_points):
                a.axvline(tb, color="0.7", lw=0.5, ls=":")
        if mark_events and len(result.events) <= 200:
            for e in result.events:
                a.axvline(e["t"], color="tab:red", lw=0.4, alpha=0.4)
        if mark_limits:
            new = _mark_limits(a, result, i, f)
            limit_lines += new
            if new and ax is None:
                a.legend(loc="best", fontsize="small")
    if ax is not None:
        ax.legend(loc="best")
    panels[-1].set_xlabel(f"t [{t_unit}]")
    if title is None:
        title = result.system_name or ""
        if not result.success:
            title += f" (failed at t = {result.t_reached:.4g} {t_unit})"
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return PlotResult(fig, axes, {"states": lines, "limits": limit_lines})


def plot_growth_fit(comparison, ax=None):
    """Simulated response with the fitted envelope exp(rate t) and the spectral prediction.

    Parameters
    ----------
    comparison : validate.SpectrumComparison
        Uses ``.simulation``, ``.fit``, ``.predicted_abscissa``.
    ax : matplotlib Axes, optional

    Returns
    -------
    PlotResult
    """
    fig, ax = _one_panel(ax)
    res = comparison.simulation
    fit = comparison.fit
    i = fit.state_index
    y = np.abs(res.sol(res.t)[i])
    resp, = ax.semilogy(res.t, np.maximum(y, 1e-300), color="0.5", lw=0.8, label=f"|{res.state_names[i]}(t)|")
    t0, t1 = fit.t_window
    tt = np.linspace(t0, t1, 200)
    fitted, = ax.semilogy(tt, fit.amplitude * np.exp(fit.rate * (tt - t1)), "C0", lw=2,
                          label=f"fitted rate {fit.rate:.4g} 1/s")
    pred, = ax.semilogy(tt, fit.amplitude * np.exp(comparison.predicted_abscissa * (tt - t1)), "C3--", lw=1.5,
                        label=f"spectral abscissa {comparison.predicted_abscissa:.4g} 1/s")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"|{res.state_names[i]}|")
    ax.legend(loc="best")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return PlotResult(fig, np.array([[ax]]), {"response": resp, "fit": fitted, "prediction": pred})


def plot_small_signal(comparison, states=None):
    """Nonlinear deviation from the reference trajectory against the linearised response.

    Parameters
    ----------
    comparison : validate.SmallSignalComparison
    states : sequence of names or indices, optional
        Default: every state.

    Returns
    -------
    PlotResult
    """
    plt = _pyplot()
    nl = comparison.nonlinear
    idx = list(range(nl.x.shape[0])) if states is None else [_index(nl, s) for s in states]
    units = getattr(comparison, "units", None) or {}
    fig, axes = plt.subplots(len(idx), 1, sharex=True, figsize=(7, 1.6 + 1.5 * len(idx)), squeeze=False)
    for a, i in zip(axes[:, 0], idx):
        a.plot(comparison.t, comparison.nonlinear_deviation[i], label="nonlinear − reference trajectory")
        a.plot(comparison.t, comparison.linear_response[i], "--", label="linearised")
        a.set_ylabel(_label("Δ" + nl.state_names[i], units.get(nl.state_names[i])))
        a.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return PlotResult(fig, axes)


def plot_validation(validation):
    """A model's validation: its free response against the predicted modes, the roots, and the
    nonlinear-against-linear difference at the two steps.

    Parameters
    ----------
    validation : validate.ModelValidation
        Uses ``.spectrum_check`` (``t``, ``response``, ``fitted``, ``residual``, ``roots``,
        ``refined``, ``channel_name``), ``.small_signal`` (``steps``, ``max_relative_error``),
        ``.model`` and ``.verdict``.

    Returns
    -------
    PlotResult
        One row of panels: the response on a log scale with its fit by the predicted modes and the
        difference; the predicted and refined roots in the complex plane; the small-signal
        difference against the step (when there is one).
    """
    plt = _pyplot()
    chk, ss = validation.spectrum_check, validation.small_signal
    if ss is not None and not len(ss.steps):
        ss = None   # nothing compared (the operating point drifts, or the input moves nothing)
    ncol = 2 + (ss is not None)
    fig, axes = plt.subplots(1, ncol, figsize=(4.2 * ncol, 3.6), squeeze=False)
    lines = {}
    a, b = axes[0, 0], axes[0, 1]
    if chk is not None and chk.t is not None:
        lines["response"], = a.semilogy(chk.t, np.maximum(np.abs(chk.response), 1e-300), color="0.4", lw=1.0,
                                        label=f"|{chk.channel_name}| simulated (scaled)")
        lines["fit"], = a.semilogy(chk.t, np.maximum(np.abs(chk.fitted), 1e-300), "C0--", lw=1.2,
                                   label="predicted modes, least squares")
        lines["residual"], = a.semilogy(chk.t, np.maximum(np.abs(chk.response - chk.fitted), 1e-300), "C3",
                                        lw=0.8, label=f"difference (relative {chk.residual:.1e})")
        pr, rf = np.asarray(chk.roots), np.asarray(chk.refined)
        lines["roots"], = b.plot(pr.real, pr.imag, "kx", label="predicted (spectrum)")
        if rf.size:
            lines["refined"], = b.plot(rf.real, rf.imag, "o", mfc="none", color="C0", ms=9,
                                       label="found in the response")
        b.axvline(0.0, color="0.6", lw=0.8)
    a.set_xlabel("t [s]")
    a.set_ylabel("free response [scaled to 1]")
    a.grid(True, which="both", alpha=0.3)
    a.legend(loc="best", fontsize="small")
    b.set_xlabel("Re λ [1/s]")
    b.set_ylabel("Im λ [rad/s]")
    b.grid(True, alpha=0.3)
    b.legend(loc="best", fontsize="small")
    if ss is not None:
        c = axes[0, 2]
        st, er = np.asarray(ss.steps, dtype=float), np.asarray(ss.max_relative_error, dtype=float)
        lines["small_signal"], = c.loglog(st, np.maximum(er, 1e-300), "o-", color="C2",
                                          label="max relative difference")
        c.loglog(st, er[0] * st / st[0], ":", color="0.5", label="∝ step (second-order difference)")
        c.set_xlabel("reference step [model input units]")
        c.set_ylabel("nonlinear − linear, relative")
        c.grid(True, which="both", alpha=0.3)
        c.legend(loc="best", fontsize="small")
    fig.suptitle(f"{validation.model}: {validation.verdict}")
    fig.tight_layout()
    return PlotResult(fig, axes, lines)


def plot_step_metrics(metrics, ax=None, *, unit=None):
    """A step response with its rise time, settling band, overshoot and final value marked.

    Parameters
    ----------
    metrics : validate.StepMetrics
        Uses ``.t``, ``.y`` (the response), ``.final_value``, ``.initial_value``, ``.rise_time``,
        ``.rise_start``, ``.settling_time``, ``.settling_band``, ``.overshoot``, ``.output``.
    ax : matplotlib Axes, optional
    unit : str, optional
        Unit of the output.

    Returns
    -------
    PlotResult
    """
    fig, ax = _one_panel(ax)
    m = metrics
    resp, = ax.plot(m.t, m.y, "C0", lw=1.5, label=m.output)
    lines = {"response": resp}
    move = m.final_value - m.initial_value
    lines["final"] = ax.axhline(m.final_value, color="0.3", ls="--", lw=0.9, label="final value")
    if m.reference is not None:
        lines["reference"] = ax.axhline(m.reference, color="C2", ls=":", lw=1.2, label="reference")
    band = m.settling_band * abs(move)
    ax.axhspan(m.final_value - band, m.final_value + band, color="0.5", alpha=0.15,
               label=f"±{100 * m.settling_band:g} % band")
    if m.settling_time is not None:
        lines["settling"] = ax.axvline(m.settling_time, color="C1", lw=0.9,
                                       label=f"settling {m.settling_time:.4g} s")
    if m.rise_time is not None:
        lo, hi = m.rise_levels
        ax.axvspan(m.rise_start, m.rise_start + m.rise_time, color="C0", alpha=0.1,
                   label=f"rise {100 * lo:g}–{100 * hi:g} %: {m.rise_time:.4g} s")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(_label(m.output, unit))
    title = f"overshoot {100 * m.overshoot:.3g} %, steady-state error {m.steady_state_error:.3g}"
    if not getattr(m, "settled", True):
        title += " (not settled by the end of the run)"
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    return PlotResult(fig, np.array([[ax]]), lines)
