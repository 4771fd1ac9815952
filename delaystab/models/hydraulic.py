r"""The paper's hydraulic servomechanism models: MHS (1)-(2), EHS (3), (19)-(21), (22)-(23), (24)-(26).

States (all models): x1 piston position [m], x2 velocity [m/s], x3, x4 chamber pressures [Pa],
and for the EHS x5 the servovalve spool displacement [m].  Chamber 3 has the volume V + S x1 (it
grows when the piston moves towards positive x1), chamber 4 the volume V - S x1.

Conventions (decided physically; the paper's typesetting is inconsistent in places)
-------------------------------------------------------------------------------
* **Orifice equation.**  Every metering edge passes Q = cd w |a| sgn(dp) sqrt(2 |dp| / rho), the
  turbulent orifice law with the factor 2 (Merritt 1967, ch. 5), where ``a`` is the valve opening
  (x5 for the EHS, sigma of (2) for the MHS).  This is the form of (1) and (3) (their
  ``|pa(1 + sgn) - 2 x3|`` under the root is 2 |pa - x3| for an open supply edge), and it is the one
  consistent with the velocity gain kV = cd w sqrt(pa/rho) / S of (6): at null load the open edge
  sees pa/2, so x1' = cd w a sqrt(pa/rho)/S = kV a, and under a load F the load pressure
  pL = F/S gives x1' = kV sqrt(1 - F/(pa S)) a, the factor of (4), (10), (18).  In (19)-(25) the
  paper writes C sqrt(pa - x3) with C = cd w/sqrt(rho); there the factor 2 is absorbed into C.
* **Flow directions.**  a >= 0 connects chamber 3 to supply (pa) and chamber 4 to tank (0):
  Q3 = cd w a sgn(pa - x3) sqrt(2|pa - x3|/rho), Q4 = -cd w a sgn(x4) sqrt(2|x4|/rho);
  a < 0 connects chamber 3 to tank and chamber 4 to supply.  In (3) the x4 equation repeats
  ``1 + sgn(x5)``; (1), (19), (20) and flow conservation require ``1 - sgn`` (used here).  In
  (22)-(25) the x4 equation lacks the leading minus of (19); used here with it:
  x4' = B/(V - S x1) (Q4 + S x2).  So opening the valve (a > 0) raises x3, lowers x4 and pushes the
  piston towards positive x1 (tests check this for every model).
* **Null leakage.**  An ideal critical-centre valve has no flow at a = 0 whatever the pressures:
  the linearisation at null then has a zero flow-pressure coefficient, and the mean-pressure mode
  (x3 and x4 rising together, which produces neither flow nor force) is a characteristic root
  s = 0 for every gain and delay.  The physical valve leaks through the radial spool-sleeve
  clearance sigma_r.  Merritt (Hydraulic Control Systems, 1967, ch. 5, the *practical*
  critical-centre valve) derives from laminar flow through the clearance at the metering edges the
  null flow-pressure coefficient

      Kc0 = pi w sigma_r^2 / (32 mu)          [m^3/(s Pa)]

  (w port width, mu dynamic viscosity).  It is modelled as a laminar conductance Kc0 across each of
  the four metering edges, in parallel with the turbulent orifice:
  Q3 += Kc0 (pa - x3) - Kc0 x3 = Kc0 (pa - 2 x3) and Q4 += Kc0 (pa - 2 x4).  With x3 + x4 = pa
  the load flow QL = (Q3 - Q4)/2 then has -dQL/dpL = Kc0, Merritt's null coefficient, and the
  centred operating point is unchanged.  At the data (sigma_r = 5 um, mu = 0.014 Pa s) Kc0 =
  1.64e-12 m^3/(s Pa), which moves the structural root to s = -2 B Kc0/V ~ -4.7 1/s.  ``sigma_r=0``
  is the ideal valve; its structural root is reported in ``linear_dde(...).meta['structural_zero']``
  and ``form='reduced'`` removes it exactly (load-pressure form).
* **Loop gain and delay.**  Every model takes k, the equivalent loop gain of (10) (EHS:
  k = kT kA kSV kV sqrt(1 - |F|/(pa S))) or (18) (MHS: k = lambda_k kV kS sqrt(1 - |F|/(pa S))),
  and maps it onto the controller gain kA or the lever ratio lambda_k; ``kA=`` / ``lambda_k=`` may
  be given instead.  tau0 is the model's loop delay: the measurement delay of the transducer signal
  (``ehs``), the control delay of (19)-(21) (``ehs-control-delay``), the delay of the valve opening
  sigma (``mhs``, the tau0 of (15)-(16)), the valve-state delay of (22)-(25).
* **Valve branches.**  ``linear_dde(branch=+1)`` is A1 of (21) (the x5 >= 0 equations (19)),
  ``branch=-1`` is A2 ((20)); each at its own operating point: the operating point itself when
  its opening lies in that branch's region, else the edge x5 = 0 of the region (the null of the
  ideal valve).  Under a load F > 0 (opposing positive x1) branch +1 extends the piston against
  the load and branch -1 retracts it with the load aiding; the opening's flow gain differs by
  sqrt((pa + pL)/(pa - pL)).  The gain map (10) with sqrt(1 - |F|/(pa S)) is the opposing case.
* **Operating point.**  The operating point is fixed by the piston position ``x1_0`` (and the
  loads F, k_spring); the constant input that holds it (reported as ``x_ref``) follows, so that the
  linearisation does not move when k or tau0 change (for the chart axes).  ``x_ref=`` may be given
  instead of ``x1_0``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ._params import NONNEG, NONZERO, POSITIVE, REAL, Alias, ParamSpec, Rule, data_spec, load_defaults
from .base import Model, _build_dde
from .meaning import MeaningMixin
from .operating import SteadyStateMixin
from .physics import (flow_partials, flows, hydraulic_stiffness, k_from_kA, k_from_lambda_k, load_factor,
                      max_stribeck_slope, null_leakage_coefficient, steepest_stribeck_velocity,
                      stribeck_slope, velocity_gain)
from .rhs import RhsMixin

__all__ = ["HydraulicModel", "FrictionWarning", "null_leakage_coefficient", "velocity_gain"]

_STATES5 = ("x1", "x2", "x3", "x4", "x5")


class FrictionWarning(UserWarning):
    """The friction curve of (26) rises everywhere (f + fv >= the steepest Stribeck slope), so the
    friction delay tau_f cannot change stability."""


@dataclass(frozen=True)
class _Variant:
    name: str
    valve: str          # "lever" (MHS, opening algebraic) | "servovalve" (EHS, spool state x5)
    delay: str          # "opening" | "measurement" | "control" | "valve-state"
    friction: bool = False


class HydraulicModel(SteadyStateMixin, RhsMixin, MeaningMixin, Model):
    """A hydraulic servo of the paper (see the module docstring for the conventions).

    Parameters are given by their names in ``hydraulic_params.json`` (m, f, S, V, B, rho, cd, w, pa,
    ...); ``k`` and ``tau0`` are the loop gain and delay; ``x1_0`` the operating position; ``F``,
    ``k_spring`` the loads; ``sigma_r`` the radial clearance (0 = ideal valve).

    Parameters
    ----------
    variant : _Variant
        Which of the paper's systems (valve kind, delay placement, friction).
    name : str
        The registry name.
    description : str
        What the model is, with the paper's equation numbers.
    equations : str
        The equations as implemented.
    delay_on : {'spool', 'metering'}
        Valve-state models only: where the delay of (22)-(25) acts -- ``'spool'`` as written in
        the paper (the orifices see x5(t - tau0) and the spool equation has -x5(t - tau0)/tauSV),
        ``'metering'`` on the metering (orifice) terms only, the place where spool overlap acts.
    """

    _alias_order = ("kA", "lambda_k", "x_ref")
    delay_parameter = "tau0"

    def __init__(self, variant: _Variant, *, name: str, description: str, equations: str,
                 delay_on: str = "spool"):
        self.variant = variant
        self.name = name
        self.description = description
        self.equations = equations
        if delay_on not in ("spool", "metering"):
            raise ValueError(f"delay_on must be 'spool' or 'metering', got {delay_on!r}")
        if delay_on == "metering" and variant.delay != "valve-state":
            raise ValueError(f"delay_on='metering' applies to the valve-state models (22)-(25), not to {name!r}")
        self.delay_on = delay_on
        self._op_cache: dict = {}
        lever = variant.valve == "lever"
        self.state_names = _STATES5[:4] if lever else _STATES5
        self.input_name = "x"
        self.input_unit = "m" if lever else "V"
        self.loop_form = variant.delay in ("opening", "measurement", "control") or (
            variant.delay == "valve-state" and delay_on == "metering" and not variant.friction)
        specs, aliases = self._make_specs()
        super().__init__(specs, aliases)

    # -- parameters ----------------------------------------------------------------------------
    def _make_specs(self):
        v = self.variant
        d = load_defaults()["parameters"]
        specs = [
            data_spec("m", POSITIVE), data_spec("f", NONNEG), data_spec("k_spring", NONNEG),
            data_spec("S", POSITIVE), data_spec("V", POSITIVE), data_spec("B", POSITIVE),
            data_spec("rho", POSITIVE), data_spec("cd", Rule(0.0, 1.0, lo_open=True)),
            data_spec("w", POSITIVE), data_spec("pa", POSITIVE), data_spec("F", REAL),
            data_spec("sigma_r", NONNEG), data_spec("mu", POSITIVE),
            data_spec("x5max", POSITIVE, note=("spool stop (travel limit in simulation) and scale of the valve "
                                               "opening: " + d["x5max"]["note"])),
            data_spec("x1_0", REAL), data_spec("x1max", POSITIVE), data_spec("k_stop", POSITIVE),
        ]
        kV = velocity_gain({k: d[k]["value"] for k in ("cd", "w", "pa", "rho", "S")})
        if v.valve == "lever":
            k_def = d["lambda_k"]["value"] * d["ks"]["value"] * kV
            specs += [data_spec("ks", POSITIVE)]
            k_note = (f"loop gain (18): k = lambda_k kV kS sqrt(1 - |F|/(pa S)); default from lambda_k = "
                      f"{d['lambda_k']['value']:g} [A], kV = {kV:.5g} 1/s (6)")
            tau_spec = data_spec("tau0", NONNEG, note="delay of the valve opening sigma (spool inertia, "
                                 "overlap; tau0 of (15)-(16)): sigma(t) = kS lambda_k (x - x1)(t - tau0)")
        else:
            kTkA = d["kT"]["value"] * d["kA"]["value"]
            k_def = kTkA * d["kSV"]["value"] * kV
            specs += [data_spec("kT", POSITIVE), data_spec("kSV", POSITIVE), data_spec("tauSV", POSITIVE)]
            k_note = (f"loop gain (10): k = kT kA kSV kV sqrt(1 - |F|/(pa S)); default from kT*kA = "
                      f"{kTkA:g} A/m [P1], kSV = {d['kSV']['value']:g} m/A, kV = {kV:.5g} 1/s (6)")
            if v.delay == "measurement":
                tau_spec = data_spec("tau0", NONNEG, note="measurement delay of the transducer signal: "
                                     "u = kA (x(t) - kT x1(t - tau0)); " + d["tau0"]["note"])
            elif v.delay == "control":
                tau_spec = data_spec("tau0", NONNEG, note="control delay of (19)-(21): u = kA (x - C0 X)"
                                     "(t - tau0); " + d["tau0"]["note"])
            elif self.delay_on == "metering":
                tau_spec = data_spec("tau0", NONNEG, key="tau0_valve",
                                     note="delay of the valve opening seen by the metering edges (overlap): the "
                                          "orifices see x5(t - tau0), the spool equation is undelayed")
            else:
                tau_spec = data_spec("tau0", NONNEG, key="tau0_valve")
        specs += [ParamSpec("k", k_def, "1/s", "D", k_note, POSITIVE), tau_spec]
        if v.delay == "control":
            specs += [data_spec("kv", REAL), data_spec("kp", REAL), data_spec("dkv2", REAL),
                      data_spec("dkp2", REAL)]
        if v.friction:
            specs += [data_spec("Fc", NONNEG), data_spec("Fs", NONNEG),
                      data_spec("fv", NONNEG, default=0.0,
                                note="viscous term of (26); 0 by default because the data's one viscous "
                                     "coefficient (Gamma_la = 16670 N s/m) is already f, and (24) has both "
                                     "-f x2 and -F_f (it would be counted twice)"),
                      data_spec("vs", POSITIVE), data_spec("v0", NONZERO), data_spec("tau_f", NONNEG),
                      data_spec("v_stick", NONNEG)]
        aliases = []
        if v.valve == "lever":
            aliases.append(Alias("lambda_k", "k", "-", "MHS lever ratio; k = lambda_k kV kS sqrt(1-|F|/(pa S)) (18)",
                                 k_from_lambda_k, POSITIVE))
        else:
            aliases.append(Alias("kA", "k", "A/V", "controller gain; k = kT kA kSV kV sqrt(1-|F|/(pa S)) (10)",
                                 k_from_kA, POSITIVE))
        aliases.append(Alias("x_ref", "x1_0", self.input_unit,
                             "constant input; the operating position x1_0 is the equilibrium it holds",
                             self._x1_from_reference, REAL))
        return specs, aliases

    def _check(self, p: dict) -> None:
        paS = p["pa"] * p["S"]
        if abs(p["F"]) >= paS:
            raise ValueError(f"parameter 'F' of model {self.name!r} must satisfy |F| < pa*S = {paS:.6g} N "
                             f"(the actuator cannot hold a larger load), got {p['F']!r}")
        if p["V"] <= p["S"] * abs(p["x1_0"]):
            raise ValueError(f"parameter 'V' of model {self.name!r} must exceed S*|x1_0| = "
                             f"{p['S'] * abs(p['x1_0']):.6g} m^3 (both chamber volumes V -/+ S x1 must stay "
                             f"positive), got V = {p['V']!r} with x1_0 = {p['x1_0']!r}")
        if p["S"] * p["x1max"] >= p["V"]:
            raise ValueError(f"parameter 'x1max' of model {self.name!r} must be < V/S = {p['V'] / p['S']:.6g} m "
                             f"(the chambers must keep a volume at the stops), got {p['x1max']!r}")
        if self.variant.friction and p["v_stick"] >= abs(p["v0"]):
            raise ValueError(f"parameter 'v_stick' of model {self.name!r} must be below |v0| = {abs(p['v0']):.6g} "
                             f"m/s (the stick band must not contain the sliding operating point), got {p['v_stick']!r}")
        self._operating_point(p)   # an impossible load is a parameter error, reported at once

    def _gain(self, p: dict) -> float:
        """kA (EHS) or lambda_k (MHS) from the loop gain k by (10) / (18)."""
        if self.variant.valve == "lever":
            return p["k"] / (velocity_gain(p) * p["ks"] * load_factor(p))
        return p["k"] / (p["kT"] * p["kSV"] * velocity_gain(p) * load_factor(p))

    @staticmethod
    def _law(p: dict, b: int):
        """(kv, kp) of the control law u1 (b = +1, x5 >= 0) or u2 (b = -1) of (19)-(21)."""
        if b > 0:
            return p["kv"], p["kp"]
        return p["kv"] + p["dkv2"], p["kp"] + p["dkp2"]

    @staticmethod
    def _parse_branch(branch) -> int:
        if branch in (1, "+", "x5>=0", "pos", "positive", "A1"):
            return 1
        if branch in (-1, "-", "x5<0", "neg", "negative", "A2"):
            return -1
        raise ValueError(f"branch must be +1 ('x5>=0', A1) or -1 ('x5<0', A2), got {branch!r}")

    def _resolve_branch(self, branch, overrides) -> tuple:
        """(parameters, operating point, branch): the branch asked for, else the operating point's."""
        p = self.resolve(**overrides)
        op = self._operating_point(p)
        return p, op, (op["branch"] if branch is None else self._parse_branch(branch))

    def derived_units(self) -> dict:
        """Units of the entries of ``derived()``.

        Returns
        -------
        dict
        """
        out = {"kV": "1/s", "Kc0": "m^3/(s Pa)", "load_factor": "-", "omega_h": "rad/s",
               "hydraulic_stiffness": "N/m", "mean_pressure_root": "1/s",
               "primary_critical_delay": "s", "kA": "A/V", "lambda_k": "-", "x_ref": self.input_unit,
               "pL": "Pa", "opening": "m", "branch": "-", "stall_force": "N", "load_at_stroke": "N"}
        if self.variant.friction:
            out.update({"v0_steepest": "m/s", "stribeck_slope_v0": "N s/m", "max_stribeck_slope": "N s/m",
                        "net_damping_v0": "N s/m"})
        return out

    def _derived(self, p: dict) -> dict:
        kV = velocity_gain(p)
        g = null_leakage_coefficient(p)
        out = {"kV": kV, "Kc0": g, "load_factor": load_factor(p),
               "omega_h": math.sqrt((hydraulic_stiffness(p) + p["k_spring"]) / p["m"]),
               "hydraulic_stiffness": hydraulic_stiffness(p), "mean_pressure_root": -2 * p["B"] * g / p["V"],
               "primary_critical_delay": math.pi / (2 * p["k"]), "stall_force": p["pa"] * p["S"],
               "load_at_stroke": abs(p["F"]) + p["k_spring"] * p["x1max"]}
        out["lambda_k" if self.variant.valve == "lever" else "kA"] = self._gain(p)
        op = self._operating_point(p)
        out.update({"x_ref": op["x_ref"], "pL": op["pL"], "opening": op["a"], "branch": op["branch"]})
        if self.variant.friction:
            slope = stribeck_slope(p, abs(p["v0"]))
            out.update({"v0_steepest": steepest_stribeck_velocity(p), "stribeck_slope_v0": slope,
                        "max_stribeck_slope": max_stribeck_slope(p), "net_damping_v0": p["f"] + p["fv"] + slope})
        return out

    # -- linearisation -------------------------------------------------------------------------
    def _jacobian_at(self, p, x, xd, rhs, t=0.0, branch=None):
        """Analytic Jacobians of rhs at (x, xd): (J wrt x, {delay name: J wrt x(t - delay)})."""
        v = self.variant
        lever = v.valve == "lever"
        n = 4 if lever else 5
        m, f, ksp, S, V, B = (p[k] for k in ("m", "f", "k_spring", "S", "V", "B"))
        g = null_leakage_coefficient(p)
        idx = rhs.delay_index if rhs is not None else None

        def delayed(name):
            if xd is None or idx is None or idx[name] is None:
                return x
            return xd[idx[name]]
        x1, x2, x3, x4 = (float(np.real(c)) for c in x[:4])
        a = float(np.real(rhs.opening(t, x, xd)))
        if lever:
            gain = p["ks"] * self._gain(p)
        b = branch if branch is not None else (1 if a >= 0 else -1)
        Q3, Q4 = flows(p, x3, x4, a, b, g)
        Q3a, Q33, Q4a, Q44 = flow_partials(p, x3, x4, a, b, g)
        V3, V4 = V + S * x1, V - S * x1
        J0 = np.zeros((n, n))
        Jt = np.zeros((n, n))
        Jf = np.zeros((n, n))
        J0[0, 1] = 1.0
        J0[1, 0] = -ksp / m
        J0[1, 1] = -f / m
        J0[1, 2] = S / m
        J0[1, 3] = -S / m
        if v.friction:
            x2d = float(np.real(delayed("tau_f")[1]))
            sg = 1.0 if x2 > 0 else (-1.0 if x2 < 0 else 0.0)
            J0[1, 1] -= p["fv"] / m
            dg = -2.0 * x2d / p["vs"] ** 2 / (1.0 + (x2d / p["vs"]) ** 2) ** 2
            Jf[1, 1] = -sg * p["Fs"] * dg / m
        J0[2, 0] = -B * S / V3 ** 2 * (Q3 - S * x2)
        J0[2, 1] = -B * S / V3
        J0[2, 2] = B / V3 * Q33
        J0[3, 0] = B * S / V4 ** 2 * (Q4 + S * x2)
        J0[3, 1] = B * S / V4
        J0[3, 3] = B / V4 * Q44
        col3, col4 = B / V3 * Q3a, B / V4 * Q4a
        if lever:
            Jt[2, 0] = -gain * col3
            Jt[3, 0] = -gain * col4
        else:
            kA, kT, kSV, tauSV = self._gain(p), p["kT"], p["kSV"], p["tauSV"]
            if v.delay == "valve-state":
                Jt[2, 4], Jt[3, 4] = col3, col4
                J0[4, 0] = -kSV * kA * kT / tauSV
                if self.delay_on == "metering":
                    J0[4, 4] = -1.0 / tauSV
                else:
                    Jt[4, 4] = -1.0 / tauSV
            else:
                J0[2, 4], J0[3, 4] = col3, col4
                J0[4, 4] = -1.0 / tauSV
                if v.delay == "measurement":
                    Jt[4, 0] = -kSV * kA * kT / tauSV
                else:
                    kv, kp = self._law(p, b)
                    Jt[4, :] = -(kSV * kA / tauSV) * np.array([kT, kv, kp, -kp, 0.0])
        out = {"tau0": Jt}
        if v.friction:
            out["tau_f"] = Jf
        return J0, out

    def linearisation_point(self, branch=None, **overrides) -> np.ndarray:
        """The state at which branch ``branch`` of (21) is linearised (see the module docstring).

        Parameters
        ----------
        branch : {None, +1, -1}
            None: the operating point's own branch.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        ndarray
        """
        p, op, b = self._resolve_branch(branch, overrides)
        return self._branch_state(p, op, b)[0]

    def _branch_state(self, p, op, b):
        x, a, own = self._branch_point(op, b)
        if not own and self.variant.valve == "lever":
            x = x.copy()
            x[0] += op["a"] / (p["ks"] * self._gain(p))      # sigma = 0 at the edge of the region
        return x, own

    def jacobians(self, branch=None, **overrides) -> dict:
        """Analytic Jacobians of branch ``branch`` at its linearisation point.

        Parameters
        ----------
        branch : {None, +1, -1}
            +1 / -1: the x5 >= 0 / x5 < 0 matrices (one-sided at a = 0), each at its own point
            (:meth:`linearisation_point`); None the branch of the operating point.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        dict
            ``{'A0': ..., 'tau0': ..., ['tau_f': ...]}``.
        """
        p, op, b = self._resolve_branch(branch, overrides)
        x, _ = self._branch_state(p, op, b)
        rhs = self.rhs_function(0.0, **overrides)
        xd = self._history_array(p, x, rhs)
        J0, Jd = self._jacobian_at(p, x, xd, rhs, 0.0, b)
        return {"A0": J0, **Jd}

    def _history_array(self, p, x, rhs):
        xs = []
        for tau in rhs.delays:
            h = x.copy()
            if self.variant.friction:
                h[0] -= p["v0"] * tau
            xs.append(h)
        return np.array(xs) if xs else np.zeros((0, len(x)))

    def switching_matrices(self, **overrides):
        """(A1, A2) of (21): the undelayed Jacobians of the x5 >= 0 and x5 < 0 equations, each at its
        own linearisation point (equal at the centred null, different under load).

        Parameters
        ----------
        **overrides : float
            Parameter values by name.

        Returns
        -------
        tuple of ndarray
        """
        return (self.jacobians(branch=+1, **overrides)["A0"], self.jacobians(branch=-1, **overrides)["A0"])

    def linear_dde(self, branch=None, form="full", **overrides):
        """The linearised delayed loop at the operating point, states = deviations (same order).

        Parameters
        ----------
        branch : {None, +1, -1, '+', '-'}
            Valve branch of (21): +1 is A1 ((19), x5 >= 0), -1 is A2 ((20), x5 < 0), each at its own
            linearisation point; None uses the branch of the operating point (x5 >= 0 at null).
        form : {'full', 'reduced'}
            'reduced' replaces (x3, x4) by the load pressure pL = x3 - x4 and drops the mean
            pressure x3 + x4 when it does not act on the rest of the loop (exactly so for the ideal
            valve at null, or centred with leakage); its root is listed in ``meta['removed_roots']``.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        LinearDDE
            ``meta`` keys: model, preset, form, k, tau0 (tau_f), branch, load_direction,
            operating_point, linearisation_point, x_ref, structural_zero (ideal valve at null: root
            s = 0 for all k, tau0), Kc0, kA or lambda_k, primary (the primary model's k and
            critical delay where it applies, else ``applies: False`` with the reason), x_scale.
        """
        p, op, b = self._resolve_branch(branch, overrides)
        x_lin, own = self._branch_state(p, op, b)
        J = self.jacobians(branch=b, **overrides)
        A0 = J["A0"]
        delays = [(p["tau0"], J["tau0"])]
        if "tau_f" in J:
            delays.append((p["tau_f"], J["tau_f"]))
        g = null_leakage_coefficient(p)
        structural = bool(g == 0.0 and op["a"] == 0.0)
        der = self._derived(p)
        meta = {"model": self.name, "preset": self.preset, "form": "full", "k": p["k"], "tau0": p["tau0"],
                "branch": "x5>=0" if b > 0 else "x5<0", "load_direction": self._load_direction(p, b),
                "operating_point": op["x"].tolist(), "linearisation_point": x_lin.tolist(),
                "equilibrium": bool(own or g == 0.0),
                "x_ref": op["x_ref"], "opening": op["a"], "pL": op["pL"], "Kc0": g,
                "sigma_r": p["sigma_r"], "structural_zero": structural,
                "loop_form": self.loop_form, "primary": self._primary_meta(p),
                "x_scale": [0.01, der["kV"] * p["x5max"], p["pa"], p["pa"], p["x5max"]][:len(op["x"])]}
        if self.variant.delay == "valve-state":
            meta["delay_on"] = self.delay_on
        if self.variant.valve == "lever":
            meta["lambda_k"] = der["lambda_k"]
        else:
            meta["kA"] = der["kA"]
        if self.variant.friction:
            meta["tau_f"] = p["tau_f"]
            meta["v0"] = p["v0"]
            meta["net_damping_v0"] = der["net_damping_v0"]
            meta["frozen_coefficients"] = ("linearised about steady sliding at the instant x1 = x1_0; the "
                                           "chamber volumes V -/+ S x1(t) (and a spring force k_spring x1(t)) "
                                           "drift slowly along the stroke")
            if p["f"] + p["fv"] >= der["max_stribeck_slope"]:
                note = (f"f + fv = {p['f'] + p['fv']:.6g} N s/m >= the steepest Stribeck slope "
                        f"{der['max_stribeck_slope']:.6g} N s/m: the friction curve rises everywhere, so "
                        "tau_f cannot change stability")
                meta["friction_note"] = note
                warnings.warn(f"model {self.name!r}: {note}", FrictionWarning, stacklevel=2)
        if structural:
            meta["structural_zero_vector"] = [0.0, 0.0, 1.0, 1.0, 0.0][:len(op["x"])]
            meta["structural_zero_note"] = ("ideal critical-centre valve (sigma_r = 0) at null: the flows do not "
                                            "depend on the pressures, so an equal rise of x3 and x4 (no flow, no "
                                            "force) is a root s = 0 for every k and tau0 -- not an instability")
        names = self.state_names
        if form == "reduced":
            A0, delays, removed = _reduce_mean_pressure(A0, delays, self.name)
            names = ("x1", "x2", "pL") + (("x5",) if len(op["x"]) == 5 else ())
            meta.update(form="reduced", removed_roots=removed, structural_zero=False,
                        removed_note="mean pressure x3 + x4 removed (it does not act on x1, x2, pL, x5); "
                                     "its root(s) listed here belong to the full model's spectrum")
            if structural:
                meta["structural_zero_removed"] = True
            meta["x_scale"] = [meta["x_scale"][i] for i in ((0, 1, 2, 4) if len(op["x"]) == 5 else (0, 1, 2))]
        elif form != "full":
            raise ValueError(f"form must be 'full' or 'reduced', got {form!r}")
        return _build_dde(A0, delays, names, self.name, meta)

    def __call__(self, **overrides):
        return self.linear_dde(**overrides)

    @staticmethod
    def _load_direction(p, b) -> str:
        if p["F"] == 0 and p["k_spring"] * p["x1_0"] == 0:
            return "no load"
        load = p["F"] + p["k_spring"] * p["x1_0"]
        return "load opposing the motion" if (load > 0) == (b > 0) else "load aiding the motion"

    def _loop_vectors(self, p, b=None):
        """(A0, b_u, c) with the delayed loop matrix A_tau0 = -b_u c (loop-form models)."""
        J = self.jacobians(branch=b, **{k: p[k] for k in p if k in self._specs})
        A0 = J["A0"]
        v = self.variant
        op = self._operating_point(p)
        n = len(op["x"])
        bu = np.zeros(n)
        c = np.zeros(n)
        if v.valve == "lever":
            gain = p["ks"] * self._gain(p)
            bu[:] = -J["tau0"][:, 0] / gain
            c[0] = gain
        elif v.delay == "valve-state":      # metering: the loop is broken at the delayed opening
            bu[:] = -J["tau0"][:, 4]
            c[4] = 1.0
        else:
            bu[4] = p["kSV"] / p["tauSV"]
            kA = self._gain(p)
            c[:] = kA * np.array([p["kT"], 0.0, 0.0, 0.0, 0.0])
            if v.delay == "control":
                kv, kp = self._law(p, op["branch"] if b is None else b)
                c[:] = kA * np.array([p["kT"], kv, kp, -kp, 0.0])
        return A0, bu, c

    def open_loop_rational(self, branch=None, **overrides):
        """G(s) = c (sI - A0)^-1 b_u with L(s) = G(s) exp(-s tau0) (negative feedback).

        The closed loop is det(sI - A0) (1 + G(s) e^{-s tau0}) = det Delta(s).  Broken at the
        controller output for ``mhs``, ``ehs``, ``ehs-control-delay``; at the delayed valve opening
        for ``ehs-valve-delay`` with ``delay_on='metering'`` (the same single loop).

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch (see :meth:`linear_dde`).
        **overrides : float
            Parameter values by name.

        Returns
        -------
        control.StateSpace
        """
        if not self.loop_form:
            return super().open_loop_rational(**overrides)
        import control
        p = self.resolve(**overrides)
        b = None if branch is None else self._parse_branch(branch)
        A0, bu, c = self._loop_vectors(p, b)
        return control.ss(A0, bu.reshape(-1, 1), c.reshape(1, -1), np.zeros((1, 1)))

    def open_loop_dde(self, branch=None, **overrides):
        """The plant with its internal delays, broken at the controller: (A0, delays, b_u, c).

        For ``ehs-valve-delay`` / ``ehs-two-delays`` (delay inside the spool equation
        x5' = (-x5(t - tau0) + kSV u)/tauSV, flow through x5(t - tau0)): the controller
        u = kA (x - kT x1) is removed, so x' = A0 x + sum_j Aj x(t - tau_j) + b_u u, y = c^T x with
        b_u = kSV/tauSV e5 and c = kA kT e1 (the loop gain k enters through kA); the loop is closed
        by u = -y, which gives back ``linear_dde`` exactly (A0 - b_u c^T is its undelayed matrix).
        Loop-form models return their rational plant with delays = () and the loop delay left to
        ``loop()``.

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        tuple
            (A0, delays, b_u, c).
        """
        p = self.resolve(**overrides)
        b = None if branch is None else self._parse_branch(branch)
        if self.variant.delay != "valve-state":
            A0, bu, c = self._loop_vectors(p, b)
            return A0, (), bu, c
        dde = self.linear_dde(branch=branch, **overrides)
        n = dde.n
        bu = np.zeros(n)
        c = np.zeros(n)
        bu[4] = p["kSV"] / p["tauSV"]
        c[0] = self._gain(p) * p["kT"]
        fb = np.outer(bu, c)
        A0 = dde.A0 + fb
        # the controller entry cancels exactly in theory: remove the rounding residue
        A0[(fb != 0) & (np.abs(A0) <= 1e-12 * np.abs(fb))] = 0.0
        return A0, dde.delays, bu, c

    def loop(self, branch=None, **overrides):
        """The open loop broken at the controller.

        Loop-form models: ``delaystab.frequency.DelayedLoop(G, tau0)`` with G of
        ``open_loop_rational``.  ``ehs-valve-delay`` (spool form) / ``ehs-two-delays`` (delay inside
        the plant): ``delaystab.frequency.DDELoop`` of ``open_loop_dde`` (``loop_form`` stays False:
        the characteristic function is not 1 + k G1(s) e^{-s tau0}).

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        DelayedLoop or DDELoop
        """
        from ..frequency import DDELoop, DelayedLoop  # lazy: frequency is an analysis layer above models
        if not self.loop_form:
            A0, delays, bu, c = self.open_loop_dde(branch=branch, **overrides)
            return DDELoop(A0, delays, bu, c, 0.0, 0.0, name=self.name)
        G = self.open_loop_rational(branch=branch, **overrides)
        return DelayedLoop(G, self.resolve(**overrides)["tau0"])

    def reference_input(self, branch=None, **overrides) -> tuple:
        """Linearised forcing: x'(t) = ... + sum_j b_j r(t - d_j), r the input's deviation.

        Parameters
        ----------
        branch : {None, +1, -1}
            Valve branch.
        **overrides : float
            Parameter values by name.

        Returns
        -------
        tuple of (float, ndarray)
        """
        p, op, bb = self._resolve_branch(branch, overrides)
        v = self.variant
        n = len(op["x"])
        bvec = np.zeros(n)
        if v.valve == "lever":
            x, own = self._branch_state(p, op, bb)
            Q3a, _, Q4a, _ = flow_partials(p, x[2], x[3], op["a"] if own else 0.0, bb, null_leakage_coefficient(p))
            g = p["ks"] * self._gain(p)
            bvec[2] = g * p["B"] / (p["V"] + p["S"] * x[0]) * Q3a
            bvec[3] = g * p["B"] / (p["V"] - p["S"] * x[0]) * Q4a
            return ((p["tau0"], bvec),)
        bvec[4] = p["kSV"] * self._gain(p) / p["tauSV"]
        return (((p["tau0"] if v.delay == "control" else 0.0), bvec),)

def _reduce_mean_pressure(A0, delays, name):
    """Drop ps = x3 + x4 when no other state depends on it (exact); return reduced matrices."""
    n = A0.shape[0]
    T = np.eye(n)
    T[2:4, 2:4] = [[0.5, 0.5], [-0.5, 0.5]]     # x3 = (pL + ps)/2, x4 = (ps - pL)/2
    Ti = np.eye(n)
    Ti[2:4, 2:4] = [[1.0, -1.0], [1.0, 1.0]]    # pL = x3 - x4, ps = x3 + x4
    mats = [A0] + [A for _, A in delays]
    tr = [Ti @ A @ T for A in mats]
    keep = [i for i in range(n) if i != 3]
    scale = max(np.abs(A).max() for A in tr)
    for A in tr:
        col = A[keep, 3]
        if np.any(np.abs(col) > 1e-13 * scale):
            raise ValueError(f"model {name!r}: the reduced (load-pressure) form is exact only when the mean "
                             "pressure x3 + x4 does not act on the other states (ideal valve at null, or a "
                             "centred symmetric operating point); use form='full' here")
    removed = []
    if all(A[3, 3] == 0 for A in tr[1:]):
        removed.append(float(tr[0][3, 3]))
    else:  # pragma: no cover - the hydraulic models have no delayed pressure self-coupling
        removed.append(None)
    red = [A[np.ix_(keep, keep)] for A in tr]
    return red[0], [(t, A) for (t, _), A in zip(delays, red[1:])], removed
