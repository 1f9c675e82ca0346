"""Issue 24, item 5: the documentation. The README is short (the title, the two commands, what it is,
where the results are, links) and links nothing outside the repository; the rest is a MkDocs site
under docs/ that builds with ``--strict``; its results pages are generated from reports/ by
``python -m pipelines.docs_pages`` (the dvc stage docs_results), checked here on a synthetic reports
tree, and the committed pages are the ones dvc.lock's reports gave."""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from markdown.extensions.toc import slugify

from pipelines import docs_pages
from pipelines.docs_pages import DocsPagesError, load_config, main, render
from tests.conftest import ROOT

CONFIG = ROOT / "docs" / "results.yaml"
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE_SPAN = re.compile(r"`[^`\n]*`")


def _md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def _doc_files() -> list[Path]:
    return [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))


def _links(path: Path) -> list[str]:
    """The link targets of a Markdown file, outside code blocks and code spans."""
    text = CODE_SPAN.sub("", FENCE.sub("", path.read_text(encoding="utf-8")))
    return LINK.findall(text)


def _anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    return {slugify(m.group(1).strip(), "-") for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M)}


# --- the README ---------------------------------------------------------------------------------------


def test_readme_is_short_and_starts_with_the_title_and_the_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 150, f"README.md has {len(lines)} lines (at most 150: the rest belongs in docs/)"
    assert lines[0] == "# surgforce", lines[0]
    head = "\n".join(lines[:10])
    assert re.search(r"^make repro\b", head, re.M) and re.search(r"^make test\b", head, re.M), head


def test_no_link_leaves_the_repository_and_every_relative_link_resolves():
    bad = []
    for path in _doc_files():
        for target in _links(path):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):      # http(s), mailto: not a file
                continue
            file, _, anchor = target.partition("#")
            where = f"{path.relative_to(ROOT)}: {target}"
            if path.name == "README.md" and path.parent == ROOT and "../" in file:
                bad.append(f"{where} (goes up from the repository root)")
                continue
            dest = (path.parent / file).resolve() if file else path
            if ROOT.resolve() not in dest.parents and dest != ROOT.resolve():
                bad.append(f"{where} (outside the repository)")
            elif path.is_relative_to(ROOT / "docs") and (ROOT / "docs").resolve() not in dest.parents:
                bad.append(f"{where} (a docs page links outside docs/: the site would not have it)")
            elif not dest.exists():
                bad.append(f"{where} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                bad.append(f"{where} (no heading #{anchor} in {dest.relative_to(ROOT.resolve())})")
    assert bad == [], "\n".join(bad)
    for path in _doc_files():
        assert "../shared" not in path.read_text(encoding="utf-8"), path


def test_link_checker_catches_a_broken_link(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# A b\n\n[x](missing.md) `[y](skipped.md)` [z](#a-b) [w](https://example.org)\n\n```\n[v](in_code.md)\n```\n")
    assert _links(page) == ["missing.md", "#a-b", "https://example.org"]
    assert _anchors(page) == {"a-b"}


# --- the site -----------------------------------------------------------------------------------------


def test_mkdocs_build_strict(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env=dict(os.environ, NO_MKDOCS_2_WARNING="1"))
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    config = load_config(CONFIG)
    for page in config.pages:
        html = (site / "results" / page.name / "index.html").read_text(encoding="utf-8")
        tables = sum(1 for r in page.reports if not r.is_figure)
        assert html.count("<table") >= tables, page.name
        for r in page.reports:
            if r.is_figure:
                assert (site / "results" / r.image).is_file() and r.image in html, (page.name, r.image)
    assert not (site / "results.yaml").exists()            # the generator's configuration is not a page


def test_mkdocs_nav_names_every_page():
    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]

    def pages(node):
        if isinstance(node, str):
            yield node
        elif isinstance(node, list):
            for n in node:
                yield from pages(n)
        elif isinstance(node, dict):
            for n in node.values():
                yield from pages(n)

    listed = set(pages(nav))
    on_disk = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    assert listed == on_disk, (sorted(on_disk - listed), sorted(listed - on_disk))


# --- the generator on a synthetic reports tree ----------------------------------------------------------

SYNTHETIC = """\
out_dir: docs/results
index:
  title: Results
  intro: The tables.
pages:
  - name: alpha
    title: Alpha results
    summary: the alpha tables
    intro: |
      What alpha means.
    reports:
      - file: reports/a_tables/main.md
        title: Main table
        note: One note.
      - file: reports/a_tables/sub/curve.png
        title: Curve
  - name: beta
    title: Beta results
    reports:
      - file: reports/b_tables/t.md
        title: T
      - file: reports/b_tables/curve.png
        title: Curve
        name: beta_curve
"""
TABLE_A = "### main\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\nfootnote.\n"
TABLE_B = "### t\n\n| c |\n|---|\n| 3.5 |\n"
NOTE = ("*Generated by `python -m pipelines.docs_pages` from the report files under `reports/` (the dvc stage "
        "`docs_results`, run by `dvc repro`), as listed in `docs/results.yaml`: do not edit this page.*")
EXPECTED_ALPHA = f"""\
# Alpha results

{NOTE}

What alpha means.

## Main table

`reports/a_tables/main.md`

One note.

### main

| a | b |
|---|---|
| 1 | 2 |

footnote.

## Curve

`reports/a_tables/sub/curve.png`

![Curve](img/a_tables-sub-curve.png)
"""
EXPECTED_BETA = f"""\
# Beta results

{NOTE}

## T

`reports/b_tables/t.md`

### t

| c |
|---|
| 3.5 |

## Curve

`reports/b_tables/curve.png`

![Curve](img/beta_curve.png)
"""
EXPECTED_INDEX = f"""\
# Results

{NOTE}

The tables.

- [Alpha results](alpha.md): the alpha tables
- [Beta results](beta.md)
"""


@pytest.fixture()
def tree(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs/results.yaml").write_text(SYNTHETIC)
    for rel, data in (("reports/a_tables/main.md", TABLE_A.encode()), ("reports/a_tables/sub/curve.png", b"\x89PNG alpha"),
                      ("reports/b_tables/t.md", TABLE_B.encode()), ("reports/b_tables/curve.png", b"\x89PNG beta")):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(data)
    return tmp_path


def test_generator_writes_the_expected_pages(tree):
    (tree / "docs/results/img").mkdir(parents=True)
    (tree / "docs/results/img/dropped.png").write_bytes(b"old")      # a figure no page names any more
    (tree / "docs/results/gone.md").write_text("old page\n")
    assert main(["--root", str(tree)]) == 0
    out = tree / "docs/results"
    assert (out / "alpha.md").read_text() == EXPECTED_ALPHA
    assert (out / "beta.md").read_text() == EXPECTED_BETA
    assert (out / "index.md").read_text() == EXPECTED_INDEX
    assert (out / "img/a_tables-sub-curve.png").read_bytes() == b"\x89PNG alpha"
    assert (out / "img/beta_curve.png").read_bytes() == b"\x89PNG beta"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "alpha.md", "beta.md", "img", "img/a_tables-sub-curve.png", "img/beta_curve.png", "index.md"]   # no temp file, nothing stale
    config = load_config(tree / "docs/results.yaml")
    assert config.outputs() == ["docs/results/index.md", "docs/results/alpha.md", "docs/results/beta.md",
                                "docs/results/img/a_tables-sub-curve.png", "docs/results/img/beta_curve.png"]
    assert config.report_files() == ["reports/a_tables/main.md", "reports/a_tables/sub/curve.png", "reports/b_tables/t.md", "reports/b_tables/curve.png"]


def test_a_missing_report_is_named_and_nothing_is_written(tree, capsys):
    (tree / "reports/b_tables/t.md").unlink()
    with pytest.raises(DocsPagesError, match=r"report file reports/b_tables/t\.md \(page 'beta'\) does not exist"):
        render(load_config(tree / "docs/results.yaml"), tree)
    assert main(["--root", str(tree)]) == 1
    assert "reports/b_tables/t.md" in capsys.readouterr().err
    assert not (tree / "docs/results").exists()


def test_check_names_the_page_that_differs(tree, capsys):
    assert main(["--root", str(tree), "--check"]) == 1                  # nothing generated yet
    assert "docs/results/alpha.md: missing" in capsys.readouterr().err
    assert main(["--root", str(tree)]) == 0
    assert main(["--root", str(tree), "--check"]) == 0
    capsys.readouterr()
    (tree / "reports/a_tables/main.md").write_text(TABLE_A.replace("| 1 | 2 |", "| 1 | 3 |"))   # a report changed
    assert main(["--root", str(tree), "--check"]) == 1
    err = capsys.readouterr().err
    assert "docs/results/alpha.md: differs" in err and "beta.md" not in err
    assert main(["--root", str(tree)]) == 0
    (tree / "docs/results/beta.md").write_text(EXPECTED_BETA + "edited by hand\n")              # a page edited
    (tree / "docs/results/img/extra.png").write_bytes(b"x")
    assert main(["--root", str(tree), "--check"]) == 1
    err = capsys.readouterr().err
    assert "docs/results/beta.md: differs" in err and "docs/results/img/extra.png: not generated" in err
    assert (tree / "docs/results/img/extra.png").exists()               # --check writes and removes nothing


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("name: beta\n", "name: alpha\n"), r"page 'alpha' is listed twice"),
    (lambda s: s.replace("reports/b_tables/t.md", "reports/b_tables/t.csv"), r"t\.csv is neither a table"),
    (lambda s: s.replace("name: beta_curve", "name: a_tables-sub-curve"), r"image name 'a_tables-sub-curve' is used twice"),
    (lambda s: s.replace("title: T\n", "title: T\n        colour: red\n"), r"unknown key\(s\) \['colour'\]"),
    (lambda s: s.replace("reports/b_tables/t.md", "../outside.md"), r"must be a path inside the root"),
    (lambda s: s.replace("name: beta\n", "name: index\n"), r"other than 'index'"),
])
def test_configuration_errors_name_the_problem(tree, edit, message):
    (tree / "docs/results.yaml").write_text(edit(SYNTHETIC))
    with pytest.raises(DocsPagesError, match=message):
        load_config(tree / "docs/results.yaml")


def test_the_generator_names_no_family():
    """It is generic code (tests/repo/test_architecture.py checks every generic module the same way)."""
    from tests.repo.test_architecture import FAMILY_NAME

    assert not FAMILY_NAME.search(Path(docs_pages.__file__).read_text())


# --- the committed pages are the locked reports' ------------------------------------------------------


def _stage(name: str) -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][name]


def _paths(entries) -> list[str]:
    return [next(iter(e)) if isinstance(e, dict) else e for e in entries]


def test_dvc_stage_declares_every_page_and_every_report_it_reads():
    config = load_config(CONFIG)
    stage = _stage("docs_results")
    assert stage["cmd"] == "python -m pipelines.docs_pages"
    outs = _paths(stage["outs"])
    assert sorted(outs) == sorted(config.outputs()), "dvc.yaml docs_results outs != the files docs/results.yaml makes"
    assert all(isinstance(e, dict) and next(iter(e.values())).get("cache") is False for e in stage["outs"]), \
        "docs_results outs need cache: false (the pages are committed to git)"
    deps = stage["deps"]
    assert {"pipelines/docs_pages.py", "docs/results.yaml"} <= set(deps)
    folders = [d for d in deps if d.startswith("reports/")]
    missing = [f for f in config.report_files() if not any(f == d or f.startswith(d.rstrip("/") + "/") for d in folders)]
    assert missing == [], f"report files read by the pages but not deps of docs_results: {missing}"
    assert all(any(f.startswith(d + "/") or f == d for f in config.report_files()) for d in folders), "a dep no page reads"


def test_results_pages_are_committed_not_ignored():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    for rel in load_config(CONFIG).outputs():
        ignored = subprocess.run(["git", "check-ignore", "-q", rel], cwd=ROOT).returncode == 0
        assert not ignored, f"{rel} is gitignored: the results pages must be committed"
        assert (ROOT / rel).is_file(), f"{rel} is missing: run `dvc repro -s docs_results`"
    for page in load_config(CONFIG).pages:
        assert docs_pages.generated_note("docs/results.yaml") in (ROOT / "docs/results" / f"{page.name}.md").read_text().splitlines()[:3]


def test_committed_pages_are_those_of_the_locked_reports():
    lock = yaml.safe_load((ROOT / "dvc.lock").read_text())["stages"]
    assert "docs_results" in lock, "dvc.lock has no docs_results stage: run `dvc repro -s docs_results`"
    stage = lock["docs_results"]
    produced = {o["path"]: (name, o["md5"]) for name, st in lock.items() if name != "docs_results" for o in st.get("outs", [])}
    outs = {o["path"]: o["md5"] for o in stage["outs"]}
    assert sorted(outs) == sorted(load_config(CONFIG).outputs())
    for rel, md5 in outs.items():
        assert _md5(ROOT / rel) == md5, f"{rel} is not the file dvc.lock records: run `dvc repro -s docs_results` and commit"
    for dep in stage["deps"]:
        rel, md5 = dep["path"], dep["md5"]
        if rel.startswith("reports/"):
            assert rel in produced, f"{rel}: no stage of dvc.lock outputs it"
            assert produced[rel][1] == md5, f"{rel}: docs_results read {md5}, stage {produced[rel][0]} locked {produced[rel][1]}"
        else:
            assert _md5(ROOT / rel) == md5, f"{rel} changed since the pages were generated: run `dvc repro -s docs_results`"


def test_pages_match_the_local_reports():
    config = load_config(CONFIG)
    absent = [f for f in config.report_files() if not (ROOT / f).is_file()]
    if absent:
        pytest.skip(f"reports/ absent here ({absent[0]} ...: a fresh clone before `dvc pull` or `dvc repro`)")
    assert main(["--root", str(ROOT), "--check"]) == 0
