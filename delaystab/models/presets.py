r"""Named parameter sets of the hydraulic servo models: ``bare`` (the rod alone) and ``aileron``.

``bare`` is the actuator of the Politecnico di Torino aileron model [P1] with nothing attached
(rod mass 11.3 kg, no spring): the data of delaystab 0.1.0, kept so that its numbers are
reproducible.  Its hydraulic natural frequency (2867 rad/s) is so high that the 5-state loop is
"the primary model plus the valve lag" by construction.

``aileron`` is the same actuator driving the surface it was sized for, with every number consistent:

* inertia referred to the piston: m = J/Bl^2 + m_rod = 177/0.155^2 + 11.31 = 7378.6 kg [P1: surface
  inertia J = 177 kg m^2, maximum lever arm Bl = 0.155 m, rod mass];
* stroke x1max = (L1 + L2)/2 = 72.35 mm [P1: half strokes 59.9 and 84.8 mm];
* stall force: [P1] states 180 kN (pa S = 196.4 kN at the supply-return difference 34.4 MPa);
  by the actuator sizing rule "stall force 30 % above the required force" [M500] the hinge force
  the actuator may be asked to hold is 180/1.3 = 138.5 kN, i.e. a hinge moment of
  138.5 kN x 0.155 m = 21.5 kN m;
* aerodynamic spring: the hinge moment grows linearly with deflection and reaches that design
  moment at full stroke, k_spring = F_hinge / x1max = 1.914e6 N/m;
* servovalve: time constant 2 ms (flight-control servovalves 1-3 ms; the selection rule of [M500]
  puts the valve's 90-degree phase point at >= 3 x the load resonance, here >= 336 rad/s, i.e.
  tauSV <= 3 ms), radial clearance 6 um [P1: Moog series-30 spool radial gap].

The hinge moment 70 kN m at a 0.15 m arm of [P3] (467 kN) belongs to another sizing case: this
actuator's stall force could not hold it, so it is not used.  The surface's structural attachment
(P1: mount and cross stiffness 1.25e7 and 1.87e7 N/m, the 9.2 Hz mode its controller notches) is
not modelled: the surface is rigid here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["Preset", "PRESETS", "preset_table", "DEFAULT_PRESET", "INTENDED_DEFAULT"]

#: the data of the Politecnico di Torino aileron [P1] that the presets are built from
J_SURFACE = 177.0            # kg m^2, surface inertia
LEVER_ARM = 0.155            # m, maximum leverage arm Bl
ROD_MASS = 11.31349          # kg
STROKE = 0.5 * (0.0599 + 0.0848)   # m, half of the total stroke (centred piston)
STALL_FORCE_P1 = 180e3       # N, "maximum force" of the P1 actuator
STALL_MARGIN = 1.3           # [M500]: stall force 30 % above the required force
HINGE_FORCE = STALL_FORCE_P1 / STALL_MARGIN
HINGE_MOMENT = HINGE_FORCE * LEVER_ARM


def _alpha(tauSV: float) -> float:
    """alpha of (6): tau_e = alpha tauSV is the phase-equivalent delay atan(w tauSV)/w of the first-order
    servovalve at the primary loop's crossover w = k (k of (10) at the shipped data)."""
    from ._params import load_defaults
    from .physics import velocity_gain
    d = {k: v["value"] for k, v in load_defaults()["parameters"].items()}
    k = d["kT"] * d["kA"] * d["kSV"] * velocity_gain(d)
    return math.atan(k * tauSV) / (k * tauSV)


@dataclass(frozen=True)
class Preset:
    """A named parameter set: values that replace a model's defaults, with their sources.

    Parameters
    ----------
    name : str
        ``"bare"`` or ``"aileron"``.
    title : str
        One line for reports.
    description : str
        What the set describes (a sentence for ``model.assumptions()``).
    values : dict
        ``{parameter: value}`` (SI) replacing the model defaults (only those the model has).
    sources : dict
        ``{parameter: source key}`` (keys of the shipped bibliography).
    notes : dict
        ``{parameter: note}``.
    facts : dict
        Quantities that are not model parameters but make the set consistent (hinge moment,
        stall force, lever arm, ...), SI.
    """

    name: str
    title: str
    description: str
    values: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)
    facts: dict = field(default_factory=dict)

    def for_model(self, names) -> dict:
        """The values of this preset that a model with parameters ``names`` takes.

        Parameters
        ----------
        names : iterable of str
            The model's parameter names.

        Returns
        -------
        dict
        """
        have = set(names)
        return {k: v for k, v in self.values.items() if k in have}

    def to_dict(self) -> dict:
        """Plain data (name, title, description, values, sources, notes, facts).

        Returns
        -------
        dict
        """
        return {"name": self.name, "title": self.title, "description": self.description,
                "values": dict(self.values), "sources": dict(self.sources), "notes": dict(self.notes),
                "facts": dict(self.facts)}


BARE = Preset(
    "bare", "bare actuator rod (no surface attached)",
    "preset 'bare': the actuator rod alone (m = 11.3 kg, no aerodynamic spring, tauSV = 5 ms, "
    "sigma_r = 5 um) -- the data of delaystab 0.1.0; the hydraulic resonance (2867 rad/s) is far "
    "above the position loop",
    values={"m": ROD_MASS, "k_spring": 0.0, "tauSV": 0.005, "sigma_r": 5e-6, "x1max": STROKE,
            "alpha": _alpha(0.005)},
    sources={"m": "P1", "k_spring": "A", "tauSV": "A", "sigma_r": "P3", "x1max": "P1", "alpha": "D"},
    notes={"m": "rod mass Mrod_la (no surface attached)",
           "k_spring": "no aerodynamic spring (the rod alone)",
           "tauSV": "first-order servovalve lag; 5 ms assumed in 0.1.0 (slow for a flight-control valve: "
                    "1-3 ms typical, see the 'aileron' preset)",
           "sigma_r": "radial clearance spool-sleeve 5e-3 mm [P3]",
           "x1max": "stroke (L1 + L2)/2 = 72.35 mm of the P1 actuator, centred piston",
           "alpha": "alpha of (6) = atan(k tauSV)/(k tauSV): the first-order valve lag's phase-equivalent delay at "
                    "the crossover w = k (0.1.0 used 1)"},
    facts={})

AILERON = Preset(
    "aileron", "aileron surface on the P1 actuator (inertia, aerodynamic spring, stroke consistent)",
    "preset 'aileron': the P1 actuator driving its aileron -- inertia J/Bl^2 + rod = 7378.6 kg, "
    f"aerodynamic spring {HINGE_FORCE / STROKE:.4g} N/m (design hinge moment {HINGE_MOMENT / 1e3:.3g} kN m "
    f"at full stroke), stall force >= {STALL_MARGIN:g} x hinge force, tauSV = 2 ms, sigma_r = 6 um; the "
    "surface is rigid (no structural mode)",
    values={"m": J_SURFACE / LEVER_ARM ** 2 + ROD_MASS, "k_spring": HINGE_FORCE / STROKE, "tauSV": 0.002,
            "sigma_r": 6e-6, "x1max": STROKE, "alpha": _alpha(0.002)},
    sources={"m": "P1", "k_spring": "P1/M500", "tauSV": "M500/A", "sigma_r": "P1", "x1max": "P1", "alpha": "D"},
    notes={"m": f"J/Bl^2 + Mrod = {J_SURFACE:g}/{LEVER_ARM:g}^2 + {ROD_MASS:g} kg: surface inertia referred "
                "to the piston [P1]",
           "k_spring": (f"aerodynamic spring referred to the piston: the design hinge force {HINGE_FORCE / 1e3:.4g} kN "
                        f"(= P1 stall force 180 kN / 1.3 [M500]; hinge moment {HINGE_MOMENT / 1e3:.4g} kN m at "
                        f"Bl = {LEVER_ARM:g} m) reached at full stroke {STROKE * 1e3:.2f} mm"),
           "tauSV": ("first-order servovalve lag 2 ms: flight-control servovalves have 1-3 ms; [M500] asks the "
                     "valve's 90-degree phase point >= 3 x the load resonance (112 rad/s here), i.e. <= 3 ms"),
           "sigma_r": "spool radial gap hr_sv = 6e-3 mm of the P1 servovalve (Moog series 30)",
           "x1max": "stroke (L1 + L2)/2 = 72.35 mm of the P1 actuator, centred piston",
           "alpha": "alpha of (6) = atan(k tauSV)/(k tauSV): the first-order valve lag's phase-equivalent delay at "
                    "the crossover w = k"},
    facts={"J": J_SURFACE, "lever_arm": LEVER_ARM, "stall_force_P1": STALL_FORCE_P1,
           "stall_margin": STALL_MARGIN, "hinge_force": HINGE_FORCE, "hinge_moment": HINGE_MOMENT,
           "full_deflection_deg": math.degrees(STROKE / LEVER_ARM)})

#: seal friction of the piston (26) whose curve dips: with vs = 1 mm/s the steepest Stribeck slope
#: 0.65 Fs/vs = 56.6 kN s/m exceeds the viscous f = 16.7 kN s/m (P4's Fc, Fs; vs assumed)
_SEAL = {"vs": 0.001, "v0": 0.0015, "tau_f": 0.001}
_SEAL_SOURCES = {"vs": "A", "v0": "A", "tau_f": "AH94/A"}
_SEAL_NOTES = {
    "vs": "Stribeck velocity of the piston seals, 1 mm/s (the order reported for hydraulic seals; assumed): the "
          "friction curve dips, its steepest slope 0.65 Fs/vs = 56.6 kN s/m exceeds f",
    "v0": "steady sliding at 1.5 vs = 1.5 mm/s: the friction slope there (-24.8 kN s/m) exceeds f, net damping "
          "-8.1 kN s/m, so the friction delay tau_f decides stability (friction_cases() gives vs/sqrt(3))",
    "tau_f": "frictional memory 1 ms [AH94: a few ms], inside a stable window of the rod's oil-column mode"}

SEAL = Preset(
    "seal", "bare actuator rod with seal friction whose curve dips (the friction study of (24)-(26))",
    "preset 'seal': the actuator rod alone (as 'bare') with seal friction Fc = 174 N, Fs = 87 N [P4], "
    "vs = 1 mm/s, sliding at v0 = 1.5 mm/s where the friction curve falls faster than f rises; tau_f = 1 ms",
    values={**BARE.values, **_SEAL}, sources={**BARE.sources, **_SEAL_SOURCES},
    notes={**BARE.notes, **_SEAL_NOTES})

AILERON = Preset(AILERON.name, AILERON.title, AILERON.description + "; seal friction as preset 'seal'",
                 values={**AILERON.values, **_SEAL}, sources={**AILERON.sources, **_SEAL_SOURCES},
                 notes={**AILERON.notes, **_SEAL_NOTES}, facts=AILERON.facts)

PRESETS = {"bare": BARE, "aileron": AILERON, "seal": SEAL}

#: the loaded surface for the servo family; the rod with seal friction for the friction model (on the
#: loaded surface the loop's own resonance, not friction, decides stability)
INTENDED_DEFAULT = {"mhs": "aileron", "ehs": "aileron", "ehs-control-delay": "aileron",
                    "ehs-valve-delay": "aileron", "ehs-two-delays": "seal", "mhs-primary": "aileron",
                    "ehs-primary": "aileron"}
#: the preset each built-in model uses when none is given (issue 12: the loaded aileron actuator an
#: engineer meets; ``preset="bare"`` gives the 0.1.0 rod numbers)
DEFAULT_PRESET = dict(INTENDED_DEFAULT)


def preset_table(name: str) -> dict:
    """The presets a built-in model offers (every hydraulic and primary model: bare, aileron, seal).

    Parameters
    ----------
    name : str
        A built-in model name.

    Returns
    -------
    dict
        ``{preset name: Preset}``.
    """
    return dict(PRESETS)
