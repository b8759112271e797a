"""Count the private names (a leading underscore) that modules of src/soarobot import from one another.

    python scripts/private_imports.py [SRC] [-v]

Prints the total, per exporting module, and with -v every (importer, module, name). An attribute read such as
``chain._cache`` outside the module that owns it is counted apart, per attribute.
"""

from __future__ import annotations

import ast
import collections
import sys
from pathlib import Path


# the compiled model's module, which keeps it in the chain's cache (kinematics.kept/keep for everyone else), and the
# module of SerialChain, which declares the cache and copies it (SerialChain.own_copy)
OWNERS = ("soarobot/recursions/kinematics.py", "soarobot/model/chain.py")
NUMBA_OBJECTS = ("kernel", "v", "_run")  # a dispatcher's own _cache (numba's), not the chain's


def main() -> int:
    args = [a for a in sys.argv[1:] if not a.startswith("-")]
    src = Path(args[0] if args else Path(__file__).resolve().parents[1] / "src")
    found, cache = [], collections.Counter()
    for f in sorted((src / "soarobot").rglob("*.py")):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        me = f.relative_to(src).as_posix()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("soarobot")):
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        found.append((me, "." * node.level + (node.module or ""), a.name))
            elif (
                isinstance(node, ast.Attribute)
                and node.attr == "_cache"
                and me not in OWNERS
                and not (isinstance(node.value, ast.Name) and node.value.id in NUMBA_OBJECTS)
            ):
                cache[me] += 1
    print(f"{len(found)} private names imported across modules, {len({n for *_, n in found})} distinct")
    for module, k in collections.Counter(m.lstrip(".") for _, m, _ in found).most_common():
        print(f"  {k:4d} from {module}")
    print(
        f"{sum(cache.values())} reads of ._cache outside kinematics.py and chain.py (the cache's owners): {dict(cache)}"
    )
    if "-v" in sys.argv:
        for row in found:
            print("  ", *row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
