"""Mutation check of the test suite: apply deliberate bugs to a copy of the project, one at a time, run the tests
aimed at each, and print which tests caught it.

    python scripts/mutation_check.py                 # every mutation in MUTATIONS
    python scripts/mutation_check.py filter-cutoff-2pi ctc-kv-25
    python scripts/mutation_check.py --check         # only check that every pattern is still found

The project (src/, tests/, pyproject.toml, models/) is copied to a temporary folder; each mutation edits that
copy, runs ``pytest`` on its tests with PYTHONPATH pointing at the copy's src/ and a fresh NUMBA_CACHE_DIR (numba
does not notice that a compiled kernel inlined a function whose source changed, so a shared cache could run
the unmutated code), then restores the file. First the same tests run on the unmutated copy: they must pass,
or "caught" would mean nothing. Not part of CI: it takes minutes (every mutation compiles the kernels again).

A mutation is located by a code pattern (a regular expression) in one file; when the pattern is not found,
or not the expected number of times, the script stops with an error naming it: the code has moved, update
the pattern in MUTATIONS below. Exit status: 0 when every mutation is caught, 1 when one survives, 2 on an
error.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPY = ("src", "tests", "models", "pyproject.toml")
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", ".pytest_cache")


@dataclass(frozen=True)
class Mutation:
    name: str
    what: str  # the bug, in words
    file: str  # relative to the project root
    pattern: str  # regular expression; every match is replaced
    replacement: str  # re.sub replacement
    count: int  # how many matches the pattern must have
    tests: tuple  # pytest node ids aimed at the bug


# One table: when the code moves, update a pattern here.
MUTATIONS = [
    # -- caught by the suite before issue 20 --
    Mutation(
        "coriolis-sign",
        "the sign of the ω × Hθ̇ term in the Newton–Euler pass",
        "src/soarobot/recursions/kinematics.py",
        r"u, c = cross\(w, cross\(w, l\)\), cross\(w, x\)",
        "u, c = cross(w, cross(w, l)), cross(x, w)",
        1,
        (
            "tests/test_core_pinocchio.py::test_example_robot_data_arm_matches_pinocchio",
            "tests/test_core_identities.py::test_operator_form_equals_recursions",
        ),
    ),
    Mutation(
        "mass-matrix-armature",
        "armature dropped from 𝓜 (composite bodies)",
        "src/soarobot/recursions/dynamics.py",
        r"(Mq\[k, k\] = dot\(h_k, f_ang\)) \+ _armature\(L, k\)",
        r"\1",
        1,
        (
            "tests/test_core_pinocchio.py::test_armature_matches_pinocchio",
            "tests/test_core_identities.py::test_operator_form_equals_recursions",
        ),
    ),
    Mutation(
        "ctc-kv-10",
        "computed torque's default K_v 20 → 10",
        "src/soarobot/control/ctc.py",
        r"(class ComputedTorque\b[\s\S]*?def __init__\([^)]*?Kv=)20\.0",
        r"\g<1>10.0",
        1,
        (
            "tests/test_control.py::test_computed_torque_is_eq_4_13",
            "tests/test_simulation.py::test_computed_torque_error_obeys_the_documented_gains",
        ),
    ),
    Mutation(
        "urdf-ixx-iyy",
        "Ixx and Iyy swapped when the URDF is read",
        "src/soarobot/model/chain.py",
        r'\[\[v\["ixx"\], v\["ixy"\], v\["ixz"\]\], \[v\["ixy"\], v\["iyy"\]',
        '[[v["iyy"], v["ixy"], v["ixz"]], [v["ixy"], v["ixx"]',
        1,
        ("tests/test_core_pinocchio.py::test_example_robot_data_arm_matches_pinocchio",),
    ),
    Mutation(
        "craig-update-sign",
        "the sign of Craig's update (eq. 5.25) flipped",
        "src/soarobot/control/craig.py",
        r"(def step\b[\s\S]*?)v\[i\] = s\.P2 \* \(q_des\[i\] - q\[i\]\) \+ s\.P3 \* \(qd_des\[i\] - qd\[i\]\)",
        r"\1v[i] = -(s.P2 * (q_des[i] - q[i]) + s.P3 * (qd_des[i] - qd[i]))",
        1,
        ("tests/test_control.py::test_craig_update_is_eq_5_25_then_torque_eq_5_24",),
    ),
    # -- survived (or were caught only by accident) before issue 20 --
    Mutation(
        "study-ratio-whole-run",
        "the study's ÷ CTC (2nd half) column from the whole-run RMS",
        "src/soarobot/study/summary.py",
        r'_ratio\(row\["joint_rms_deg"\], ref\["joint_rms_deg"\]\)',
        '_ratio(row["joint_rms_whole_run_deg"], ref["joint_rms_whole_run_deg"])',
        1,
        (
            "tests/test_study_thesis.py::test_ratio_columns_are_recomputed_from_the_records",
            "tests/test_study_thesis.py::test_summary_numbers_come_from_the_runs",
        ),
    ),
    Mutation(
        "rms-second-half-whole-run",
        "rms_second_half computed over the whole run",
        "src/soarobot/simulation/simulator.py",
        r'"rms_second_half": float\(_rms\(eh\.ravel\(\)\)\)',
        '"rms_second_half": float(_rms(e.ravel()))',
        1,
        (
            "tests/test_simulation.py::test_metrics_are_consistent_with_the_record",
            "tests/test_study_thesis.py::test_ratio_columns_are_recomputed_from_the_records",
        ),
    ),
    Mutation(
        "kinetic-energy-armature",
        "the armature term dropped from the kinetic energy",
        "src/soarobot/recursions/dynamics.py",
        r"(return 0\.5 \* float\(V @ ops\.M @ V\)) \+ 0\.5 \* float\(chain\.armature @ "
        r"\(np\.asarray\(qd\) ?\*\* ?2\)\)",
        r"\1",
        1,
        ("tests/test_core_identities.py::test_kinetic_energy",),
    ),
    Mutation(
        "filter-cutoff-2pi",
        "the measurement filter's cutoff wrong by 2π (100 Hz acting as 16 Hz)",
        "src/soarobot/plant/base.py",
        r"math\.exp\(-2\.0 \* math\.pi \* self\.filter_cutoff \* self\.control_dt\)",
        "math.exp(-self.filter_cutoff * self.control_dt)",
        1,
        (
            "tests/test_plant.py::test_filtered_acceleration_has_the_step_response_of_its_cutoff",
            "tests/test_plant.py::test_filtered_finite_differences_follow_the_true_acceleration",
        ),
    ),
    Mutation(
        "ctc-kv-25",
        "computed torque's default K_v 20 → 25, checked by closed-loop outcomes only",
        "src/soarobot/control/ctc.py",
        r"(class ComputedTorque\b[\s\S]*?def __init__\([^)]*?Kv=)20\.0",
        r"\g<1>25.0",
        1,
        (
            "tests/test_simulation.py::test_computed_torque_error_obeys_the_documented_gains",
            "tests/test_simulation.py::test_computed_torque_floor_is_the_error_dynamics_driven_by_the_hold",
            "tests/test_simulation.py::test_computed_torque_exact_model_floor_is_the_zero_order_hold",
        ),
    ),
    # -- issue 33: the newer code (uncertainty laws, identification, sweep, study, export), each caught by a test
    # that states the formula or the round trip independently (tests/test_formulas_*.py, test_shipped_files.py,
    # test_edges_roundtrip.py) --
    Mutation(
        "barrier-metric-dropped",
        "the log-det barrier's Hessian left out of the bodies' natural-gradient step",
        "src/soarobot/control/adaptive.py",
        r"d = np\.linalg\.solve\(H_ref \+ kappa \* H, w\) \* rate",
        "d = np.linalg.solve(H_ref, w) * rate",
        1,
        ("tests/test_formulas_adaptive.py::test_barrier_step_is_the_natural_gradient_step_of_the_docstring",),
    ),
    Mutation(
        "barrier-halving-0.6",
        "the fraction-to-the-boundary rule shortens a step by 0.6 instead of halving it",
        "src/soarobot/control/adaptive.py",
        r"        d \*= 0\.5\n",
        "        d *= 0.6\n",
        1,
        ("tests/test_formulas_adaptive.py::test_barrier_step_halves_until_the_smallest_eigenvalue_keeps_its_share",),
    ),
    Mutation(
        "logdet-metric-transposed",
        "the log-det metric as tr(J⁻¹E_i (J⁻¹E_j)ᵀ) instead of tr(J⁻¹E_i J⁻¹E_j)",
        "src/soarobot/control/adaptive.py",
        r'return np\.einsum\("iac,jca->ij", X, X\)',
        'return np.einsum("iac,jac->ij", X, X)',
        1,
        ("tests/test_formulas_adaptive.py::test_logdet_metric_is_the_hessian_of_minus_log_det",),
    ),
    Mutation(
        "slotine-full-qdd-r-from-e",
        "Slotine–Li's q̈_r = q̈_des + Λe instead of q̈_des + Λė (full-vector law)",
        "src/soarobot/control/adaptive.py",
        r"qd_r, qdd_r = qd_des \+ lam \* e, qdd_des \+ lam \* ed",
        "qd_r, qdd_r = qd_des + lam * e, qdd_des + lam * e",
        1,
        ("tests/test_formulas_adaptive.py::test_slotine_li_full_torque_is_the_inverse_dynamics_of_the_estimate",),
    ),
    Mutation(
        "freeze-saturated-ignored",
        "the full-vector laws update after a saturated period too",
        "src/soarobot/control/adaptive.py",
        r"if self\.gamma == 0 or \(self\.saturation == \"freeze\" and self\.saturated\.any\(\)\):",
        "if self.gamma == 0:",
        1,
        ("tests/test_formulas_adaptive.py::test_slotine_li_full_freezes_after_a_saturated_period",),
    ),
    Mutation(
        "friction-step-scale-not-squared",
        "the friction update scaled by f₀ instead of f₀²",
        "src/soarobot/control/adaptive.py",
        r"self\.friction_scale ?\*\* ?2 \* w\[fs\]",
        "self.friction_scale * w[fs]",
        1,
        (
            "tests/test_formulas_adaptive.py::test_slotine_li_full_one_period_update_written_out",
            "tests/test_formulas_adaptive.py::test_craig_full_mass_matrix_torque_and_update_written_out",
        ),
    ),
    Mutation(
        "friction-projection-abs",
        "the friction estimates reflected at 0 (|F̂ + step|) instead of clipped",
        "src/soarobot/control/adaptive.py",
        r"np\.maximum\(self\.pi_hat\[fs\] \+ step, 0\.0\)",
        "np.abs(self.pi_hat[fs] + step)",
        1,
        ("tests/test_formulas_adaptive.py::test_slotine_li_full_one_period_update_written_out",),
    ),
    Mutation(
        "craig-full-P3-as-P2",
        "Craig's full-vector update driven by P₂ (e + ė) instead of P₂ e + P₃ ė",
        "src/soarobot/control/adaptive.py",
        r"self\.P2 \* e \+ self\.P3 \* ed",
        "self.P2 * e + self.P2 * ed",
        1,
        ("tests/test_formulas_adaptive.py::test_craig_full_mass_matrix_torque_and_update_written_out",),
    ),
    Mutation(
        "friction-factor-inverted",
        "per_group's friction factor λ_f / λ instead of λ / λ_f",
        "src/soarobot/control/adaptive.py",
        r"controller\.friction_factor = top / top_f",
        "controller.friction_factor = top_f / top",
        1,
        ("tests/test_formulas_adaptive.py::test_full_vector_rule_and_friction_factor_from_their_definition",),
    ),
    Mutation(
        "metric-scale-friction-not-squared",
        "the rule's friction block of S as diag(f₀) instead of diag(f₀²)",
        "src/soarobot/control/adaptive.py",
        r"blocks\.append\(np\.diag\(self\.friction_scale ?\*\* ?2\)\)",
        "blocks.append(np.diag(self.friction_scale))",
        1,
        ("tests/test_formulas_adaptive.py::test_full_vector_rule_and_friction_factor_from_their_definition",),
    ),
    Mutation(
        "rated-load-kv-omega",
        "the rated-load gains' K_v = ω m_j/m̂_j instead of 2ω m_j/m̂_j",
        "src/soarobot/control/adaptive.py",
        r'"Kv": 2 \* omega \* r',
        '"Kv": omega * r',
        1,
        ("tests/test_formulas_adaptive.py::test_rated_load_gains_are_the_double_pole_of_the_loaded_joint_inertia",),
    ),
    Mutation(
        "gain-rule-scale-not-squared",
        "the study's gain rule Γ_k ∝ m_k instead of m_k²",
        "src/soarobot/control/gains.py",
        r"gamma = scale \* scale / \(time_constant \* lam\)",
        "gamma = scale / (time_constant * lam)",
        1,
        (
            "tests/test_formulas_adaptive.py::test_study_rule_for_slotine_li_from_its_definition",
            "tests/test_formulas_adaptive.py::test_study_rule_for_craig_from_its_definition",
        ),
    ),
    Mutation(
        "gain-rule-slotine-kd-times",
        "the Slotine–Li excitation ⟨Yᵀ K_D Y⟩ instead of ⟨Yᵀ K_D⁻¹ Y⟩",
        "src/soarobot/control/gains.py",
        r"R \+= Y\.T @ \(Y / kd\[:, None\]\)",
        "R += Y.T @ (Y * kd[:, None])",
        1,
        ("tests/test_formulas_adaptive.py::test_study_rule_for_slotine_li_from_its_definition",),
    ),
    Mutation(
        "gain-rule-craig-P2-dropped",
        "Craig's excitation without its factor P₂ = 1/4",
        "src/soarobot/control/gains.py",
        r"R \+= controller\.P2 \* x\.T @ \(x / kp\[:, None\]\)",
        "R += x.T @ (x / kp[:, None])",
        1,
        ("tests/test_formulas_adaptive.py::test_study_rule_for_craig_from_its_definition",),
    ),
    Mutation(
        "gain-rule-rank-one-norm",
        "eq. 5.27's rank-one regressor divided by ‖φ̂₀‖ instead of ‖φ̂₀‖²",
        "src/soarobot/control/gains.py",
        r"np\.outer\(w @ phi0, phi0\) / \(phi0 @ phi0\)",
        "np.outer(w @ phi0, phi0) / np.sqrt(phi0 @ phi0)",
        1,
        ("tests/test_formulas_adaptive.py::test_study_rule_for_craig_from_its_definition",),
    ),
    Mutation(
        "assumed-viscous-times-speed",
        "the assumed viscous friction × the maximum speed instead of ÷ it",
        "src/soarobot/plant/uncertainty.py",
        r"return viscous_share \* lim / vel, coulomb_share \* lim",
        "return viscous_share * lim * vel, coulomb_share * lim",
        1,
        ("tests/test_formulas_adaptive.py::test_assumed_friction_by_hand",),
    ),
    Mutation(
        "csv-split-one-late",
        "the CSV's held-out part starts one row late",
        "src/soarobot/identification/run.py",
        r"split = int\(len\(rec\.time\) \* \(1 - VALIDATION_SHARE\)\)",
        "split = int(len(rec.time) * (1 - VALIDATION_SHARE)) + 1",
        1,
        ("tests/test_formulas_identification.py::test_a_csv_is_split_at_its_last_quarter_row_for_row",),
    ),
    Mutation(
        "base-error-over-estimate",
        "the base-parameter error relative to the estimate, |β̂ − β| / |β̂|, instead of the truth",
        "src/soarobot/identification/report.py",
        r"np\.abs\(np\.asarray\(b\) - beta_true\) / np\.abs\(beta_true\)",
        "np.abs(np.asarray(b) - beta_true) / np.abs(np.asarray(b))",
        1,
        ("tests/test_formulas_identification.py::test_base_parameter_errors_against_the_true_robot",),
    ),
    Mutation(
        "base-error-negligible-included",
        "the medians and maxima of the relative error over every parameter of the group, the negligible ones included",
        "src/soarobot/identification/report.py",
        r"sig = significant & \(group == g\)",
        "sig = group == g",
        1,
        ("tests/test_formulas_identification.py::test_base_parameter_errors_against_the_true_robot",),
    ),
    Mutation(
        "identify-cutoff-ignored",
        "identify's --cutoff ignored (the 10 Hz default used)",
        "src/soarobot/identification/run.py",
        r"cut = DEFAULT_CUTOFF if cutoff is None else float\(cutoff\)",
        "cut = DEFAULT_CUTOFF",
        1,
        ("tests/test_formulas_identification.py::test_a_csv_is_split_at_its_last_quarter_row_for_row",),
    ),
    Mutation(
        "payload-error-over-estimate",
        "the payload's mass error relative to the estimate, not the truth",
        "src/soarobot/identification/run.py",
        r'res\["mass_error_relative"\] = \(est\.mass - m\) / m',
        'res["mass_error_relative"] = (est.mass - m) / est.mass',
        1,
        ("tests/test_formulas_identification.py::test_payload_command_reports_against_the_rated_payload",),
    ),
    Mutation(
        "base-error-worst-absolute",
        "the worst base parameter of a group named by the absolute error",
        "src/soarobot/identification/report.py",
        r'"relative_error": _stats\(rel\[k\]\[idx_s\], \[names\[i\] for i in idx_s\]\),',
        '"relative_error": {**_stats(rel[k][idx_s], [names[i] for i in idx_s]), **({"worst": '
        "names[idx_s[int(np.argmax(np.abs(np.asarray(fits[k])[idx_s] - beta_true[idx_s])))]]} if idx_s.size "
        "else {})},",
        1,
        ("tests/test_formulas_identification.py::test_base_parameter_errors_against_the_true_robot",),
    ),
    Mutation(
        "validation-relative-to-peak",
        "the validation error relative to the peak torque instead of the RMS",
        "src/soarobot/identification/pipeline.py",
        r"err / np\.maximum\(rms_tau, 1e-12\)",
        "err / np.maximum(np.abs(rec.tau).max(axis=0), 1e-12)",
        1,
        ("tests/test_formulas_identification.py::test_validation_figures_recomputed_on_the_validation_file",),
    ),
    Mutation(
        "ols-sigma-dof",
        "OLS's residual σ per joint over N samples instead of N − r/n degrees of freedom",
        "src/soarobot/identification/estimate.py",
        r"sigma = np\.sqrt\(ss / np\.maximum\(count \* dof / len\(tau\), 1e-300\)\)",
        "sigma = np.sqrt(ss / np.maximum(count, 1e-300))",
        1,
        ("tests/test_formulas_identification.py::test_least_squares_figures_are_numpys_lstsq_on_the_saved_data",),
    ),
    Mutation(
        "base-map-K-sign",
        "the base map β = π_b − K π_d",
        "src/soarobot/identification/base.py",
        r"E\[:, self\.dependent\] = self\.K",
        "E[:, self.dependent] = -self.K",
        1,
        (
            "tests/test_formulas_identification.py::test_least_squares_figures_are_numpys_lstsq_on_the_saved_data",
            "tests/test_formulas_identification.py::test_validation_figures_recomputed_on_the_validation_file",
        ),
    ),
    Mutation(
        "identified-friction-swapped",
        "the identified model's viscous and Coulomb coefficients swapped",
        "src/soarobot/identification/pipeline.py",
        r"damping=f\[:, 0\], friction=f\[:, 1\]",
        "damping=f[:, 1], friction=f[:, 0]",
        1,
        ("tests/test_edges_roundtrip.py::test_identified_model_files_keep_a_friction_fitted_exactly_zero",),
    ),
    Mutation(
        "toml-damping-friction-swapped",
        "the parameter TOML writes each joint's damping as its friction and back",
        "src/soarobot/identification/output.py",
        r'f"damping = \{_num\(chain\.damping\[k\]\)\}",\n(\s+)f"friction = \{_num\(chain\.friction\[k\]\)\}"',
        r'f"damping = {_num(chain.friction[k])}",\n\1f"friction = {_num(chain.damping[k])}"',
        1,
        ("tests/test_edges_roundtrip.py::test_parameter_toml_round_trip_keeps_zeros_and_the_last_joint",),
    ),
    Mutation(
        "urdf-dynamics-only-with-damping",
        "URDF <dynamics> written only when damping ≠ 0 (a Coulomb-only joint loses its friction)",
        "src/soarobot/recursions/export.py",
        r"if chain\.damping\[k\] or chain\.friction\[k\]:",
        "if chain.damping[k]:",
        1,
        (
            "tests/test_edges_roundtrip.py::test_urdf_keeps_every_joints_friction_even_with_zero_damping",
            "tests/test_edges_roundtrip.py::test_identified_model_files_keep_a_friction_fitted_exactly_zero",
        ),
    ),
    Mutation(
        "mjcf-frictionloss-from-damping",
        "MJCF frictionloss written from the damping",
        "src/soarobot/recursions/export.py",
        r'\("friction", "frictionloss"\)',
        '("damping", "frictionloss")',
        1,
        ("tests/test_edges_roundtrip.py::test_mjcf_joint_terms_reach_mujoco_joint_by_joint",),
    ),
    Mutation(
        "sweep-column-neighbour",
        "a per-joint sweep column from the neighbouring joint (METRIC_1 holding the last joint's value)",
        "src/soarobot/sweep/table.py",
        r"else v\[k\]\n",
        "else v[k - 1]\n",
        1,
        (
            "tests/test_edges_roundtrip.py::test_sweep_table_per_joint_columns_by_name_and_value",
            "tests/test_shipped_files.py::test_shipped_sweep_quick_draw_columns_come_from_its_runs",
        ),
    ),
    Mutation(
        "sweep-ratio-inverted",
        "the sweep's ratio columns computed torque's ÷ the run's",
        "src/soarobot/sweep/table.py",
        r"ratio = v / ref\[draw\]",
        "ratio = ref[draw] / v",
        1,
        ("tests/test_shipped_files.py::test_shipped_sweep_quick_draw_columns_come_from_its_runs",),
    ),
    Mutation(
        "study-per-joint-whole-run",
        "the study summary's per-joint RMS from the whole run",
        "src/soarobot/study/summary.py",
        r'\[x \* DEG for x in m\["joint_rms_second_half"\]\]',
        '[x * DEG for x in m["joint_rms"]]',
        1,
        ("tests/test_shipped_files.py::test_tiny_study_metrics_and_summary_come_from_the_records",),
    ),
    Mutation(
        "quick-pickup-not-moved",
        "--quick leaves a late pick-up where it was (after the run's end)",
        "src/soarobot/study/scenarios.py",
        r"min\(float\(t\), duration / 2\) if quick else float\(t\)",
        "float(t)",
        1,
        (
            "tests/test_shipped_files.py::test_every_study_group_loads_quick_and_passes_the_preflight",
            "tests/test_shipped_files.py::test_tiny_study_runs_what_each_group_says",
        ),
    ),
    Mutation(
        "quick-disturbance-not-scaled",
        "--quick leaves the disturbance times of the 10 s run",
        "src/soarobot/study/scenarios.py",
        r"t\[k\] \* time_scale for k in",
        "t[k] for k in",
        1,
        (
            "tests/test_shipped_files.py::test_every_study_group_loads_quick_and_passes_the_preflight",
            "tests/test_shipped_files.py::test_tiny_study_runs_what_each_group_says",
        ),
    ),
]


def apply(m: Mutation, root: Path) -> str:
    """Edit the copy at ``root``; returns the original text of the file."""
    path = root / m.file
    if not path.is_file():
        raise SystemExit(f"mutation {m.name}: {m.file} does not exist; update MUTATIONS in {__file__}")
    text = path.read_text()
    new, count = re.subn(m.pattern, m.replacement, text)
    if count != m.count:
        raise SystemExit(
            f"mutation {m.name}: pattern {m.pattern!r} found {count} times in {m.file}, expected "
            f"{m.count}; the code has moved: update MUTATIONS in {__file__}"
        )
    path.write_text(new)
    return text


def run_tests(root: Path, tests, cache: Path) -> tuple[set, str]:
    """Run the tests on the copy; returns the node ids that failed or errored, and pytest's last line."""
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    env.pop("PYTEST_ADDOPTS", None)
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE", "--tb=no", *tests],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )
    out = proc.stdout + proc.stderr
    failed = {line.split()[1] for line in out.splitlines() if line.startswith(("FAILED ", "ERROR "))}
    if proc.returncode not in (0, 1):
        raise SystemExit(f"pytest could not run {list(tests)} (exit {proc.returncode}):\n{out[-3000:]}")
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return {f.split("[")[0] for f in failed}, last


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="mutations to apply (default: all)")
    p.add_argument("--check", action="store_true", help="only check that every pattern is found, run nothing")
    args = p.parse_args(argv)
    known = {m.name: m for m in MUTATIONS}
    unknown = [n for n in args.names if n not in known]
    if unknown:
        print(f"unknown mutation(s) {unknown}; known: {list(known)}", file=sys.stderr)
        return 2
    chosen = [known[n] for n in args.names] if args.names else MUTATIONS
    with tempfile.TemporaryDirectory(prefix="soarobot-mutation-") as tmp:
        root = Path(tmp) / "project"
        for name in COPY:
            src = ROOT / name
            if src.is_dir():
                shutil.copytree(src, root / name, ignore=IGNORE)
            elif src.is_file():
                root.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, root / name)
        for m in chosen:  # every pattern is checked before the long runs start
            (root / m.file).write_text(apply(m, root))
        if args.check:
            print(f"all {len(chosen)} patterns found")
            return 0
        tests = sorted({t for m in chosen for t in m.tests})
        t0 = time.time()
        failed, last = run_tests(root, tests, Path(tmp) / "cache-baseline")
        print(f"baseline (no mutation): {last} ({time.time() - t0:.0f} s)", flush=True)
        if failed:
            print(f"the tests fail without a mutation: {sorted(failed)}; fix them first", file=sys.stderr)
            return 2
        survived = []
        for i, m in enumerate(chosen):
            original = apply(m, root)
            t0 = time.time()
            try:
                failed, last = run_tests(root, m.tests, Path(tmp) / f"cache-{i}")
            finally:
                (root / m.file).write_text(original)
            verdict = "CAUGHT" if failed else "SURVIVED"
            if not failed:
                survived.append(m.name)
            print(f"\n{verdict:8s} {m.name}: {m.what} ({m.file}, {time.time() - t0:.0f} s)", flush=True)
            for t in m.tests:
                print(f"    {'fails' if t in failed else 'passes'}  {t}", flush=True)
    print(
        f"\n{len(chosen) - len(survived)} of {len(chosen)} mutations caught"
        + (f"; survived: {', '.join(survived)}" if survived else "")
    )
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
