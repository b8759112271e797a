"""The API reference (mkdocs.yml, docs/reference/): its pages cover every public module, every public name has
a docstring for it to show, and the docs' relative links name files that exist. `.ci/run` builds the site in
strict mode (`mkdocs build --strict`), which fails on a reference that does not resolve."""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

import soarobot as so

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import api_reference  # noqa: E402

# Public names of identification/ without a docstring yet: that package is being reworked on another branch,
# which documents them (issue 31). The test fails once one of them has a docstring, so the list only shrinks.
PENDING: set[str] = set()  # public names allowed without a docstring for now: none


def documented_modules() -> list[str]:
    out = []
    for package in api_reference.PACKAGES:
        out.append(f"soarobot.{package}")
        out += [f"soarobot.{package}.{m}" for m in api_reference.public_modules(package)]
    return out


def docstring(obj) -> str:
    return ((obj.py_func.__doc__ if hasattr(obj, "py_func") else inspect.getdoc(obj)) or "").strip()


def public_callables(module):
    """The functions and classes (numba's compiled functions included) a module defines under a public name."""
    for name, obj in vars(module).items():
        if name.startswith("_") or not (inspect.isfunction(obj) or inspect.isclass(obj) or hasattr(obj, "py_func")):
            continue
        if getattr(obj, "__module__", None) == module.__name__:
            yield name, obj


def test_reference_pages_are_current():
    """docs/reference/ is what scripts/api_reference.py writes: a page per layer package naming each of its
    public modules, and the index of soarobot.__all__."""
    folder = ROOT / "docs" / "reference"
    for package in api_reference.PACKAGES:
        page = (folder / f"{package}.md").read_text(encoding="utf-8")
        assert page == api_reference.package_page(package), f"run scripts/api_reference.py ({package}.md)"
        for m in api_reference.public_modules(package):
            assert f"::: soarobot.{package}.{m}\n" in page
    assert (folder / "index.md").read_text(encoding="utf-8") == api_reference.page(), "run scripts/api_reference.py"
    layers = {p.name for p in (ROOT / "src" / "soarobot").iterdir() if (p / "__init__.py").is_file()}
    assert layers - set(api_reference.PACKAGES) == {"cli"}  # the command line is docs/command-line.md's
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for package in api_reference.PACKAGES:
        assert f"reference/{package}.md" in nav


def test_every_public_name_has_a_docstring():
    missing = []
    for name in so.__all__:
        obj = getattr(so, name)
        if (inspect.isclass(obj) or callable(obj)) and not docstring(obj):
            missing.append(f"soarobot.{name}")
    modules = documented_modules()
    assert len(modules) > 80
    count = 0
    for module_name in modules:
        module = importlib.import_module(module_name)
        if not (module.__doc__ or "").strip():
            missing.append(f"{module_name} (module)")
        for name, obj in public_callables(module):
            count += 1
            if not docstring(obj) and f"{module_name}.{name}" not in PENDING:
                missing.append(f"{module_name}.{name}")
            elif docstring(obj) and f"{module_name}.{name}" in PENDING:
                pytest.fail(f"{module_name}.{name} has a docstring now: remove it from PENDING")
    assert count > 300
    assert not missing, f"public names without a docstring: {missing}"


LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")


def test_docs_relative_links_name_files():
    """Every relative link of docs/*.md names a file of the repository (links outside docs/ are for reading
    on the forge; mkdocs reports those as notes, so this is where a broken one fails)."""
    bad = []
    pages = sorted((ROOT / "docs").rglob("*.md"))
    assert len(pages) > 20
    for page in pages:
        for target in LINK.findall(page.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target):
                continue
            if not (page.parent / target).exists():
                bad.append(f"{page.relative_to(ROOT)} → {target}")
    assert not bad, bad
