"""`make bench`: speed goals as ratios against a baseline measured in the same process.

Every module ``benchmarks/<family or topic>.py`` (e.g. ``frames``: store encodings) defines ``rows(tmp, quick) -> [(name, ratio, goal, detail)]``
(its docstring lists what it measures); this runner finds them by name, so a family adds its file
and edits nothing here.

    python -m benchmarks.run [--quick] [--family NAME]
"""

from __future__ import annotations

import argparse
import tempfile
from importlib import import_module
from pathlib import Path

HERE = Path(__file__).resolve().parent


def family_modules() -> list[str]:
    """The benchmark modules of this folder (every ``.py`` but the runner and the package file)."""
    return sorted(p.stem for p in HERE.glob("*.py") if p.stem not in ("run", "__init__"))


def main() -> None:
    families = family_modules()
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="tiny sizes (checks the benchmarks run)")
    ap.add_argument("--family", choices=["all", *families], default="all", help="which family's benchmarks to run")
    args = ap.parse_args()
    rows: list[tuple[str, str, float, str, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for family in families if args.family == "all" else [args.family]:
            folder = Path(tmp) / family
            folder.mkdir()
            rows += [(family, *row) for row in import_module(f"benchmarks.{family}").rows(folder, args.quick)]
    width = max(len(r[1]) for r in rows)
    fam = max(len(r[0]) for r in rows)
    print(f"{'family'.ljust(fam)}  {'benchmark'.ljust(width)}  ratio    goal                     detail")
    for family, name, ratio, goal, detail in rows:
        print(f"{family.ljust(fam)}  {name.ljust(width)}  {ratio:7.3f}  {goal.ljust(23)}  {detail}")


if __name__ == "__main__":
    main()
