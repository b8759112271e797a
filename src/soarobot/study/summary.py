"""The study's comparison table: per scenario and controller, the joint and tip errors over the second half of
the run, each also ÷ computed torque's, saturation, mass estimates, and where every setting comes from.

One unit and one ratio everywhere (table, terminal, progress lines, figures): joint errors in degrees, tip
errors in mm, measured over the second half of the run (t ≥ duration/2, after the adaptive laws' first
transient), and ratios = the row's value ÷ computed torque's in the same scenario.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from ..foundation.runs import atomic_open
from .scenarios import StudyConfig

DEG = 180.0 / math.pi
HALF = "second half of the run"

# (key in a row, column title, format)
COLUMNS = [
    ("gamma", "Γ", "{}"),
    ("joint_rms_deg", "joint RMS (deg)", "{:.3g}"),
    ("ratio_to_ctc", "÷ CTC", "{:.3f}"),
    ("tip_rms_mm", "tip RMS (mm)", "{:.3g}"),
    ("tip_rms_ratio", "÷ CTC", "{:.3f}"),
    ("tip_max_mm", "tip max (mm)", "{:.3g}"),
    ("tip_max_ratio", "÷ CTC", "{:.3f}"),
    ("saturated_percent", "saturated (%)", "{:.1f}"),
    ("mass_error_max_percent", "mass error max (%)", "{:.0f}"),
]


def saturation_metrics(result) -> dict:
    """What a run does at the torque limits: the largest demanded torque ÷ its limit per joint (> 1: the law
    asked for more than the actuator has) and, for adaptive laws, how the mass estimates' errors change during
    the saturated and during the unsaturated control periods: per link Σ Δ|φ̂_k − m_k| / m_k over those periods,
    in % (> 0: the estimate moved away from the true mass, < 0: towards it). An update counts for the period whose
    clipped or unclipped torque was held while the error it reads built up: period k's update (φ̂ recorded at k
    minus at k − 1) goes with period k − 1's flags, the ones a law's saturation policy sees (soarobot.control.base
    .SATURATION), so that "freeze" shows 0 while saturated."""
    out = {}
    limits = ((result.config or {}).get("plant") or {}).get("effort_limits")
    if limits is not None:
        ratio = np.abs(np.asarray(result.tau_demand)) / np.asarray(limits, float)
        out["demand_over_limit"] = ratio.max(axis=0).tolist() if len(ratio) else []
    if result.phi_hat is not None and len(result.phi_hat) > 1:
        m = np.asarray(result.true_masses, float)
        change = np.diff(np.abs(np.asarray(result.phi_hat) - m), axis=0) / m  # of each period's update
        sat = np.asarray(result.saturated).any(axis=1)[:-1]
        out["estimate_error_change_saturated_percent"] = (100 * change[sat].sum(axis=0)).tolist()
        out["estimate_error_change_unsaturated_percent"] = (100 * change[~sat].sum(axis=0)).tolist()
    return out


def _farthest(x):
    """The entry of largest magnitude, with its sign."""
    return None if not x else float(max(x, key=abs))


def _gamma_text(params: dict) -> str:
    g = params.get("gamma")
    if g is None:
        return "–"
    if isinstance(g, (int, float)):
        return f"{g:.3g}"
    g = np.asarray(g, float)
    return f"{g.min():.2g}–{g.max():.2g}"


def _second_half(m: dict, key: str, fallback: str):
    return m.get(key, m.get(fallback))


def _hands(m: dict) -> dict | None:
    """A tree run's hands (soarobot.study.tree: metrics.json's ``frames``, in m), or None for a chain's."""
    frames = m.get("frames")
    return frames if isinstance(frames, dict) and frames.get("all") else None


def _tip_cells(m: dict) -> dict:
    """The tip columns of a run: a chain's tip; a tree's hands together (each hand's position error pooled, mm)."""
    hands = _hands(m)
    if hands is None:
        return {
            "tip_rms_mm": _second_half(m, "tip_position_rms_mm_second_half", "tip_position_rms_mm"),
            "tip_max_mm": _second_half(m, "tip_position_max_mm_second_half", "tip_position_max_mm"),
        }
    return {
        "tip_rms_mm": 1e3 * hands["all"]["rms_second_half"],
        "tip_max_mm": 1e3 * hands["all"]["max_second_half"],
        "hands": {h: {k: 1e3 * v for k, v in e.items()} for h, e in hands.items() if h != "all"},
    }


def _row(m: dict, params: dict, rule: bool) -> dict:
    row = {
        "gamma": _gamma_text(params) + (" (rule)" if rule else ""),
        "joint_rms_deg": m["rms_second_half"] * DEG,
        "joint_rms_per_joint_deg": [x * DEG for x in m["joint_rms_second_half"]],
        "joint_max_deg": m["max_second_half"] * DEG,
        "joint_rms_whole_run_deg": m["rms"] * DEG,
        **_tip_cells(m),
        "saturated_percent": 100.0 * m["saturated_fraction"],
        "saturated_percent_per_joint": [100.0 * x for x in m.get("saturated_fraction_per_joint", [])],
        "demand_over_limit": m.get("demand_over_limit"),
        "diverged": m.get("diverged"),
        "wall_time_s": m.get("wall_time_s"),
        "warnings": m.get("warnings", []),
    }
    if "mass_error_relative" in m:
        row["mass_error_percent"] = [100.0 * x for x in m["mass_error_relative"]]
        row["mass_error_max_percent"] = 100.0 * m["mass_error_relative_max"]
        row["final_masses"] = m["final_masses"]
        for k in ("estimate_error_change_saturated_percent", "estimate_error_change_unsaturated_percent"):
            if k in m:
                row[k] = m[k]
    if "estimates" in m:  # an uncertainty run: link masses scored against the bare links, not the plant's
        row["estimates"] = m["estimates"]  # bodies (the tip's carries the payload)
        links = m["estimates"].get("links")
        for k in ("mass_error_percent", "mass_error_max_percent", "final_masses"):
            row.pop(k, None)
        if links:
            row["mass_error_percent"] = [100.0 * x for x in links["mass_error_relative"]]
            row["mass_error_max_percent"] = 100.0 * _max_abs(links["mass_error_relative"])
    return row


def _ratio(x, ref):
    return x / ref if ref and ref > 0 else math.nan


def factor_text(f) -> str:
    """A mass factor as the tables print it: ``×1.5`` or ``×[1, 1.2, ...]`` per link."""
    return f"×{f:g}" if isinstance(f, (int, float)) else "×[" + ", ".join(f"{x:g}" for x in f) + "]"


def truth_text(s) -> str:
    """What the plant's robot has that the controller's model lacks, in a few words (uncertainty scenarios)."""
    t = s["truth"] if isinstance(s, dict) else s.truth
    parts = []
    if "payload" in t:
        parts.append(f"{t['payload']} payload" + (f" from {t['pickup_time']:g} s" if t.get("pickup_time") else ""))
    if "inertia_spread" in t:
        parts.append(f"links ±{100 * t['inertia_spread']:g} %")
    if "friction" in t:
        parts.append(f"{t['friction']} friction")
    return ", ".join(parts)


def build_summary(config: StudyConfig, metrics: dict, rules=None, excitation=None) -> dict:
    """Rows per scenario and controller from the runs' metrics, with ratios to computed torque. ``rules`` names
    the (scenario, controller) pairs whose Γ came from the gain rule; ``excitation`` maps an uncertainty
    scenario's name to what its trajectory excites (:func:`soarobot.study.uncertain.excitation`)."""
    rules = rules or set()
    scenarios, diverged, beats = [], [], {}
    for s in config.scenarios:
        rows = {
            c: _row(metrics[s.name][c], s.controller_params.get(c, {}), (s.name, c) in rules) for c in s.controllers
        }
        ref = rows["ctc"]
        for c, row in rows.items():
            row["label"] = s.label(c)
            row["ratio_to_ctc"] = _ratio(row["joint_rms_deg"], ref["joint_rms_deg"])
            row["tip_rms_ratio"] = _ratio(row["tip_rms_mm"], ref["tip_rms_mm"])
            row["tip_max_ratio"] = _ratio(row["tip_max_mm"], ref["tip_max_mm"])
            for h, e in row.get("hands", {}).items():  # a tree's: each hand ÷ computed torque's same hand
                e["rms_second_half_ratio"] = _ratio(e["rms_second_half"], ref["hands"][h]["rms_second_half"])
            if row["diverged"]:
                diverged.append(f"{s.name}/{c}")
        factor = list(s.mass_factor) if isinstance(s.mass_factor, tuple) else s.mass_factor
        if factor != 1.0:
            beats[s.name] = {c: rows[c]["ratio_to_ctc"] < 1.0 for c in rows if "mass_error_percent" in rows[c]}
        entry = {
            "name": s.name,
            "thesis": s.thesis,
            "title": s.title,
            "trajectory": s.trajectory,
            "mass_factor": factor,
            "uniform": s.uniform,
            "duration": s.duration,
            "controllers": rows,
        }
        if s.robot is not None:  # a tree scenario's own robot (soarobot.study.tree), the model's masses its only error
            entry.update(group=s.group, robot=s.robot, hands=list(s.hands))
        elif s.group != "thesis" or s.truth:
            entry.update(group=s.group, truth=s.truth, gains=s.gains)
            if excitation and s.name in excitation:
                entry["excitation"] = excitation[s.name]
        scenarios.append(entry)
    out = {
        "config": config.source,
        "run": config.run,
        "scenarios": scenarios,
        "diverged": diverged,
        "adaptive_beats_ctc": beats,
        "provenance": dict(config.provenance),
        "errors_over": HALF,
        "ratios": "the row's value ÷ computed torque's in the same scenario",
    }
    spreads = seed_spreads(config, scenarios)
    if spreads:
        out["spreads"] = spreads
    return out


SPREAD_RATIOS = (
    ("ratio_to_ctc", "joint RMS ÷ CTC"),
    ("tip_rms_ratio", "tip RMS ÷ CTC"),
    ("tip_max_ratio", "tip max ÷ CTC"),
)
INTERVAL = "95 % t-interval of the mean over the noise seeds (Student's t, N − 1 degrees of freedom)"


def mean_interval(values) -> dict:
    """The mean of ``values`` and its 95 % t-interval: mean ± t_{0.975, N−1} · s / √N (s the sample standard
    deviation); NaN entries (a diverged run) are left out and counted."""
    from scipy.stats import t as student

    x = np.asarray(values, dtype=float)
    ok = x[np.isfinite(x)]
    n = len(ok)
    mean = float(ok.mean()) if n else math.nan
    half = float(student.ppf(0.975, n - 1) * ok.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": n, "left_out": int(len(x) - n)}


def seed_spreads(config: StudyConfig, scenarios: list) -> dict:
    """Per scenario run over several noise seeds (a ``seeds`` key: names BASE-s0 …), per controller, every
    ratio to computed torque as :func:`mean_interval` over the seeds."""
    rows_of = {}
    for s, entry in zip(config.scenarios, scenarios):
        if s.base:
            rows_of.setdefault(s.base, []).append(entry)
    out = {}
    for base, entries in rows_of.items():
        first = entries[0]
        out[base] = {
            "title": first["title"].rsplit(" (seed", 1)[0],
            "thesis": first["thesis"],
            "seeds": len(entries),
            "interval": INTERVAL,
            "controllers": {},
        }
        for c, row in first["controllers"].items():
            out[base]["controllers"][c] = {
                "label": row["label"],
                **{key: mean_interval([e["controllers"][c][key] for e in entries]) for key, _ in SPREAD_RATIOS},
            }
    return out


def _spread_lines(summary: dict) -> list[str]:
    spreads = summary.get("spreads")
    if not spreads:
        return []
    seeds = sorted({v["seeds"] for v in spreads.values()})
    lines = [
        "",
        f"Ratios to computed torque over {'/'.join(map(str, seeds))} noise seeds: mean [95 % interval] ({INTERVAL}):",
        "",
        "| scenario | § | controller | " + " | ".join(t for _, t in SPREAD_RATIOS) + " |",
        "|---|---|---|" + "---|" * len(SPREAD_RATIOS),
    ]
    for base, v in spreads.items():
        for c, r in v["controllers"].items():
            if c == "ctc":
                continue
            cells = [f"{r[k]['mean']:.3f} [{r[k]['low']:.3f}, {r[k]['high']:.3f}]" for k, _ in SPREAD_RATIOS]
            lines.append(f"| {base} | {v['thesis'] or '–'} | {r['label']} | " + " | ".join(cells) + " |")
    return lines


def _cells(row: dict) -> list[str]:
    out = []
    for key, _, f in COLUMNS:
        v = row.get(key)
        out.append("–" if v is None or (isinstance(v, float) and math.isnan(v)) else f.format(v))
    return out


def _scenario_cells(s: dict) -> list[str]:
    model = factor_text(s["mass_factor"]) + (f"; true: {truth_text(s)}" if s.get("truth") else "")
    model += f" ({os.path.basename(s['robot'])}, both hands)" if s.get("robot") else ""
    return [
        s["name"] + (" (diverged)" if any(r["diverged"] for r in s["controllers"].values()) else ""),
        s["thesis"] or "–",
        model,
    ]


def _max_abs(x):
    return max(abs(v) for v in x) if x else math.nan


def _estimate_cells(e: dict) -> list[str]:
    """One row of the estimate table: payload mass (truth), COM error, inertia error; link masses' and link
    inertias' largest relative errors; friction's largest relative errors."""
    p, links, f = e.get("payload"), e.get("links"), e.get("friction")
    cells = ["–"] * 7
    if p:
        cells[0] = f"{p['mass']:.1f}" + (f" ({p['true_mass']:.0f})" if "true_mass" in p else " (0)")
        if "com_error_mm" in p:
            cells[1] = f"{p['com_error_mm']:.0f}"
            cells[2] = f"{100 * p['inertia_error_relative']:.0f}"
    if links:
        cells[3] = f"{100 * _max_abs(links['mass_error_relative']):.0f}"
        if "inertia_error_relative" in links:
            cells[4] = f"{100 * _max_abs(links['inertia_error_relative']):.0f}"
    if f:
        if "coulomb_error_relative" in f:
            cells[5] = f"{100 * _max_abs(f['coulomb_error_relative']):.0f}"
            cells[6] = f"{100 * _max_abs(f['viscous_error_relative']):.0f}"
        else:
            cells[5] = f"{max(f['coulomb']):.3g} N·m (0)"
            cells[6] = f"{max(f['viscous']):.3g} N·m·s (0)"
    return cells


def _uncertainty_lines(summary: dict) -> list[str]:
    """summary.md's part for the uncertainty scenarios: the final parameter estimates per group against the
    truth, and what the trajectory excites."""
    from .uncertain import excitation_words

    lines, said = [], {}
    for s in summary["scenarios"]:
        if "truth" not in s:
            continue
        lines += [
            "",
            f"### {s['name']}: final parameter estimates (true: {truth_text(s) or 'the model'}; gains: {s['gains']})",
            "",
            "| controller | payload mass kg (true) | payload COM error (mm) | payload inertia error (%) | "
            "link mass error max (%) | link inertia error max (%) | Coulomb error max (%) | viscous error "
            "max (%) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for c, r in s["controllers"].items():
            if r.get("estimates"):
                lines.append(f"| {r['label']} | " + " | ".join(_estimate_cells(r["estimates"])) + " |")
        words = excitation_words(s["excitation"]) if s.get("excitation") else []
        if words and tuple(words) in said:
            lines += ["", f"What the trajectory excites: as in {said[tuple(words)]} (the same trajectory and gains)."]
        elif words:
            said[tuple(words)] = s["name"]
            lines += [
                "",
                "What the trajectory excites (the adaptation rule's S^½ R S^½ for Slotine–Li on the full "
                "vector with this scenario's gains, each parameter in its own relative unit, ÷ the "
                "best-excited one of its group):",
                "",
            ] + words
    if lines:
        lines = [
            "",
            "## Uncertainty scenarios: parameter estimates per group",
            "",
            "Errors at the end of the run: payload centre of mass as a distance, payload and link inertias "
            "about their centres of mass as ‖Î − I‖_F / ‖I‖_F, masses and friction coefficients relative to the "
            "truth (links: the bare links, without the payload; mass-only laws can only absorb the payload into "
            "the wrist links' masses). Where the truth is 0 (no payload carried, no friction) the estimate "
            "itself is shown.",
        ] + lines
    return lines


def _provenance_lines(provenance: dict) -> list[str]:
    if not provenance:
        return ["", "The configuration has no [provenance] table: the settings' origins are not stated."]
    lines = [
        "",
        "Where each setting comes from (scenarios.toml [provenance]):",
        "",
        "| setting | origin |",
        "|---|---|",
    ]
    for key, tag in provenance.items():
        lines.append(f"| `{key}` | {tag.replace('|', '/')} |")
    for key, tag in CODE_DEFAULTS.items():
        lines.append(f"| `{key}` (default of soarobot.control) | {tag} |")
    return lines


# Settings every run of the study takes from soarobot.control's defaults rather than from the TOML file: they
# belong in the provenance table as much as the file's own.
CODE_DEFAULTS = {
    "adaptive laws: m_min, m_max": "chosen: m̂ projected into [0.1×, 10×] the model's link masses, wide enough for "
    "the ×0.5-×2 mismatches, and keeping 𝓜̂ positive definite",
    "controller.slotine-li.KD": "chosen: K_D = Λ·diag 𝓜̂(q₀) at the start pose, so that with the exact model s and e "
    "decay at about Λ = 10 rad/s, the computed-torque loop's double pole",
}


def markdown(summary: dict) -> str:
    """summary.md: the comparison table, the per-link mass-estimate errors of the adaptive controllers, what the
    laws do at the torque limits, and the settings' provenance."""
    head = ["scenario", "§", "masses"] + ["controller"] + [t for _, t, _ in COLUMNS]
    lines = [
        f"Errors over the {summary['errors_over']} (joint: degrees, tip: mm); ÷ CTC: {summary['ratios']}. "
        "§: the thesis section the scenario reproduces (– : beyond the thesis); masses: the controller's "
        "model masses ÷ the true ones.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for s in summary["scenarios"]:
        for c, row in s["controllers"].items():
            lines.append("| " + " | ".join(_scenario_cells(s) + [row["label"]] + _cells(row)) + " |")
    adaptive = [
        (s, c, r) for s in summary["scenarios"] for c, r in s["controllers"].items() if "mass_error_percent" in r
    ]
    lines += _mass_lines(adaptive)
    saturating = [s for s in summary["scenarios"] if any(r["saturated_percent"] > 0 for r in s["controllers"].values())]
    if saturating:
        lines += [
            "",
            "At the torque limits (Table 6.2): the share of control periods saturated, the largest "
            "demanded torque ÷ its limit, and how the mass estimates' errors changed while saturated and "
            "while not (Σ Δ|φ̂ − m|/m over those periods, the link that changed most, in %; > 0: away from "
            "the true mass):",
            "",
            "| scenario | controller | saturated (%) | peak demand ÷ limit | estimate error change, saturated "
            "(%) | unsaturated (%) |",
            "|---|---|---|---|---|---|",
        ]
        for s in saturating:
            for c, r in s["controllers"].items():
                peak = max(r["demand_over_limit"]) if r.get("demand_over_limit") else math.nan
                sat = _farthest(r.get("estimate_error_change_saturated_percent"))
                uns = _farthest(r.get("estimate_error_change_unsaturated_percent"))
                lines.append(
                    f"| {s['name']} | {r['label']} | {r['saturated_percent']:.1f} | {peak:.2f} | "
                    f"{'–' if sat is None else f'{sat:+.0f}'} | {'–' if uns is None else f'{uns:+.0f}'} |"
                )
    lines += _uncertainty_lines(summary)
    lines += _hand_lines(summary)
    lines += _spread_lines(summary)
    lines += _provenance_lines(summary.get("provenance", {}))
    return "\n".join(lines) + "\n"


def _mass_lines(adaptive: list) -> list[str]:
    """The final link-mass estimate errors of the adaptive runs (scenario, controller, row), one table per number
    of links (a tree's 19 bodies beside a chain's 6)."""
    lines = []
    for n in dict.fromkeys(len(r["mass_error_percent"]) for _, _, r in adaptive):
        lines += [
            "",
            "Final link-mass estimate error (φ̂ − m)/m, %" + (":" if n <= 6 else f", {n} bodies:"),
            "",
            "| scenario | controller | " + " | ".join(f"link {k + 1}" for k in range(n)) + " |",
            "|" + "---|" * (n + 2),
        ]
        for s, c, r in adaptive:
            if len(r["mass_error_percent"]) == n:
                cells = " | ".join(f"{x:+.1f}" for x in r["mass_error_percent"])
                lines.append(f"| {s['name']} | {r['label']} | {cells} |")
    return lines


def _hand_lines(summary: dict) -> list[str]:
    """summary.md's part for the tree scenarios: each hand's position error over the second half, and its
    ratio to computed torque's same hand."""
    lines = []
    for s in summary["scenarios"]:
        rows = [(r["label"], r["hands"]) for r in s["controllers"].values() if r.get("hands")]
        if not rows:
            continue
        hands = list(rows[0][1])
        lines += [
            "",
            f"### {s['name']}: each hand's position error ‖p_d − p‖ over the {HALF}, mm (robot "
            f"{os.path.basename(s['robot'])}; the table's tip columns pool the hands)",
            "",
            "| controller | " + " | ".join(f"{h} RMS | ÷ CTC | {h} max" for h in hands) + " |",
            "|---|" + "---|---|---|" * len(hands),
        ]
        for label, e in rows:
            cells = [
                f"{e[h]['rms_second_half']:.3g} | {e[h]['rms_second_half_ratio']:.3g} | {e[h]['max_second_half']:.3g}"
                for h in hands
            ]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if lines:
        lines = ["", "## Tree scenarios: the hands"] + lines
    return lines


def write_summary(summary: dict, out_dir: str) -> None:
    """Write ``summary`` into ``out_dir`` as summary.json and summary.md (:func:`markdown`), each atomically."""
    for name, text in (
        ("summary.json", json.dumps(summary, indent=2, default=float) + "\n"),
        ("summary.md", markdown(summary)),
    ):
        with atomic_open(os.path.join(out_dir, name)) as f:
            f.write(text)


def scenario_line(s, metrics: dict) -> str:
    """The progress line of a finished scenario: computed torque's joint RMS (deg) and tip RMS (mm) over the
    second half, and every other controller's as ÷ computed torque's."""
    ref = metrics["ctc"]
    parts = []
    for c in s.controllers:
        m = metrics[c]
        if m.get("diverged"):
            parts.append(f"{c} diverged")
        elif c == "ctc":
            parts.append(f"ctc {m['rms_second_half'] * DEG:.3g} deg / {_tip_cells(m)['tip_rms_mm']:.3g} mm")
        else:
            parts.append(
                f"{c} {_ratio(m['rms_second_half'], ref['rms_second_half']):.3f}× / "
                f"{_ratio(_tip_cells(m)['tip_rms_mm'], _tip_cells(ref)['tip_rms_mm']):.3f}×"
            )
    return f"  {s.name:<15} §{s.thesis or '–':<6} joint / tip RMS, 2nd half: " + ", ".join(parts)


def print_table(summary: dict, file=None) -> None:
    """The comparison table as aligned text, the same columns as summary.md."""
    file = file or sys.stdout
    head = ["scenario", "§", "masses", "controller"] + [t for _, t, _ in COLUMNS]
    rows = [_scenario_cells(s) + [c] + _cells(r) for s in summary["scenarios"] for c, r in s["controllers"].items()]
    widths = [max(len(x) for x in col) for col in zip(head, *rows)]
    print(f"errors over the {summary['errors_over']}; ÷ CTC: {summary['ratios']}", file=file)
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)), file=file)
    last = None
    for r in rows:
        if last is not None and r[0] != last:
            print(file=file)
        last = r[0]
        print("  ".join(x.ljust(w) for x, w in zip(r, widths)), file=file)
    for line in _spread_lines(summary):
        print(line, file=file)
    if summary["diverged"]:
        print(f"\ndiverged: {', '.join(summary['diverged'])}", file=file)
