"""What an identification is worth, in numbers that do not flatter (issue 29 item 2).

Base parameters, where the truth is known (a plant run): each model's estimate β̂ beside the true β, with the
plain relative error |β̂ − β| / |β| (never an absolute error in its place). A relative error needs a true value
to be relative to: many base parameters of a symmetric link are zero or 1e-20 in the truth (a product of inertia,
a lateral first moment), and their relative error is any number at all. So each parameter's size is stated as
its share of the torques, s_i = max_j RMS_t(Y_b,ji β_i) / RMS_t(τ_j) on the validation trajectory, and
the medians and maxima of the relative error are taken over the parameters with s_i ≥ SIGNIFICANT_SHARE (ours:
0.1 %, a torque a tenth of the validation error of the best joint); the others are counted and their error is
given as a torque share too, max_j RMS_t(Y_b,ji (β̂_i − β_i)) / RMS_t(τ_j). Inertial and friction
parameters are summarised apart, the CAD model's in the same table as the fits'.

Validation torques: the RMS error per joint as a fraction of that joint's RMS torque, for the CAD model, the
identified model without its friction ("identified": the consistent fit's links, friction zero) and with it
("identified + friction": the consistent fit), and the least-squares fits.
"""

from __future__ import annotations

import numpy as np

SIGNIFICANT_SHARE = 1e-3
FRICTION_PREFIXES = ("Fv", "Fc")


def parameter_group(name: str) -> str:
    """ "friction" for a base parameter named for a joint's friction (Fv1, Fc2, …), else "inertial"."""
    return "friction" if name.startswith(FRICTION_PREFIXES) and name[2:].isdigit() else "inertial"


def torque_shares(Yb: np.ndarray, x: np.ndarray, rms_tau: np.ndarray) -> np.ndarray:
    """max_j RMS_t(Yb[t, j, i] x_i) / rms_tau_j for each i: column i's torque times x_i, as a share of the
    joints' RMS torques. ``Yb`` (N, n, r)."""
    rms_col = np.sqrt((Yb**2).mean(axis=0))  # (n, r)
    return (rms_col * np.abs(x)[None, :] / np.maximum(rms_tau, 1e-300)[:, None]).max(axis=0)


def _stats(values: np.ndarray, names: list) -> dict:
    if values.size == 0:
        return {"count": 0}
    i = int(np.argmax(values))
    return {"count": int(values.size), "median": float(np.median(values)), "max": float(values[i]), "worst": names[i]}


def base_parameter_errors(names: list, fits: dict, beta_true: np.ndarray, Yb: np.ndarray, rms_tau: np.ndarray) -> dict:
    """The table and its summary (module docstring): ``fits`` name -> β̂; ``Yb`` the validation base regressor."""
    beta_true = np.asarray(beta_true, dtype=np.float64)
    share = torque_shares(Yb, beta_true, rms_tau)
    significant = share >= SIGNIFICANT_SHARE
    group = np.array([parameter_group(n) for n in names])
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = {k: np.abs(np.asarray(b) - beta_true) / np.abs(beta_true) for k, b in fits.items()}
    err_share = {k: torque_shares(Yb, np.asarray(b) - beta_true, rms_tau) for k, b in fits.items()}
    rows = []
    for i, name in enumerate(names):
        rows.append(
            {
                "name": name,
                "group": str(group[i]),
                "true": float(beta_true[i]),
                "torque_share": float(share[i]),
                "significant": bool(significant[i]),
                **{
                    k: {
                        "estimate": float(fits[k][i]),
                        "relative_error": float(rel[k][i]) if np.isfinite(rel[k][i]) else None,
                        "torque_share_of_error": float(err_share[k][i]),
                    }
                    for k in fits
                },
            }
        )
    summary = {}
    for k in fits:
        summary[k] = {}
        for g in ("inertial", "friction"):
            sig = significant & (group == g)
            neg = ~significant & (group == g)
            idx_s, idx_n = np.flatnonzero(sig), np.flatnonzero(neg)
            summary[k][g] = {
                "relative_error": _stats(rel[k][idx_s], [names[i] for i in idx_s]),
                "negligible": {
                    "count": int(idx_n.size),
                    "torque_share_of_error": _stats(err_share[k][idx_n], [names[i] for i in idx_n]),
                },
            }
    return {"significant_share": SIGNIFICANT_SHARE, "summary": summary, "parameters": rows}


def describe_errors(table: dict) -> list[str]:
    """The summary as lines of text (summary.txt)."""
    out = [
        f"base-parameter error |β̂ − β| / |β| against the true robot (plain relative; over the parameters whose "
        f"torque share is at least {100 * table['significant_share']:g} %):"
    ]
    for k, groups in table["summary"].items():
        parts = []
        for g, v in groups.items():
            r = v["relative_error"]
            if r["count"]:
                parts.append(
                    f"{g} ({r['count']}) median {100 * r['median']:.3g} %, largest {100 * r['max']:.3g} % "
                    f"({r['worst']})"
                )
        neg = [v["negligible"] for v in groups.values()]
        count = sum(n["count"] for n in neg)
        worst = max((n["torque_share_of_error"] for n in neg if n["count"]), key=lambda s: s["max"], default=None)
        tail = (
            f"; {count} negligible, their error at most {100 * worst['max']:.2g} % of a joint's RMS torque"
            if worst
            else ""
        )
        out.append(f"  {k:22s} " + "; ".join(parts) + tail)
    return out


def parameter_lines(table: dict) -> list[str]:
    """Every base parameter: its true value, torque share, and each model's estimate and relative error."""
    models = (
        [k for k in table["parameters"][0] if isinstance(table["parameters"][0][k], dict)]
        if table["parameters"]
        else []
    )
    head = f"{'β':10s} {'group':9s} {'true':>12s} {'share':>8s}  " + "  ".join(f"{m:>22s}" for m in models)
    out = [head]
    for row in table["parameters"]:
        cells = []
        for m in models:
            r = row[m]["relative_error"]
            cells.append(f"{row[m]['estimate']:12.5g} {('—' if r is None else f'{100 * r:8.3g} %'):>9s}")
        flag = "" if row["significant"] else "  (negligible)"
        out.append(
            f"{row['name']:10s} {row['group']:9s} {row['true']:12.5g} {100 * row['torque_share']:7.3g}%  "
            + "  ".join(cells)
            + flag
        )
    return out


# ---------------------------------------------------------------------------------------------------------
# payload identification (issue 29 item 2: with the exact, the identified and the CAD arm)
# ---------------------------------------------------------------------------------------------------------
def payload_errors(est, truth) -> dict:
    """A payload estimate (``PayloadEstimate``) against the ``truth`` (mass, centre of mass, inertia about it):
    the mass error relative to the true mass, the centre of mass's distance (m) and the inertia about the centre
    of mass's error relative to the true one (Frobenius norms)."""
    m, c, I = float(truth[0]), np.asarray(truth[1], dtype=np.float64), np.asarray(truth[2], dtype=np.float64)
    return {
        "mass_error_relative": (est.mass - m) / m,
        "com_error_m": float(np.linalg.norm(est.com - c)),
        "inertia_error_relative": float(np.linalg.norm(est.inertia - I) / np.linalg.norm(I)),
    }


def payload_lines(arms: dict) -> list[str]:
    """The payload estimated with each arm model (payload.json's "arms") as lines of text (summary.txt)."""
    out = [
        "payload with each arm model (mass, its error; centre of mass error; inertia error about the centre of "
        "mass, Frobenius):"
    ]
    for name, a in arms.items():
        line = f"  {name:10s} {a['mass']:.4f} ± {a['mass_std']:.2g} kg"
        if "mass_error_relative" in a:
            line += (
                f" ({100 * a['mass_error_relative']:+.3g} %), centre of mass {1e3 * a['com_error_m']:.3g} mm "
                f"off, inertia {100 * a['inertia_error_relative']:.3g} % off"
            )
        out.append(line + f"  [{a['arm']}]")
    return out
