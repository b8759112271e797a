"""The optional parts of the install: the libraries that serve one command each, and the extra that brings them.

``pip install soarobot`` is enough for the models, the controllers, the plants, ``simulate`` and ``study``;
``soarobot[sweep]`` adds Dask and Parquet for ``soarobot sweep``, ``soarobot[identify]`` the convex solver of
``soarobot identify``. A command whose extra is missing says so in one line (:func:`require`).
"""

from __future__ import annotations

import importlib.util

from .errors import SoarobotError

EXTRAS = {  # extra -> the modules it installs (the import names of pyproject.toml's optional dependencies)
    "sweep": ("dask", "distributed", "pyarrow"),
    "identify": ("cvxpy", "clarabel"),
}


def missing(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported here."""
    return [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]


def require(extra: str, what: str) -> None:
    """Raise, naming the extra and the command to install it, when a module of ``extra`` is missing for ``what``."""
    absent = missing(extra)
    if absent:
        raise SoarobotError(
            f"{what} needs the {extra!r} extra ({', '.join(absent)} not installed): pip install 'soarobot[{extra}]'"
        )
