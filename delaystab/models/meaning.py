r"""What a hydraulic model's numbers mean: the assumptions in words, the primary model (7)/(14)
equivalent to its loop (tau of (5) and alpha of (6) computed from the physics), the named sliding
operating points of the friction model.
"""
from __future__ import annotations

import math

import numpy as np

from .physics import hydraulic_stiffness, steepest_stribeck_velocity, stribeck_slope

__all__ = ["MeaningMixin"]


class MeaningMixin:
    """Assumptions and equivalences of :class:`~delaystab.models.hydraulic.HydraulicModel`."""

    def friction_cases(self, **overrides) -> dict:
        """Named sliding operating points of (24)-(26) and the friction curve's slope at each.

        ``steepest`` is v0 = vs/sqrt(3), where the Stribeck term falls fastest (slope
        -0.6495 Fs/vs); ``stribeck`` is v0 = vs (slope -Fs/(2 vs)); ``fast`` is v0 = 5 vs.  The net
        damping f + fv + slope < 0 means steady sliding has negative damping there.

        Parameters
        ----------
        **overrides : float
            Parameter values by name.

        Returns
        -------
        dict
            ``{name: {"v0": m/s, "slope": N s/m, "net_damping": N s/m}}``.
        """
        if not self.variant.friction:
            raise ValueError(f"model {self.name!r} has no friction law (26); friction_cases applies to "
                             "'ehs-two-delays'")
        p = self.resolve(**overrides)
        out = {}
        for name, v0 in (("steepest", steepest_stribeck_velocity(p)), ("stribeck", p["vs"]), ("fast", 5 * p["vs"])):
            s = stribeck_slope(p, v0)
            out[name] = {"v0": v0, "slope": s, "net_damping": p["f"] + p["fv"] + s}
        return out

    def _primary_meta(self, p) -> dict:
        if self.loop_form:
            return {"applies": True, "k": p["k"], "critical_delay": math.pi / (2 * p["k"]),
                    "note": "Prop. 2 bound pi/(2k) for the total loop delay; see primary_equivalent() for "
                            "the delay this model's tau0 corresponds to"}
        return {"applies": False, "k": p["k"],
                "reason": "the delay acts inside the spool equation (22)-(25), not as a pure loop delay: "
                          "the primary model (7) and its bound pi/(2k) do not describe this model"}

    def primary_equivalent(self, branch=None, **overrides) -> dict:
        """The primary model (7)/(14) that has this loop's crossing at its gain crossover.

        The loop phase at the gain crossover wc (|G(i wc)| = 1) is -pi/2 - wc (tau + tau_e): the
        integrator, the servovalve lag tau_e = atan(wc tauSV)/wc (so alpha = tau_e/tauSV of (6)) and
        the hydromechanical lag tau of (5) (oil column, viscous friction, inertia and leakage),
        computed from m, B, V, S, f here.  tau is split as in (5): tau_i, the part due to the
        inertia m (tau minus its value for m -> 0), and tau_pn, the rest.  The primary model with
        k = wc and tau0_primary = tau0 + tau + tau_e then loses stability at the same total delay
        where this loop crosses at wc: tau0 + tau + tau_e = pi/(2 wc).  ``ehs-primary``'s tau0 is
        this tau0_primary (it includes the valve lag); ``ehs``'s tau0 is a measurement delay.

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        dict
            k (= wc, 1/s), tau0 (this model's), tau0_primary, tau, tau_i, tau_pn, tau_e, alpha,
            omega_c, critical_delay_at_wc (the tau0 at which this loop crosses at wc), n_crossovers
            (more than 1: another crossover, e.g. a resonance, may set the stability limit; the
            primary model does not describe it), note.

        Raises
        ------
        ValueError
            The model is not of loop form (the delay is inside the spool equation).
        """
        if not self.loop_form:
            raise ValueError(f"model {self.name!r} is not of loop form: its delay acts inside the spool "
                             "equation, so no primary model (7) is equivalent to it")
        p = self.resolve(**overrides)

        from ..frequency import DelayedLoop, margins   # lazy: frequency is an analysis layer above models

        def lag_and_crossovers(q):
            # the gain crossovers of G are those of the loop G e^{-s 0}: frequency's proven search
            G = DelayedLoop(self.open_loop_rational(branch=branch, **q), 0.0)
            cross = margins(G).gain_crossovers.omega
            if len(cross) == 0:
                raise ValueError(f"model {self.name!r}: |G(iw)| never crosses 1; no gain crossover")
            wc = float(cross[0])
            lag = (-math.pi / 2 - float(np.angle(G.frequency_response(wc)))) % (2 * math.pi)
            if lag > math.pi:
                lag -= 2 * math.pi
            return wc, lag, len(cross)

        wc, lag, ncross = lag_and_crossovers(p)
        if self.variant.valve == "servovalve":
            tau_e = math.atan(wc * p["tauSV"]) / wc
        else:
            tau_e = 0.0
        tau = lag / wc - tau_e
        q = dict(p)
        q["m"] = p["m"] * 1e-6
        _, lag0, _ = lag_and_crossovers(q)
        tau_pn = lag0 / wc - tau_e
        out = {"k": wc, "omega_c": wc, "tau0": p["tau0"], "tau": tau, "tau_i": tau - tau_pn, "tau_pn": tau_pn,
               "tau_e": tau_e, "alpha": (tau_e / p["tauSV"]) if self.variant.valve == "servovalve" else None,
               "tau0_primary": p["tau0"] + tau + tau_e,
               "critical_delay_at_wc": math.pi / (2 * wc) - tau - tau_e, "n_crossovers": ncross}
        out["note"] = ("one gain crossover: the primary model with k = wc and tau0_primary has this loop's "
                       "critical delay" if ncross == 1 else
                       f"{ncross} gain crossovers (|G(iw)| > 1 again near a resonance): the loop may lose "
                       "stability at another crossover; the primary model (7) and Prop. 2 do not describe it")
        return out

    def assumptions(self, branch=None, **overrides) -> list:
        """Sentences stating what the numbers of this model assume (for reports and the CLI).

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch the numbers refer to.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        list of str
            The preset, the load, the leakage model, the branch, what tau0 means here, and the
            model-specific conventions.
        """
        p, op, b = self._resolve_branch(branch, overrides)
        der = self._derived(p)
        out = [self._preset_sentence()]
        load = (f"external load F = {p['F']:.6g} N (positive opposes positive x1)" if p["F"] else "no external load F")
        spring = (f"aerodynamic spring k_spring = {p['k_spring']:.6g} N/m" if p["k_spring"] else "no spring")
        out.append(f"Load: {load}, {spring}; operating point x1_0 = {p['x1_0']:.6g} m, load pressure "
                   f"pL = {op['pL']:.6g} Pa; stall force pa S = {der['stall_force']:.6g} N vs the load at full "
                   f"stroke {der['load_at_stroke']:.6g} N.")
        if p["sigma_r"] > 0:
            out.append(f"Leakage: practical critical-centre valve, Kc0 = pi w sigma_r^2/(32 mu) = {der['Kc0']:.4g} "
                       f"m^3/(s Pa) (sigma_r = {p['sigma_r'] * 1e6:.3g} um); its mean-pressure mode at "
                       f"{der['mean_pressure_root']:.4g} 1/s is not seen by the position x1.")
        else:
            out.append("Leakage: none (ideal critical-centre valve, sigma_r = 0): the mean pressure x3 + x4 is "
                       "a root s = 0 that the position does not see.")
        out.append(f"Valve branch: {'A1, (19), x5 >= 0' if b > 0 else 'A2, (20), x5 < 0'} "
                   f"({self._load_direction(p, b)}); the gain map (10)/(18) with sqrt(1 - |F|/(pa S)) "
                   "describes the opposing case.")
        out.append(self._tau0_sentence(p))
        if self.variant.friction:
            out.append(f"Friction (26): Fc = {p['Fc']:.4g} N, Fs = {p['Fs']:.4g} N, vs = {p['vs']:.4g} m/s, "
                       f"linearised about steady sliding at v0 = {p['v0']:.4g} m/s (net damping "
                       f"f + fv + dFf/dv = {der['net_damping_v0']:.4g} N s/m), friction delay tau_f = "
                       f"{p['tau_f']:.4g} s; simulation sticks for |x2| < {p['v_stick']:.3g} m/s (Karnopp).")
            if p["f"] + p["fv"] >= der["max_stribeck_slope"]:
                out.append("The friction curve rises everywhere (f + fv >= the steepest Stribeck slope): tau_f "
                           "cannot change stability.")
        out.append(f"Simulation limits: spool stops at +-{p['x5max']:.4g} m, piston stops at +-{p['x1max']:.4g} m; "
                   "pressures outside [0, pa] (cavitation) are reported.")
        return out

    def _tau0_sentence(self, p) -> str:
        v = self.variant
        t = f"tau0 = {p['tau0'] * 1e3:.4g} ms is "
        if v.valve == "lever":
            return t + "the delay of the valve opening sigma (spool inertia, overlap), eqs. (15)-(16)."
        if v.delay == "measurement":
            return t + ("a measurement delay of the position signal (sampling, transmission); the primary "
                        "model's tau0 also contains the valve and hydromechanical lags (primary_equivalent()).")
        if v.delay == "control":
            return t + "the delay of the control computed from the measured state, u(C0 X(t - tau0)) of (21)."
        if self.delay_on == "metering":
            return t + ("the delay of the valve opening at the metering edges (overlap), the spool equation "
                        "undelayed: a pure loop delay, as in the ehs model.")
        return t + ("the valve-state delay of (22)-(25) as written: it also delays the spool's own term "
                    "-x5(t - tau0)/tauSV, which alone is unstable for tau0 > (pi/2) tauSV; Prop. 2 does not apply.")

    def switched_stability(self, tau0=None, **overrides):
        """A sufficient stability test of the switched system (21): a common Lyapunov-Krasovskii
        functional for both valve branches A1 (19) and A2 (20), each at its own linearisation point.

        Found means: stable for every delay in [0, tau0] and every switching between the branches
        (see :mod:`delaystab.models.switched`); not found proves nothing.

        Parameters
        ----------
        tau0 : float, optional
            Delay bound (s); default the model's ``tau0``.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        delaystab.models.switched.CommonLKF

        Raises
        ------
        ValueError
            The model has more than one delay (the test is for the single delay of (21)).
        """
        from .switched import common_lkf
        if tau0 is not None:
            overrides = dict(overrides, tau0=tau0)
        pairs, scale = [], None
        for b in (+1, -1):
            dde = self.linear_dde(branch=b, **overrides)
            if len(dde.delays) > 1:
                raise ValueError(f"model {self.name!r} has {len(dde.delays)} delays; switched_stability tests "
                                 "the single delay of (21)")
            Ad = dde.delays[0][1] if dde.delays else np.zeros_like(dde.A0)
            pairs.append((dde.A0, Ad))
            scale = dde.meta["x_scale"]
        return common_lkf(pairs, self.resolve(**overrides)["tau0"], scale=scale)
