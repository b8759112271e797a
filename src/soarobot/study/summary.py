"""The study's comparison table: per scenario and controller, tracking errors, saturation, mass estimates, and
each controller's error as a ratio of computed torque's."""

from __future__ import annotations

import json
import math
import os
import sys

from ..runs import atomic_open
from .scenarios import CONTROLLER_LABELS, StudyConfig

DEG = 180.0 / math.pi

# (key in a row, column title, format)
COLUMNS = [
    ("joint_rms_deg", "joint RMS (deg)", "{:.3g}"),
    ("joint_rms_second_half_deg", "RMS 2nd half (deg)", "{:.3g}"),
    ("joint_max_deg", "joint max (deg)", "{:.3g}"),
    ("tip_rms_mm", "tip RMS (mm)", "{:.3g}"),
    ("tip_max_mm", "tip max (mm)", "{:.3g}"),
    ("saturated_percent", "saturated (%)", "{:.1f}"),
    ("ratio_to_ctc", "÷ CTC (2nd half)", "{:.2f}"),
    ("mass_error_max_percent", "mass error max (%)", "{:.1f}"),
]


def _row(m: dict) -> dict:
    row = {
        "joint_rms_deg": m["rms"] * DEG, "joint_rms_second_half_deg": m["rms_second_half"] * DEG,
        "joint_max_deg": m["max"] * DEG, "joint_rms_per_joint_deg": [x * DEG for x in m["joint_rms"]],
        "tip_rms_mm": m["tip_position_rms_mm"], "tip_max_mm": m["tip_position_max_mm"],
        "saturated_percent": 100.0 * m["saturated_fraction"], "diverged": m.get("diverged"),
        "wall_time_s": m.get("wall_time_s"), "warnings": m.get("warnings", []),
    }
    if "mass_error_relative" in m:
        row["mass_error_percent"] = [100.0 * x for x in m["mass_error_relative"]]
        row["mass_error_max_percent"] = 100.0 * m["mass_error_relative_max"]
        row["final_masses"] = m["final_masses"]
    return row


def build_summary(config: StudyConfig, metrics: dict) -> dict:
    """Rows per scenario and controller from the runs' metrics, with ratios to computed torque."""
    scenarios, diverged, beats = [], [], {}
    for s in config.scenarios:
        rows = {c: _row(metrics[s.name][c]) for c in s.controllers}
        ref = rows["ctc"]["joint_rms_second_half_deg"]
        for c, row in rows.items():
            row["ratio_to_ctc"] = row["joint_rms_second_half_deg"] / ref if ref > 0 else math.nan
            if row["diverged"]:
                diverged.append(f"{s.name}/{c}")
        if s.mass_factor != 1.0:
            beats[s.name] = {c: rows[c]["ratio_to_ctc"] < 1.0 for c in ("act", "slotine-li") if c in rows}
        scenarios.append({"name": s.name, "thesis": s.thesis, "title": s.title, "trajectory": s.trajectory,
                          "mass_factor": s.mass_factor, "duration": s.duration, "controllers": rows})
    return {"config": config.source, "run": config.run, "scenarios": scenarios, "diverged": diverged,
            "adaptive_beats_ctc": beats}


def _cells(row: dict) -> list[str]:
    out = []
    for key, _, f in COLUMNS:
        v = row.get(key)
        out.append("–" if v is None or (isinstance(v, float) and math.isnan(v)) else f.format(v))
    return out


def markdown(summary: dict) -> str:
    """summary.md: the comparison table, then the per-link mass-estimate errors of the adaptive controllers."""
    head = ["scenario", "§", "controller"] + [t for _, t, _ in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary["scenarios"]:
        for c, row in s["controllers"].items():
            name = f"{s['name']} (diverged)" if row["diverged"] else s["name"]
            lines.append("| " + " | ".join([name, s["thesis"], CONTROLLER_LABELS[c]] + _cells(row)) + " |")
    adaptive = [(s, c, r) for s in summary["scenarios"] for c, r in s["controllers"].items() if "mass_error_percent" in r]
    if adaptive:
        n = len(adaptive[0][2]["mass_error_percent"])
        lines += ["", "Final link-mass estimate error (φ̂ − m)/m, %:", "",
                  "| scenario | controller | " + " | ".join(f"link {k + 1}" for k in range(n)) + " |",
                  "|" + "---|" * (n + 2)]
        for s, c, r in adaptive:
            lines.append(f"| {s['name']} | {CONTROLLER_LABELS[c]} | " +
                         " | ".join(f"{x:+.1f}" for x in r["mass_error_percent"]) + " |")
    return "\n".join(lines) + "\n"


def write_summary(summary: dict, out_dir: str) -> None:
    for name, text in (("summary.json", json.dumps(summary, indent=2, default=float) + "\n"),
                       ("summary.md", markdown(summary))):
        with atomic_open(os.path.join(out_dir, name)) as f:
            f.write(text)


def print_table(summary: dict, file=None) -> None:
    """The comparison table as aligned text."""
    file = file or sys.stdout
    head = ["scenario", "§", "controller"] + [t for _, t, _ in COLUMNS]
    rows = [[s["name"] + (" !" if r["diverged"] else ""), s["thesis"], c] + _cells(r)
            for s in summary["scenarios"] for c, r in s["controllers"].items()]
    widths = [max(len(x) for x in col) for col in zip(head, *rows)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)), file=file)
    last = None
    for r in rows:
        if last is not None and r[0] != last:
            print(file=file)
        last = r[0]
        print("  ".join(x.ljust(w) for x, w in zip(r, widths)), file=file)
    if summary["diverged"]:
        print(f"\ndiverged (!): {', '.join(summary['diverged'])}", file=file)
