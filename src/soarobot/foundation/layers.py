"""The layers of soarobot's packages, lowest first: a module imports only from its own layer and the ones below.
The one place they are written: tests/test_architecture.py checks every import against them, docs/architecture.md
draws them, and numba's cache of a soarobot kernel is stamped with every source file of its layer and the layers
below (:mod:`soarobot.foundation._numba_cache`), all the code numba can have compiled into it."""

from __future__ import annotations

import functools
from pathlib import Path

LAYERS = {  # a layer -> its packages of src/soarobot (a package's name covers its modules)
    "foundation": ("foundation",),
    "model": ("model",),
    "recursions": ("recursions",),
    "control and plant": ("control", "plant"),
    "simulation": ("simulation",),
    "study and sweep": ("study", "sweep", "identification", "render", "bench"),
    "cli": ("cli", "__main__"),  # __main__: python -m soarobot
}
RANK = {package: rank for rank, packages in enumerate(LAYERS.values()) for package in packages}


@functools.lru_cache(maxsize=None)
def files_up_to(package: str) -> tuple[str, ...]:
    """Every source file of the packages of ``package``'s layer and of the layers below it, sorted."""
    root = Path(__file__).resolve().parents[1]
    rank = RANK[package]
    below = [p for p, r in RANK.items() if r <= rank and (root / p).is_dir()]
    return tuple(sorted(str(f) for p in below for f in (root / p).rglob("*.py")))
