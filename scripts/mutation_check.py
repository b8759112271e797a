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
    Mutation("coriolis-sign", "the sign of the ω × Hθ̇ term in the Newton–Euler pass",
             "src/soarobot/kinematics.py", r"u, c = cross\(w, cross\(w, l\)\), cross\(w, x\)",
             "u, c = cross(w, cross(w, l)), cross(x, w)", 1,
             ("tests/test_core_pinocchio.py::test_example_robot_data_arm_matches_pinocchio",
              "tests/test_core_identities.py::test_operator_form_equals_recursions")),
    Mutation("mass-matrix-armature", "armature dropped from 𝓜 (composite bodies)",
             "src/soarobot/dynamics.py", r"(Mq\[k, k\] = dot\(h_k, f_ang\)) \+ _armature\(L, k\)", r"\1", 1,
             ("tests/test_core_pinocchio.py::test_armature_matches_pinocchio",
              "tests/test_core_identities.py::test_operator_form_equals_recursions")),
    Mutation("ctc-kv-10", "computed torque's default K_v 20 → 10",
             "src/soarobot/control.py", r"(class ComputedTorque\b[\s\S]*?def __init__\([^)]*?Kv=)20\.0", r"\g<1>10.0", 1,
             ("tests/test_control.py::test_computed_torque_is_eq_4_13",
              "tests/test_simulation.py::test_computed_torque_error_obeys_the_documented_gains")),
    Mutation("urdf-ixx-iyy", "Ixx and Iyy swapped when the URDF is read",
             "src/soarobot/chain.py",
             r'I = np\.array\(\[\[v\["ixx"\], v\["ixy"\], v\["ixz"\]\], \[v\["ixy"\], v\["iyy"\]',
             'I = np.array([[v["iyy"], v["ixy"], v["ixz"]], [v["ixy"], v["ixx"]', 1, ("tests/test_core_pinocchio.py::test_example_robot_data_arm_matches_pinocchio",)),
    Mutation("craig-update-sign", "the sign of Craig's update (eq. 5.25) flipped",
             "src/soarobot/control.py",
             r"(def _craig_step_in\b[\s\S]*?)v\[i\] = P2 \* \(q_des\[i\] - q\[i\]\) \+ P3 \* \(qd_des\[i\] - qd\[i\]\)",
             r"\1v[i] = -(P2 * (q_des[i] - q[i]) + P3 * (qd_des[i] - qd[i]))", 1,
             ("tests/test_control.py::test_craig_update_is_eq_5_25_then_torque_eq_5_24",)),
    # -- survived (or were caught only by accident) before issue 20 --
    Mutation("study-ratio-whole-run", "the study's ÷ CTC (2nd half) column from the whole-run RMS",
             "src/soarobot/study/summary.py", r'_ratio\(row\["joint_rms_deg"\], ref\["joint_rms_deg"\]\)',
             '_ratio(row["joint_rms_whole_run_deg"], ref["joint_rms_whole_run_deg"])', 1,
             ("tests/test_study_thesis.py::test_ratio_columns_are_recomputed_from_the_records",
              "tests/test_study_thesis.py::test_summary_numbers_come_from_the_runs")),
    Mutation("rms-second-half-whole-run", "rms_second_half computed over the whole run",
             "src/soarobot/simulation.py", r'"rms_second_half": float\(_rms\(eh\.ravel\(\)\)\)',
             '"rms_second_half": float(_rms(e.ravel()))', 1,
             ("tests/test_simulation.py::test_metrics_are_consistent_with_the_record",
              "tests/test_study_thesis.py::test_ratio_columns_are_recomputed_from_the_records")),
    Mutation("kinetic-energy-armature", "the armature term dropped from the kinetic energy",
             "src/soarobot/dynamics.py", r"(return 0\.5 \* float\(V @ ops\.M @ V\)) \+ 0\.5 \* float\(chain\.armature @ "
             r"\(np\.asarray\(qd\) \*\* 2\)\)", r"\1", 1,
             ("tests/test_core_identities.py::test_kinetic_energy",)),
    Mutation("filter-cutoff-2pi", "the measurement filter's cutoff wrong by 2π (100 Hz acting as 16 Hz)",
             "src/soarobot/plant.py", r"math\.exp\(-2\.0 \* math\.pi \* self\.filter_cutoff \* self\.control_dt\)",
             "math.exp(-self.filter_cutoff * self.control_dt)", 1,
             ("tests/test_plant.py::test_filtered_acceleration_has_the_step_response_of_its_cutoff",
              "tests/test_plant.py::test_filtered_finite_differences_follow_the_true_acceleration")),
    Mutation("ctc-kv-25", "computed torque's default K_v 20 → 25, checked by closed-loop outcomes only",
             "src/soarobot/control.py", r"(class ComputedTorque\b[\s\S]*?def __init__\([^)]*?Kv=)20\.0", r"\g<1>25.0", 1,
             ("tests/test_simulation.py::test_computed_torque_error_obeys_the_documented_gains",
              "tests/test_simulation.py::test_computed_torque_floor_is_the_error_dynamics_driven_by_the_hold",
              "tests/test_simulation.py::test_computed_torque_exact_model_floor_is_the_zero_order_hold")),
]


def apply(m: Mutation, root: Path) -> str:
    """Edit the copy at ``root``; returns the original text of the file."""
    path = root / m.file
    if not path.is_file():
        raise SystemExit(f"mutation {m.name}: {m.file} does not exist; update MUTATIONS in {__file__}")
    text = path.read_text()
    new, count = re.subn(m.pattern, m.replacement, text)
    if count != m.count:
        raise SystemExit(f"mutation {m.name}: pattern {m.pattern!r} found {count} times in {m.file}, expected "
                         f"{m.count}; the code has moved: update MUTATIONS in {__file__}")
    path.write_text(new)
    return text


def run_tests(root: Path, tests, cache: Path) -> tuple[set, str]:
    """Run the tests on the copy; returns the node ids that failed or errored, and pytest's last line."""
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    env.pop("PYTEST_ADDOPTS", None)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE", "--tb=no",
                           *tests], cwd=root, env=env, capture_output=True, text=True)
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
    print(f"\n{len(chosen) - len(survived)} of {len(chosen)} mutations caught"
          + (f"; survived: {', '.join(survived)}" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
