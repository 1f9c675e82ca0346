"""The import contract of the layout, checked on the source (every import, including those inside
functions):

- ``core`` (atomic writes, the registry, the user error types) imports no layer, and every layer may
  import it;
- layers go one way: ``pipelines`` may import ``models`` and ``datasets``; ``datasets`` may import
  ``models`` (a dataset may run a model as a feature extractor: a backbone's frozen features, the
  Kalman filter and RLS of a front end); ``models`` imports neither (networks and estimators know
  nothing of files, stores or folds); nothing in the three imports ``tests``, ``benchmarks`` or the
  entry points;
- no import cycle between files;
- generic modules (everything outside a family's package) name no family.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from tests.conftest import ROOT

PACKAGES = ("core", "datasets", "models", "pipelines", "ops")
ALLOWED = {"core": {"core"}, "datasets": {"core", "datasets", "models"}, "models": {"core", "models"},
           "pipelines": {"core", "pipelines", "models", "datasets"}, "ops": {"core", "ops"}}
FAMILIES = sorted(p.name for p in (ROOT / "pipelines" / "families").iterdir() if (p / "adapter.py").exists())


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_files() -> dict[str, Path]:
    files = [p for pkg in PACKAGES if (ROOT / pkg).is_dir() for p in (ROOT / pkg).rglob("*.py")] + [ROOT / "train.py", ROOT / "evaluate.py"]
    return {module_name(p): p for p in files}


def imports_of(path: Path, modules: dict[str, Path]) -> set[str]:
    """The repository modules ``path`` imports (``from a.b import c`` counts ``a.b.c`` when it is a module)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name in modules:
                out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    modules = source_files()
    return {m: imports_of(p, modules) - {m} for m, p in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph (as a path that ends where it starts), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_layers_go_one_way():
    bad = []
    for mod, deps in import_graph().items():
        top = mod.split(".")[0]
        if top not in ALLOWED:
            continue
        bad += [f"{mod} -> {d}" for d in deps if d.split(".")[0] not in ALLOWED[top]]
    assert bad == [], "imports against the layer rule:\n" + "\n".join(sorted(bad))


def test_no_import_cycle_between_files():
    # a package's __init__ is part of every import of its submodules; only the explicit edges count
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle or [])


def test_no_cycle_between_top_level_packages():
    graph: dict[str, set[str]] = {}
    for mod, deps in import_graph().items():
        graph.setdefault(mod.split(".")[0], set()).update(d.split(".")[0] for d in deps if d.split(".")[0] != mod.split(".")[0])
    assert find_cycle(graph) is None


def test_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def generic_files() -> list[Path]:
    """Files outside every family's packages (datasets/<f>/, models/<f>/, pipelines/families/<f>/)."""
    family_dirs = [ROOT / top / f for f in FAMILIES for top in ("datasets", "models", "pipelines/families")]
    return [p for p in source_files().values() if not any(d in p.parents for d in family_dirs)]


# a family's name, also inside identifiers such as scleral_lstm_h500 (only letters around it end it)
FAMILY_NAME = re.compile(r"(?<![A-Za-z])(" + "|".join(FAMILIES) + r")(?![A-Za-z])", re.IGNORECASE)
# the root configs choose the embedded default family; that line is a choice, not family code
DEFAULT_CHOICE = re.compile(r"^\s*- (dataset|model|importer): ")


def generic_configs() -> list[Path]:
    """Root configs and the config groups every family shares."""
    conf = ROOT / "conf"
    return (sorted(conf.glob("*.yaml")) + [p for g in ("protocol", "trainer", "callbacks", "tracking", "paths") for p in (conf / g).glob("*.yaml")]
            + sorted((conf / "hydra").rglob("*.yaml")))


def test_generic_modules_name_no_family():
    assert set(FAMILIES) >= {"scleral", "perforation", "palpation"}
    offenders = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in generic_files() + generic_configs()
                 for i, line in enumerate(p.read_text().splitlines(), 1) if FAMILY_NAME.search(line) and not DEFAULT_CHOICE.match(line)]
    assert offenders == [], "family names in generic modules:\n" + "\n".join(offenders)


def test_family_name_pattern():
    assert FAMILY_NAME.search("experiment=scleral_lstm_h500") and FAMILY_NAME.search("the Palpation paper")
    assert not FAMILY_NAME.search("perforations per system") and not FAMILY_NAME.search("sclerals")


def test_every_family_has_its_three_packages():
    for f in FAMILIES:
        for top in ("datasets", "models"):
            assert (ROOT / top / f / "__init__.py").exists(), f"{top}/{f}/ missing"
