"""Survey of public robot descriptions (docs/robot-descriptions.md): every *.urdf under the given folders, every serial path
from the root to a leaf with at least two movable joints, checked as tests/test_urdf_erd.py checks
example-robot-data's: loaded by SerialChain.from_urdf (or refused in one line), compared with Pinocchio
(inverse dynamics, mass matrix, forward dynamics where 𝓜 is regular, tip Jacobian), and exported to MJCF
with its meshes (mjcf_for_chain), compiled and compared with the chain MuJoCo is given. With --mjcf, every MJCF
file (an .xml whose root is <mujoco>) instead: every path from the world to a leaf body read by
SerialChain.from_mjcf (or refused in one line) and compared with MuJoCo on the same file (mj_rne, mj_fullM,
forward dynamics, 1e-9).

    python scripts/urdf_survey.py FOLDER... [--out survey.jsonl] [--mjcf]

Each file runs in its own process (Pinocchio's parser may crash on a file); one JSON line per path goes to
--out, and a table per folder is printed at the end."""

import argparse
import collections
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def check_file(path: str) -> list[dict]:
    """The outcome of every path with ≥ 2 movable joints in one file."""
    import tempfile
    import warnings

    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    import mujoco
    import numpy as np
    import pinocchio as pin
    from helpers import rel_err
    from test_urdf_erd import check_path, leaves_with_paths

    import soarobot as so
    from soarobot.model.chain import parse_urdf
    from soarobot.recursions.export import mjcf_for_chain, mujoco_ready
    from soarobot.foundation.mujoco_compat import dense_mass_matrix

    try:
        tree = parse_urdf(path)
    except so.SoarobotError as e:
        return [dict(leaf="*", stage="refused", error=str(e))]
    paths = [(leaf, m) for leaf, m in leaves_with_paths(tree) if len(m) >= 2]
    if not paths:
        return [dict(leaf="-", stage="no path")]
    try:
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
    except Exception as e:  # Pinocchio's parser raises RuntimeError (and others) on files it cannot read
        model, why = None, str(e).splitlines()[0]
    rng = np.random.default_rng(0)
    out = []
    for leaf, movable in paths:
        r = dict(leaf=leaf, dof=len(movable))
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", so.SoarobotWarning)
                chain = so.SerialChain.from_urdf(path, tip_link=leaf)
        except so.SoarobotError as e:
            out.append(dict(r, stage="refused", error=str(e)))
            continue
        r["warnings"] = [str(w.message) for w in caught]
        if model is None:
            out.append(dict(r, stage="pinocchio cannot read", error=why))
            continue
        _, notes, worst, _ = check_path(path, tree, leaf, model, data, rng)
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", so.SoarobotWarning)
            mm = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, tmp))
        mm.dof_frictionloss[:] = 0.0
        md = mujoco.MjData(mm)
        plant, _ = mujoco_ready(chain)
        q = np.clip(rng.normal(size=chain.dof), chain.lower, chain.upper)
        qd, qdd = rng.normal(size=(2, chain.dof))
        md.qpos[:], md.qvel[:] = q, qd
        mujoco.mj_forward(mm, md)
        md.qacc[:] = qdd
        mujoco.mj_inverse(mm, md)
        meshes = max(
            rel_err(dense_mass_matrix(mm, md), so.mass_matrix(plant, q)),
            rel_err(md.qfrc_inverse, so.inverse_dynamics(plant, q, qd, qdd)),
        )
        out.append(
            dict(
                r,
                stage="checked",
                worst=worst,
                adjusted=len(notes),
                mesh_mujoco=meshes,
                meshes=int(mm.nmesh),
                mesh_warnings=[str(w.message) for w in caught],
                singular=chain.singular_joint(),
            )
        )
    return out


def check_mjcf(path: str) -> list[dict]:
    """Every path from the world to a leaf body of one MJCF file, read by SerialChain.from_mjcf and compared with
    MuJoCo on that file (the chain's dofs set, the others at rest)."""
    import warnings

    import mujoco
    import numpy as np

    import soarobot as so

    try:
        m = mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        return [dict(leaf="*", stage="refused", error=" ".join(str(e).split())[:200])]
    parents = set(int(p) for p in m.body_parentid[1:])
    leaves = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody) if b not in parents]
    out, seen = [], set()
    for leaf in leaves:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", so.SoarobotWarning)
                chain = so.SerialChain.from_mjcf(path, tip_link=leaf)
        except so.SoarobotError as e:
            out.append(dict(leaf=leaf, stage="refused", error=str(e)))
            continue
        if chain.joint_names in seen or chain.dof < 2:
            continue  # the same joints to another leaf
        seen.add(chain.joint_names)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        d = mujoco.MjData(m)
        dof = [m.jnt_dofadr[m.joint(j).id] for j in chain.joint_names]
        adr = [m.jnt_qposadr[m.joint(j).id] for j in chain.joint_names]
        rng, worst = np.random.default_rng(0), 0.0
        lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
        hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
        for _ in range(4):
            q, qd, qdd = rng.uniform(lo, hi), rng.normal(size=chain.dof), rng.normal(size=chain.dof)
            d.qpos[:], d.qvel[:], d.qacc[:], d.qfrc_applied[:] = m.qpos0, 0, 0, 0
            d.qpos[adr], d.qvel[dof] = q, qd
            mujoco.mj_forward(m, d)
            d.qacc[:] = 0
            d.qacc[dof] = qdd
            rne = np.zeros(m.nv)
            mujoco.mj_rne(m, d, 1, rne)
            M = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, M)
            tau = so.inverse_dynamics(chain, q, qd, qdd)
            d.qfrc_applied[dof] = tau
            mujoco.mj_forward(m, d)
            pairs = [
                (tau, rne[dof] + chain.armature * qdd + chain.damping * qd),
                (so.mass_matrix(chain, q), M[np.ix_(dof, dof)]),
                (so.forward_dynamics(chain, q, qd, tau), d.qacc[dof]),
            ]
            worst = max([worst] + [float(np.abs(a - b).max() / max(np.abs(b).max(), 1.0)) for a, b in pairs])
        out.append(
            dict(
                leaf=leaf,
                dof=chain.dof,
                stage="checked",
                worst={"mujoco": worst},
                warnings=[str(w.message) for w in caught],
            )
        )
    return out or [dict(leaf="-", stage="no path")]


def mjcf_table(rows: list[dict], roots: list[str]) -> str:
    lines = [
        "| package | MJCF files | files refused | distinct paths loaded | equal MuJoCo (1e-9) | paths refused |",
        "|---|---|---|---|---|---|",
    ]
    reasons = collections.Counter()
    for root in roots:
        mine = [r for r in rows if r["root"] == root]
        ok = [r for r in mine if r["stage"] == "checked"]
        parts = os.path.normpath(root).split(os.sep)
        # the package a folder of site-packages belongs to (…/site-packages/robosuite/models/assets/robots)
        name = parts[parts.index("site-packages") + 1] if "site-packages" in parts[:-1] else parts[-1]
        lines.append(
            f"| {name} | {len({r['file'] for r in mine})} | "
            f"{sum(r['leaf'] == '*' for r in mine)} | {len(ok)} | "
            f"{sum(r['worst']['mujoco'] < 1e-9 for r in ok)} | "
            f"{sum(r['stage'] == 'refused' and r['leaf'] != '*' for r in mine)} |"
        )
        for r in mine:
            if r["stage"] == "refused":
                why = re.sub(r"MJCF \S+?: ", "", r["error"])
                why = re.sub(r"'[^']*'", "'…'", why)
                reasons[why[:100]] += 1
    lines.append("")
    lines += [f"- {n} × {why}" for why, n in reasons.most_common()]
    return "\n".join(lines)


def table(rows: list[dict], roots: list[str]) -> str:
    """Counts per folder, and the refusals grouped by reason."""
    lines = [
        "| package | URDFs | files refused | paths tried | loaded | equal Pinocchio (1e-9) | MJCF compiles and "
        "equals (1e-8) | MJCF adjusted | drawn with meshes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    reasons = collections.Counter()
    for root in roots:
        mine = [r for r in rows if r["root"] == root]
        paths = [r for r in mine if r["leaf"] not in ("*", "-")]
        ok = [r for r in paths if r["stage"] == "checked"]
        name = os.path.basename(os.path.normpath(root))
        lines.append(
            f"| {name} | {len({r['file'] for r in mine})} | {sum(r['leaf'] == '*' for r in mine)} | {len(paths)} | "
            f"{sum(r['stage'] != 'refused' for r in paths)} | {sum(r['worst']['pin'] < 1e-9 for r in ok)}"
            + (
                f" ({sum(r['stage'] == 'pinocchio cannot read' for r in paths)} Pinocchio cannot read)"
                if any(r["stage"] == "pinocchio cannot read" for r in paths)
                else ""
            )
            + f" | {sum(r['worst']['mujoco'] < 1e-8 and r['mesh_mujoco'] < 1e-8 for r in ok)} | "
            f"{sum(r['adjusted'] > 0 for r in ok)} | {sum(r['meshes'] > 0 for r in ok)} |"
        )
        for r in mine:
            if r["stage"] == "refused":
                why = re.sub(r"URDF \S+?(: | )", "", r["error"])
                why = re.sub(r"joint '[^']+' on the chain mimics", "a joint on the chain mimics", why)
                reasons[(name, ("file: " if r["leaf"] == "*" else "path: ") + why[:110])] += 1
    lines.append("")
    lines += [f"- {name}: {n} × {why}" for (name, why), n in sorted(reasons.items())]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*")
    ap.add_argument("--out", default="survey.jsonl")
    ap.add_argument("--mjcf", action="store_true", help="survey MJCF files (.xml with a <mujoco> root) instead")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # the per-file worker
    args = ap.parse_args()
    if args.one:
        print(json.dumps(check_mjcf(args.one) if args.mjcf else check_file(args.one)))
        return 0
    if args.mjcf:
        return survey_mjcf(args)
    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    from test_urdf_erd import leaves_with_paths

    import soarobot as so
    from soarobot.model.chain import parse_urdf

    rows = []
    for root in args.folders:
        files = sorted(os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs if f.endswith(".urdf"))
        for i, f in enumerate(files, 1):
            # reading is safe in this process; only files with a path to check go to a worker
            try:
                if not any(len(m) >= 2 for _, m in leaves_with_paths(parse_urdf(f))):
                    rows.append(dict(leaf="-", stage="no path", file=f, root=root))
                    continue
            except so.SoarobotError as e:
                rows.append(dict(leaf="*", stage="refused", error=str(e), file=f, root=root))
                continue
            p = subprocess.run([sys.executable, __file__, "--one", f], capture_output=True, text=True, timeout=600)
            got = (
                [dict(leaf="*", stage="crashed", error=p.stderr.strip().splitlines()[-1:])]
                if p.returncode
                else json.loads(p.stdout.strip().splitlines()[-1])
            )
            rows += [dict(r, file=f, root=root) for r in got]
            print(
                f"  {os.path.basename(root)} {i}/{len(files)} {os.path.relpath(f, root)}: "
                f"{collections.Counter(r['stage'] for r in got)}",
                file=sys.stderr,
                flush=True,
            )
    with open(args.out, "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    print(table(rows, args.folders))
    return 0


def survey_mjcf(args) -> int:
    rows = []
    for root in args.folders:
        files = []
        for d, _, fs in os.walk(root):
            for f in fs:
                p = os.path.join(d, f)
                if f.endswith(".xml"):
                    with open(p, "rb") as fh:
                        if b"<mujoco" in fh.read(4096):
                            files.append(p)
        for f in sorted(files):
            p = subprocess.run(
                [sys.executable, __file__, "--mjcf", "--one", f], capture_output=True, text=True, timeout=600
            )
            got = (
                [dict(leaf="*", stage="crashed", error=p.stderr.strip().splitlines()[-1:])]
                if p.returncode
                else json.loads(p.stdout.strip().splitlines()[-1])
            )
            rows += [dict(r, file=f, root=root) for r in got]
    with open(args.out, "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    print(mjcf_table(rows, args.folders))
    return 0


if __name__ == "__main__":
    sys.exit(main())
