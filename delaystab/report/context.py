"""The report's context: the model and every analysis of it, computed once through the public API.

Sections read analyses as attributes (``ctx.spectrum``, ``ctx.margins``, ...); the first read
computes and caches the result, or the error: an analysis that fails raises the same error on
every read, so each section that needs it is reported as failed with that error, and the summary
and the conclusion (which use :meth:`Context.optional`) say what is missing.  Nothing here
computes an analysis itself: it calls delaystab's public functions with the report's settings.
"""
from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["Context", "NotApplicable", "ANALYSIS_ERRORS", "RESOLUTIONS", "STEP_ROD"]

# what "low" and "full" mean for every analysis (low: drafts and tests)
RESOLUTIONS = {
    "low": {"chart": (16, 12), "n_roots": 12, "pade": (1, 2, 3, 5, 8), "sim_samples": 201,
            "sim_t_max": 0.3},
    "full": {"chart": (72, 54), "n_roots": 12, "pade": (1, 2, 3, 5, 8), "sim_samples": 501,
             "sim_t_max": 1.0},
}


STEP_ROD = 1e-3  # m: the step response moves the rod by 1 mm


class NotApplicable(Exception):
    """The analysis does not apply to this model (e.g. margins of a model that is not a loop)."""


# what an analysis raises when it fails on a model: bad or hard input (ValueError, TypeError,
# LinAlgError), numerical trouble (ArithmeticError), a solver or chart that gave up (RuntimeError:
# SimulationError, ChartError, RecursionError), memory.  Anything else is a bug and propagates.
ANALYSIS_ERRORS = (ValueError, TypeError, ArithmeticError, RuntimeError, MemoryError)


class Context:
    """A model and its analyses for one report.

    Attributes
    ----------
    model : delaystab.models.Model
    name : str
        The model's name.
    resolution : str
        "low" or "full"; ``res`` holds what it means (chart grid, roots listed, Padé orders).
    overrides : dict
        Parameters changed from the model's defaults (SI).
    jobs : int or None
        Worker processes for the chart.
    timings : dict
        Seconds per analysis and per section.
    statuses : dict
        Section id -> status, filled in by the builder as sections are built.
    attachments : dict
        Extra files written beside the report (``"chart.svg"``, ``"chart.png"``).
    notes : list of str
        The warnings the model and the analyses issued (each once), for the deferred sections.
    """

    def __init__(self, model, resolution: str = "full", overrides=None, jobs=None):
        self.model = model
        self.name = str(model.name)
        self.resolution = resolution
        self.res = RESOLUTIONS[resolution]
        self.overrides = dict(overrides or {})
        self.jobs = jobs
        self.timings: dict = {}
        self.statuses: dict = {}
        self.attachments: dict = {}
        self.notes: list = []        # the model's warnings during the analyses (one each)
        self._cache: dict = {}

    # -- caching -------------------------------------------------------------------------------
    def _get(self, key: str, compute):
        if key not in self._cache:
            t0 = time.perf_counter()
            try:
                self._cache[key] = (True, compute())
            except (NotApplicable, *ANALYSIS_ERRORS) as exc:
                self._cache[key] = (False, exc)
            self.timings[key] = time.perf_counter() - t0
        ok, value = self._cache[key]
        if not ok:
            raise value
        return value

    def optional(self, key: str):
        """The analysis ``key`` (an attribute name), or None if it failed or does not apply."""
        try:
            return getattr(self, key)
        except (NotApplicable, *ANALYSIS_ERRORS):
            return None

    def error(self, key: str):
        """The error of the analysis ``key`` if it was computed and failed, else None."""
        ok, value = self._cache.get(key, (True, None))
        return None if ok else value

    # -- analyses ------------------------------------------------------------------------------
    @property
    def params(self) -> dict:
        """The model's parameters (SI) after the overrides."""
        return dict(self.model.parameters)

    @property
    def dde(self):
        """The linearised delayed loop at the operating point (``model.linear_dde()``)."""
        return self._get("dde", self.model.linear_dde)

    @property
    def spectrum(self):
        """``delaystab.spectrum`` of :attr:`dde` with the report's number of roots."""
        from ..spectrum import spectrum
        return self._get("spectrum", lambda: spectrum(self.dde, n_roots=self.res["n_roots"]))

    @property
    def labels(self) -> list:
        """What each root of :attr:`spectrum` is (``model.mode_labels``: "position loop", ...)."""
        return self._get("labels", lambda: list(self.model.mode_labels(self.spectrum.roots)))

    @property
    def position_root(self) -> complex:
        """The dominant root of the position loop (``model.position_root()``)."""
        return self._get("position_root", lambda: complex(self.model.position_root()))

    @property
    def assumptions(self) -> list:
        """Sentences stating what the numbers assume (``model.assumptions()``)."""
        return self._get("assumptions", lambda: list(self.model.assumptions()))

    @property
    def delay_name(self) -> str:
        """This model's own delay parameter (``model.delay_parameter``, e.g. "tau0")."""
        return self.model.delay_parameter or "tau0"

    @property
    def critical(self):
        """The stable window of this model's own delay around its nominal value at the nominal
        gain (:func:`delaystab.report.delaywindow.delay_window`): ``.value`` the delay at which
        the model loses stability, ``.lower`` a lower end above 0 (a smaller delay destabilises),
        ``.intervals``, ``.mode`` of the crossing root, ``.certified``."""
        from .delaywindow import delay_window
        return self._get("critical", lambda: delay_window(self.model, self.delay_name))

    @property
    def branches(self) -> dict:
        """Per valve branch (+1: x5 >= 0, eq. (19); -1: x5 < 0, eq. (20)) of a hydraulic model:
        its position root, abscissa, stability and critical delay, each at its own operating
        point."""
        return self._get("branches", lambda: _branches(self))

    @property
    def loop(self):
        """The open loop broken at the controller (``model.loop()``)."""
        def compute():
            try:
                return self.model.loop()
            except NotImplementedError as exc:
                raise NotApplicable(str(exc)) from None
        return self._get("loop", compute)

    @property
    def margins(self):
        """Exact margins of :attr:`loop` (``delaystab.frequency.margins``)."""
        from ..frequency import margins
        return self._get("margins", lambda: margins(self.loop))

    @property
    def pade(self):
        """Padé margins of :attr:`loop` at the report's orders."""
        from ..frequency import pade_margins
        return self._get("pade", lambda: pade_margins(self.loop, orders=self.res["pade"]))

    @property
    def bandwidth(self) -> float:
        """Closed-loop -3 dB bandwidth of :attr:`loop` (rad/s; nan for an unstable loop)."""
        from ..frequency import closed_loop_bandwidth
        return self._get("bandwidth", lambda: closed_loop_bandwidth(self.loop))

    @property
    def peak_sensitivity(self) -> tuple:
        """(Ms, omega) of :attr:`loop` (``frequency.peak_sensitivity``)."""
        from ..frequency import peak_sensitivity
        return self._get("peak_sensitivity", lambda: peak_sensitivity(self.loop))

    @property
    def nyquist(self):
        """The exact-delay Nyquist analysis of :attr:`loop`."""
        from ..frequency import nyquist
        return self._get("nyquist", lambda: nyquist(self.loop))

    @property
    def bode(self):
        """Bode data of :attr:`loop` with the report's Padé orders."""
        from ..frequency import bode
        return self._get("bode", lambda: bode(self.loop, orders=self.res["pade"]))

    @property
    def chart_window(self):
        """``(x, y, operating point)`` of the stability chart (see :func:`chart_window`)."""
        return self._get("chart_window", lambda: chart_window(self))

    @property
    def chart(self):
        """The stability chart over :attr:`chart_window`."""
        from ..charts import stability_chart

        def compute():
            x, y, _ = self.chart_window
            kw = {"jobs": self.jobs} if self.jobs else {}
            if self.chart_position_loop:
                kw["fixed"] = {"form": "reduced"}
            return stability_chart(self.model, x=x, y=y, progress=False, **kw)
        return self._get("chart", compute)

    @property
    def chart_position_loop(self) -> bool:
        """The chart shows the position loop alone: the hydraulic models' decoupled mean-pressure
        (leakage) mode, which caps the abscissa of the full model at its own constant rate, is
        removed exactly (``linear_dde(form="reduced")``); the crossing curves are the same."""
        from ..models import HydraulicModel
        return isinstance(self.model, HydraulicModel)

    @property
    def validation(self):
        """The simulation check of the model (``validate.check_model``): ``.verdict`` in
        "confirmed" / "not confirmed" / "failed", ``.reason``, ``.plot()``."""
        from ..validate import check_model
        return self._get("validation", lambda: check_model(self.model))

    @property
    def step(self):
        """The nonlinear model's response to a 1 mm rod step and its figures: (SimulationResult,
        ``validate.step_metrics`` of x1 against the commanded 1 mm)."""
        from ..simulate import simulate
        from ..validate import step_metrics

        def compute():
            try:
                self.model.reference_input()
            except NotImplementedError as exc:
                raise NotApplicable(f"the model has no reference input ({exc})") from None
            v0 = (self.dde.meta or {}).get("v0")
            if v0:
                raise NotApplicable(f"the operating point is steady sliding at v0 = {v0:g} m/s (a "
                                    "ramp), so the rod never settles: rise and settling figures are "
                                    "not defined (the small-signal check subtracts the sliding "
                                    "trajectory)")
            res = simulate(self.model, self.step_t_end, input=self.small_step, rtol=1e-8,
                           method="LSODA")
            # the paper's models command x1 = r/kT (EHS) or x1 = r (MHS); a model file does not
            # say what its first state should reach, so no steady-state error for it
            ref = STEP_ROD if self.paper_model else None
            return res, step_metrics(res, output=0, reference=ref)
        return self._get("step", compute)

    @property
    def paper_model(self) -> bool:
        """One of the paper's built-in models (x1 the rod position, commanded x1 = r/kT)."""
        from ..models import HydraulicModel, PrimaryModel
        return isinstance(self.model, (HydraulicModel, PrimaryModel))

    @property
    def step_t_end(self) -> float:
        """Length of the step run: 12 time constants of the position loop, within [0.1, 6] s
        (a lightly damped loaded surface, Re = -1.25 1/s, settles to 2 % in about 1.7 s)."""
        pos = self.optional("position_root")
        tc = 1.0 / abs(pos.real) if pos is not None and pos.real < 0 else 0.1
        return float(min(max(12.0 * tc, 0.1), 6.0))

    @property
    def small_step(self) -> float:
        """The reference that moves the rod by STEP_ROD (1 mm) at steady state (x = kT x1); a
        model file: STEP_ROD in its input unit."""
        return STEP_ROD * float(self.params.get("kT", 1.0)) if self.paper_model else STEP_ROD


def _branches(ctx):
    from ..models import HydraulicModel
    from ..spectrum import spectrum
    from .delaywindow import delay_window
    if not isinstance(ctx.model, HydraulicModel):
        raise NotApplicable("the model has no valve branches")
    out = {}
    for b in (+1, -1):
        sp = spectrum(ctx.model.linear_dde(branch=b), n_roots=ctx.res["n_roots"])
        pos = complex(ctx.model.position_root(branch=b))
        win = delay_window(ctx.model, ctx.delay_name, fixed={"branch": b})
        out[b] = {"position_root": pos, "abscissa": float(sp.abscissa), "stable": bool(sp.stable),
                  "certified": bool(sp.certified), "critical_delay": win.value,
                  "stable_delay_lower": win.lower}
    return out


def _valid_lo(model, name, lo, hi):
    """The smallest window start >= lo that the model accepts (e.g. tau0 >= tau_e of (8))."""
    v = lo
    for _ in range(40):
        try:
            model.linear_dde(**{name: v})
            return v
        except ValueError:
            v = v * 1.25 if v > 0 else (hi - lo) / 100
            if v >= hi:
                break
    return lo


def chart_window(ctx: Context):
    """The chart axes around the operating point: (k, tau0), or (tau0, tau_f) for two delays.

    Returns ``(x, y, op)`` with ``x = (name, lo, hi, n)`` and ``op`` the operating point (x, y).
    """
    p = ctx.params
    nx, ny = ctx.res["chart"]
    t0 = float(p.get("tau0", float("nan")))
    if "tau_f" in p:
        tf = float(p["tau_f"])
        hi = 3.0 * max(t0, tf)
        x, y, op = ("tau0", hi / 200, hi, nx), ("tau_f", hi / 200, hi, ny), (t0, tf)
    else:
        k0 = float(p.get("k", float("nan")))
        if not (math.isfinite(k0) and math.isfinite(t0) and k0 > 0 and t0 > 0):
            raise NotApplicable("the model has no loop gain k and loop delay tau0 to chart")
        tc = (math.pi / 2) / k0  # the primary model's critical delay at the nominal gain
        khi = 4.0 * k0
        # the delay acts inside the plant when the model is not of loop form: its own limit is
        # far below pi/(2k), so the window is scaled on the nominal delay instead
        thi = max(2.0 * tc, 1.5 * t0) if ctx.model.loop_form else 6.0 * t0
        x, y, op = ("k", khi / 100, khi, nx), ("tau0", thi / 100, thi, ny), (k0, t0)
    x = (x[0], _valid_lo(ctx.model, x[0], x[1], x[2])) + tuple(x[2:])
    y = (y[0], _valid_lo(ctx.model, y[0], y[1], y[2])) + tuple(y[2:])
    return x, y, op


def crossing_above(chart, op, axis: int = 1):
    """(value, omega) of the nearest crossing-curve point beyond the operating point along the
    chart axis ``axis`` (1: y above the operating point at its x; 0: x right of it at its y),
    read off the chart's exact curves by linear interpolation between their points, or None."""
    if not op or not all(math.isfinite(v) for v in op):
        return None
    x0, y0 = op if axis == 1 else op[::-1]
    best = None
    for c in chart.boundaries:
        P = np.asarray(c, dtype=float)
        if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] < 3:
            continue
        xs, ys, ws = (P[:, 0], P[:, 1], P[:, 2]) if axis == 1 else (P[:, 1], P[:, 0], P[:, 2])
        for i in range(len(xs) - 1):
            a, b = xs[i] - x0, xs[i + 1] - x0
            if a == 0 or a * b < 0:
                t = 0.0 if a == 0 else a / (a - b)
                yc = ys[i] + t * (ys[i + 1] - ys[i])
                wc = ws[i] + t * (ws[i + 1] - ws[i])
                if yc > y0 and (best is None or yc < best[0]):
                    best = (float(yc), float(wc))
    return best
