"""`make bench`: speed goals as ratios against a baseline measured in the same process.

Two kinds of benchmark module, each defining ``rows(tmp, quick) -> [(name, ratio, goal, detail)]``
(its docstring lists what it measures): the topics of this folder that belong to no family
(``TOPICS``: start-up, exported predictors, store encodings), and the module that each family's
manifest names (the adapter's ``benchmarks``). Families are those of the dataset configs in
``conf/`` and in every ``--conf`` folder (a family outside this repository: its config folder, with
its package importable), so a family adds its module to its manifest and edits nothing here.

    python -m benchmarks.run [--quick] [--family NAME] [--conf DIR ...]
"""

from __future__ import annotations

import argparse
import tempfile
from importlib import import_module
from pathlib import Path

TOPICS = {"cli": "benchmarks.cli", "export": "benchmarks.export", "frames": "benchmarks.frames"}
ROOT_CONF = Path(__file__).resolve().parents[1] / "conf"


def benchmark_modules(conf_dirs: list[Path] | None = None) -> dict[str, str]:
    """row label -> benchmark module: the topics, then every family whose manifest names one."""
    from pipelines.families.base import known_family_adapters

    families = known_family_adapters([ROOT_CONF, *(conf_dirs or [])])
    return dict(sorted({**TOPICS, **{name: f.benchmarks for name, f in families.items() if f.benchmarks}}.items()))


def family_modules(conf_dirs: list[Path] | None = None) -> list[str]:
    """The row labels ``make bench`` reports (topics and families)."""
    return list(benchmark_modules(conf_dirs))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="tiny sizes (checks the benchmarks run)")
    ap.add_argument("--family", default="all", help="which family's (or topic's) benchmarks to run")
    ap.add_argument("--conf", type=Path, action="append", default=[], help="a further config folder (holding dataset/<name>.yaml)")
    args = ap.parse_args()
    modules = benchmark_modules(args.conf)
    if args.family != "all" and args.family not in modules:
        ap.error(f"--family {args.family}: no benchmarks; choose from all, {', '.join(modules)}")
    rows: list[tuple[str, str, float, str, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, module in modules.items() if args.family == "all" else [(args.family, modules[args.family])]:
            folder = Path(tmp) / label
            folder.mkdir()
            rows += [(label, *row) for row in import_module(module).rows(folder, args.quick)]
    width = max(len(r[1]) for r in rows)
    fam = max(len(r[0]) for r in rows)
    print(f"{'family'.ljust(fam)}  {'benchmark'.ljust(width)}  ratio    goal                     detail")
    for family, name, ratio, goal, detail in rows:
        print(f"{family.ljust(fam)}  {name.ljust(width)}  {ratio:7.3f}  {goal.ljust(23)}  {detail}")


if __name__ == "__main__":
    main()
