"""Write docs/reference/index.md, the index of soarobot's top-level names (soarobot.__all__), each linked to its
entry in the API reference, with the first sentence of its docstring. tests/test_api_reference.py checks the
page is what this script writes: run it after adding a public name.

    PYTHONPATH=src python scripts/api_reference.py
"""

from __future__ import annotations

import inspect
import re
import sys
from pathlib import Path

FOLDER = Path(__file__).resolve().parents[1] / "docs" / "reference"
PAGE = FOLDER / "index.md"
# the layer packages (docs/architecture.md) and their pages' titles; cli/ is the command line, documented by
# docs/command-line.md
PACKAGES = {
    "foundation": "Foundation: errors, checks, run folders, plots",
    "model": "Model: spatial algebra, bodies, the serial chain and its readers",
    "recursions": "Recursions: kinematics, IK, dynamics, regressors, export, validation",
    "control": "Control: the controllers, their registry, trajectories",
    "plant": "Plant: the SOA and MuJoCo plants and the realistic parts",
    "simulation": "Simulation: scenarios, the reference and compiled loops",
    "study": "Study: the thesis's chapter 6 scenarios",
    "sweep": "Sweep: robustness sweeps on Dask, Parquet tables",
    "identification": "Identification: excitation, base parameters, estimators",
    "render": "Render: replay, video, viewer",
    "bench": "Bench: timings against Pinocchio and MuJoCo",
}


def public_modules(package: str) -> list[str]:
    """The modules of ``soarobot.<package>`` whose names do not start with an underscore, sorted."""
    import importlib
    import pkgutil

    pkg = importlib.import_module(f"soarobot.{package}")
    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def package_page(package: str) -> str:
    """The reference page of one package: its own functions and classes (those its __init__ defines, not the
    names it re-exports, which its modules' sections show), then each public module."""
    import importlib

    pkg = importlib.import_module(f"soarobot.{package}")
    own = [
        n
        for n, o in vars(pkg).items()
        if not n.startswith("_") and (inspect.isclass(o) or inspect.isfunction(o)) and o.__module__ == pkg.__name__
    ]
    lines = [
        f"# {PACKAGES[package]}",
        "",
        f"::: soarobot.{package}",
        "    options:",
        f"      members: {own if own else 'false'}",
        "",
    ]
    for m in public_modules(package):
        lines += [
            f"## soarobot.{package}.{m}",
            "",
            f"::: soarobot.{package}.{m}",
            "    options:",
            "      show_root_heading: false",
            "",
        ]
    return "\n".join(lines)


def where(obj, module: str, name: str) -> str:
    """The dotted path under which the reference documents ``obj`` (the module that defines it)."""
    home = getattr(obj, "__module__", None) if (inspect.isclass(obj) or callable(obj)) else None
    if home and home.startswith("soarobot."):
        return f"{home}.{getattr(obj, '__qualname__', name)}"
    return f"soarobot.{module}.{name}"


def summary(obj) -> str:
    doc = inspect.getdoc(obj) if (inspect.isclass(obj) or callable(obj)) else None
    first = (doc or "").strip().split("\n\n")[0].replace("\n", " ").replace("|", "\\|")
    # the first sentence: up to a full stop followed by a capital (not "eq. 4.5" nor "e.g. the")
    return re.split(r"(?<=\.) (?=[A-Z])", first)[0] if first else ""


def page() -> str:
    import soarobot as so

    lines = [
        "# API reference",
        "",
        "Generated from the docstrings by mkdocstrings (`mkdocs build`; see the README). One page per layer",
        "package (docs/architecture.md), each module of it in turn. The names below are importable from",
        "`soarobot` itself (`import soarobot as so; so.inverse_dynamics(...)`); everything else from its",
        "module.",
        "",
        "| name | kind | defined in | what it is |",
        "|---|---|---|---|",
    ]
    for name in so.__all__:
        obj = getattr(so, name)
        kind = "class" if inspect.isclass(obj) else "function" if callable(obj) else "constant"
        path = where(obj, so._WHERE[name], name)
        lines.append(f"| [`{name}`][{path}] | {kind} | `{path.rsplit('.', 1)[0]}` | {summary(obj)} |")
    lines += ["", "Packages: " + ", ".join(f"[{p}]({p}.md)" for p in PACKAGES) + ".", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    for name in PACKAGES:
        (FOLDER / f"{name}.md").write_text(package_page(name), encoding="utf-8")
    PAGE.write_text(page(), encoding="utf-8")
    sys.stdout.write(f"wrote {len(PACKAGES) + 1} pages into {FOLDER}\n")
