"""Guard: the public names that users, reports and acceptance checks rely on stay importable.

New names may be added freely; a name listed here may not disappear or move (DESIGN.md §3).
"""
from __future__ import annotations

import importlib

import pytest

import delaystab as ds

TOP = ["BodeResult", "Chart", "DDELoop", "DelayedLoop", "LinearDDE", "Margins", "NonlinearDDE",
       "NyquistResult", "PadeMargins", "QuasiPolynomial", "RootCount", "SimulationResult",
       "Spectrum", "bode", "count_in_disk", "count_roots", "margins", "models", "nyquist",
       "pade_margins", "rightmost", "root_bound", "simulate", "simulate_batch", "spectrum",
       "stability_chart", "stable", "tune", "TuneResult", "design", "critical_delay",
       "CriticalDelay", "sweep", "SweepResult", "worst_case", "critical_delay_sensitivity",
       "DelaySensitivity"]

SUBMODULES = {
    "systems": ["LinearDDE", "NonlinearDDE", "QuasiPolynomial", "det_expansion", "as_dde"],
    "spectrum": ["Spectrum", "balance", "polish", "rightmost", "spectrum", "stable"],
    "certify": ["RootCount", "count_in_disk", "count_roots", "root_bound"],
    "exact": ["Crossing", "CrossingCurve", "hayes_boundary", "hayes_crossing_curves",
              "hayes_region", "hayes_stable", "hayes_xi", "lambertw_branch_pairs",
              "lambertw_roots", "lambertw_roots_mp", "loop_crossing_curves",
              "loop_crossing_delays", "loop_crossing_frequencies", "loop_crossing_gains",
              "loop_static_gain", "loop_unstable_count", "primary_critical_delays",
              "primary_critical_gains", "primary_critical_products", "primary_roots",
              "primary_stable", "primary_unstable_count", "scalar_critical_delays",
              "scalar_unstable_count"],
    "collocation": ["N_MAX", "N_MIN", "chebyshev_nodes", "differentiation_matrix", "eigenvalues",
                    "generator_matrix", "lagrange_row"],
    "charts": ["Chart", "ChartError", "Curve", "Region", "stability_chart", "critical_delay",
               "CriticalDelay"],
    "frequency": ["BodeResult", "DDELoop", "DelayedLoop", "GainCrossovers", "Margins",
                  "NyquistResult", "PadeMargins", "PhaseCrossovers", "bode", "margins", "nyquist",
                  "pade_margins", "PadeRow", "closed_loop_bandwidth", "peak_sensitivity"],
    "simulate": ["DenseSolution", "SimulationError", "SimulationResult", "breaking_points",
                 "simulate", "simulate_batch", "step_input"],
    "validate": ["GrowthFit", "ResponseCharacter", "SmallSignalComparison", "SpectrumComparison",
                 "characterize_response", "compare_small_signal", "compare_with_spectrum",
                 "fit_growth_rate", "generic_history", "check_model", "ModelValidation",
                 "step_metrics", "StepMetrics"],
    "models": ["EXAMPLE_TOML", "HydraulicModel", "Model", "Parameters", "PrimaryModel",
               "TomlModel", "defaults", "get", "load", "names", "null_leakage_coefficient",
               "velocity_gain", "presets", "Preset", "expressions"],
    "design": ["tune", "TuneResult", "worst_abscissa", "WorstCase", "smith_predictor",
               "predictor_feedback", "safe_predictor", "naive_abscissa", "smith_mismatch_family",
               "compensate", "Compensation", "tune_switching", "feedback", "Plant"],
    "sweep": ["sweep", "SweepResult", "binomial_interval", "worst_case", "WorstCase",
              "critical_delay_sensitivity", "DelaySensitivity"],
    "report": ["Equation", "Figure", "KeyValues", "Paragraph", "RESOLUTIONS", "Report",
               "SECTION_TITLES", "Section", "Table", "build_report", "html_string", "pdf_bytes",
               "render_html", "render_pdf", "report_filename", "write_reports"],
}


@pytest.mark.parametrize("name", TOP)
def test_top_level_name(name):
    assert name in ds.__all__, f"delaystab.__all__ lost {name!r}"
    assert getattr(ds, name) is not None


@pytest.mark.parametrize("module", sorted(SUBMODULES))
def test_submodule_names(module):
    mod = importlib.import_module(f"delaystab.{module}")
    missing = [n for n in SUBMODULES[module] if not hasattr(mod, n)]
    assert not missing, f"delaystab.{module} lost {missing}"
    exported = set(getattr(mod, "__all__", ()))
    assert not (set(SUBMODULES[module]) - exported), \
        f"delaystab.{module}.__all__ lost {sorted(set(SUBMODULES[module]) - exported)}"
    for n in exported:
        assert hasattr(mod, n), f"delaystab.{module}.__all__ names {n!r}, which does not exist"


def test_top_level_all_resolves():
    for n in ds.__all__:
        assert hasattr(ds, n), n
