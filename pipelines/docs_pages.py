"""The results pages of the documentation site, generated from the report files: ``python -m
pipelines.docs_pages`` (the dvc stage ``docs_results``, run by ``dvc repro``), so no figure on them is
typed by hand.

A YAML file (``docs/results.yaml``) lists the pages: per page its file name, title, a short intro and
the report files it shows, in order. A Markdown table (``.md``) is included verbatim under a heading
naming its file; a figure (``.png``) is copied to ``<out_dir>/img/<name>.png`` and embedded. The
output folder also gets an ``index.md`` linking every page. Every page says at its top that it is
generated and from where. Files are written atomically (a temporary file, then a rename), and files
of the output folder that the configuration no longer names are removed: the folder is generated
as a whole. A report file that does not exist stops the run with an error naming it (and the page
that lists it); nothing is written then.

``--check`` writes nothing: it exits with status 1 and names every page that differs from what the
reports give (changed, missing or left over), so a test or a reviewer can tell whether the
committed pages are the reports'.

The configuration::

    out_dir: docs/results            # relative to the root (the repository)
    index:
      title: Results
      intro: |
        ...
    pages:
      - name: <page>                 # docs/results/<page>.md
        title: <title>
        summary: one line for the index (optional)
        intro: |
          ...
        reports:
          - file: reports/<folder>/<table>.md
            title: <heading>
            note: text after the heading (optional)
          - file: reports/<folder>/<figure>.png
            title: <heading>
            name: <image name>       # optional; default: the path below its top folder, '/' -> '-'
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from core.errors import ConfigError
from core.files import atomic_write_bytes

DEFAULT_CONFIG = "docs/results.yaml"
COMMAND = "python -m pipelines.docs_pages"
TABLE, FIGURE = ".md", ".png"
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
PAGE_KEYS = {"name", "title", "summary", "intro", "reports"}
REPORT_KEYS = {"file", "title", "note", "name"}
TOP_KEYS = {"out_dir", "index", "pages"}


class DocsPagesError(ConfigError):
    """A configuration or report-file error, with a message that names the file."""


@dataclass(frozen=True)
class Report:
    file: str
    title: str
    note: str = ""
    name: str = ""

    @property
    def is_figure(self) -> bool:
        return self.file.endswith(FIGURE)

    @property
    def image(self) -> str:
        """The figure's path in the output folder, relative to it (``img/<name>.png``)."""
        return f"img/{self.name}{FIGURE}"


@dataclass(frozen=True)
class Page:
    name: str
    title: str
    intro: str = ""
    summary: str = ""
    reports: tuple[Report, ...] = ()


@dataclass(frozen=True)
class Config:
    out_dir: str
    index_title: str
    index_intro: str
    pages: tuple[Page, ...] = field(default=())

    def outputs(self) -> list[str]:
        """Every file the generator writes, relative to the root, pages first (index, then in order)."""
        pages = [f"{self.out_dir}/index.md"] + [f"{self.out_dir}/{p.name}.md" for p in self.pages]
        return pages + [f"{self.out_dir}/{r.image}" for p in self.pages for r in p.reports if r.is_figure]

    def report_files(self) -> list[str]:
        """Every report file the pages read, relative to the root, in page order."""
        return [r.file for p in self.pages for r in p.reports]


def _text(value, where: str) -> str:
    if value is None:
        return ""
    if not isinstance(value, str):
        raise DocsPagesError(f"{where} must be text, got {type(value).__name__}")
    return value.strip()


def _unknown(given: dict, allowed: set[str], where: str) -> None:
    extra = sorted(set(given) - allowed)
    if extra:
        raise DocsPagesError(f"unknown key(s) {extra} in {where} (allowed: {sorted(allowed)})")


def default_image_name(file: str) -> str:
    """``reports/a/b/c.png`` -> ``a-b-c``: the path below its top folder, unique as the paths are."""
    parts = Path(file).with_suffix("").parts
    return "-".join(parts[1:] if len(parts) > 1 else parts)


def load_config(path: str | Path) -> Config:
    """Read and check the pages' configuration (names, keys, report suffixes, unique outputs)."""
    path = Path(path)
    if not path.is_file():
        raise DocsPagesError(f"the results pages' configuration {path} does not exist")
    raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    if not isinstance(raw, dict):
        raise DocsPagesError(f"{path}: expected a mapping with {sorted(TOP_KEYS)}")
    _unknown(raw, TOP_KEYS, str(path))
    out_dir = str(raw.get("out_dir") or "docs/results").strip("/")
    index = raw.get("index") or {}
    _unknown(index, {"title", "intro"}, f"{path}: index")
    pages, names, images = [], set(), set()
    for i, p in enumerate(raw.get("pages") or []):
        where = f"{path}: pages[{i}]"
        if not isinstance(p, dict):
            raise DocsPagesError(f"{where} must be a mapping")
        _unknown(p, PAGE_KEYS, where)
        name = str(p.get("name") or "")
        if not NAME.match(name) or name == "index":
            raise DocsPagesError(f"{where}: page name {name!r} must be a file name (letters, digits, _ . -) other than 'index'")
        if name in names:
            raise DocsPagesError(f"{where}: page {name!r} is listed twice")
        names.add(name)
        reports = []
        for j, r in enumerate(p.get("reports") or []):
            rwhere = f"{where} ({name}): reports[{j}]"
            if isinstance(r, str):
                r = {"file": r}
            if not isinstance(r, dict) or not r.get("file"):
                raise DocsPagesError(f"{rwhere} must name a report file (file: reports/...)")
            _unknown(r, REPORT_KEYS, rwhere)
            file = str(r["file"])
            if Path(file).is_absolute() or ".." in Path(file).parts:
                raise DocsPagesError(f"{rwhere}: report file {file} must be a path inside the root")
            if not file.endswith((TABLE, FIGURE)):
                raise DocsPagesError(f"{rwhere}: report file {file} is neither a table ({TABLE}) nor a figure ({FIGURE})")
            img = str(r.get("name") or (default_image_name(file) if file.endswith(FIGURE) else ""))
            if file.endswith(FIGURE):
                if not NAME.match(img):
                    raise DocsPagesError(f"{rwhere}: image name {img!r} must be a file name (letters, digits, _ . -)")
                if img in images:
                    raise DocsPagesError(f"{rwhere}: image name {img!r} is used twice (give one of them a name:)")
                images.add(img)
            reports.append(Report(file=file, title=_text(r.get("title"), f"{rwhere}: title") or Path(file).stem,
                                  note=_text(r.get("note"), f"{rwhere}: note"), name=img))
        pages.append(Page(name=name, title=_text(p.get("title"), f"{where}: title") or name,
                          intro=_text(p.get("intro"), f"{where}: intro"), summary=_text(p.get("summary"), f"{where}: summary"),
                          reports=tuple(reports)))
    return Config(out_dir=out_dir, index_title=_text(index.get("title"), f"{path}: index.title") or "Results",
                  index_intro=_text(index.get("intro"), f"{path}: index.intro"), pages=tuple(pages))


def generated_note(config_path: str) -> str:
    """The line at the top of every generated page."""
    return (f"*Generated by `{COMMAND}` from the report files under `reports/` (the dvc stage `docs_results`, "
            f"run by `dvc repro`), as listed in `{config_path}`: do not edit this page.*")


def _block(text: str) -> list[str]:
    return [text, ""] if text else []


def render_page(page: Page, root: Path, config_path: str) -> tuple[str, dict[str, bytes]]:
    """The page's Markdown and its figures (output-relative path -> bytes)."""
    lines = [f"# {page.title}", "", generated_note(config_path), "", *_block(page.intro)]
    figures: dict[str, bytes] = {}
    for r in page.reports:
        src = root / r.file
        if not src.is_file():
            raise DocsPagesError(f"report file {r.file} (page {page.name!r}) does not exist under {root}: "
                                 f"run `dvc repro` (or the stage that writes it) first, or drop it from {config_path}")
        lines += [f"## {r.title}", "", f"`{r.file}`", "", *_block(r.note)]
        if r.is_figure:
            figures[r.image] = src.read_bytes()
            lines += [f"![{r.title}]({r.image})", ""]
        else:
            lines += [src.read_text(encoding="utf-8").strip("\n"), ""]
    return "\n".join(lines).rstrip("\n") + "\n", figures


def render_index(config: Config, config_path: str) -> str:
    lines = [f"# {config.index_title}", "", generated_note(config_path), "", *_block(config.index_intro)]
    for p in config.pages:
        lines.append(f"- [{p.title}]({p.name}.md)" + (f": {p.summary}" if p.summary else ""))
    return "\n".join(lines).rstrip("\n") + "\n"


def render(config: Config, root: Path, config_path: str = DEFAULT_CONFIG) -> dict[str, bytes]:
    """Every output file (root-relative path -> content); raises DocsPagesError on a missing report."""
    out: dict[str, bytes] = {f"{config.out_dir}/index.md": render_index(config, config_path).encode("utf-8")}
    figures: dict[str, bytes] = {}
    for page in config.pages:
        text, figs = render_page(page, root, config_path)
        out[f"{config.out_dir}/{page.name}.md"] = text.encode("utf-8")
        figures.update({f"{config.out_dir}/{k}": v for k, v in figs.items()})
    out.update(figures)
    return out


def existing_outputs(root: Path, out_dir: str) -> set[str]:
    """The generated kind of files now in the output folder: its pages and its img/ figures."""
    base = root / out_dir
    found = [p for p in base.glob("*.md") if p.is_file()] + [p for p in (base / "img").glob("*") if p.is_file() and not p.name.startswith(".")]
    return {p.relative_to(root).as_posix() for p in found}


def differences(expected: dict[str, bytes], root: Path, out_dir: str) -> list[str]:
    """One line per output file that differs from ``expected`` (changed, missing, or not generated)."""
    lines = []
    for rel, content in expected.items():
        path = root / rel
        if not path.is_file():
            lines.append(f"{rel}: missing")
        elif path.read_bytes() != content:
            lines.append(f"{rel}: differs from what the reports give")
    lines += [f"{rel}: not generated (no page or figure of the configuration)" for rel in sorted(existing_outputs(root, out_dir) - set(expected))]
    return lines


def write(expected: dict[str, bytes], root: Path, out_dir: str) -> list[str]:
    """Write every output atomically and remove the output folder's files no page names; returns the written paths."""
    for rel, content in expected.items():
        atomic_write_bytes(root / rel, content)
    for rel in sorted(existing_outputs(root, out_dir) - set(expected)):
        (root / rel).unlink()
    return list(expected)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=DEFAULT_CONFIG, help=f"the pages' configuration, relative to --root (default {DEFAULT_CONFIG})")
    parser.add_argument("--root", default=".", help="the repository root the paths are relative to (default: the current folder)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 naming every page that differs from the reports")
    args = parser.parse_args(argv)
    root = Path(args.root)
    try:
        config = load_config(root / args.config)
        expected = render(config, root, args.config)
    except DocsPagesError as err:
        print(f"{COMMAND}: error: {err}", file=sys.stderr)
        return 1
    if args.check:
        diff = differences(expected, root, config.out_dir)
        if diff:
            print(f"{COMMAND} --check: the results pages differ from what the reports give "
                  f"(run `{COMMAND}` or `dvc repro -s docs_results`):", file=sys.stderr)
            for line in diff:
                print(f"  {line}", file=sys.stderr)
            return 1
        print(f"{COMMAND} --check: {len(expected)} files in {config.out_dir} match the reports")
        return 0
    written = write(expected, root, config.out_dir)
    print(f"{COMMAND}: wrote {len(written)} files to {config.out_dir} ({len(config.pages)} pages + index)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
