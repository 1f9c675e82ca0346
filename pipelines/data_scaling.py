"""Data-scaling study: a family's main model and its strongest trivial baseline trained on a share of
each fold's training recordings (``protocol.train_fraction``, nested subsets, the same validation and
test recordings), one table and one figure of the test metric against the training share, with the
spread over folds (or over test groups, e.g. the unseen views of a one-fold protocol).

    python -m pipelines.data_scaling spec=conf/data_scaling/<family>.yaml [train=true]

``train=true`` runs ``train.py`` once per fraction (``<experiment>_frac<f>``, checkpoints and reports
under ``runs/<run>/``, default ``studies/runs/<spec name>``; a finished run is resumed, so a rerun
trains nothing); the table reads each run's ``reports/folds_table.csv`` (spread over folds) or
``reports/metrics.json`` (``keys``: a glob over metric names, e.g. the per-view RMSE, spread over
those). The spec names the rows:

    experiment: <recipe>          fractions: [0.25, 0.5, 1.0]     overrides: [<Hydra overrides>]
    metric: {name: <label>, higher_is_better: bool}
    rows: {<label>: {column: <folds_table column>, fold_prefix: <variant/> | "", keys: <glob, optional>}}
"""

from __future__ import annotations

import fnmatch
import json
import logging
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from core.errors import ConfigError
from core.files import atomic_write_text
from pipelines.tables import mean_sd, write_table

log = logging.getLogger(__name__)


def run_name(experiment: str, fraction: float) -> str:
    """``<experiment>_frac<percent>``: the run of one training share (``<experiment>_frac25``)."""
    return f"{experiment}_frac{int(round(100 * fraction))}"


def train_commands(spec: dict[str, Any], size: str, runs: Path, extra: list[str]) -> list[list[str]]:
    """One ``train.py`` command per fraction (the 100 % run is a run of its own too: same folds, its own name),
    its checkpoints and reports under ``runs/<run name>/``."""
    cmds = []
    for f in spec["fractions"]:
        name = run_name(spec["experiment"], f)
        cmds.append([sys.executable, "train.py", f"experiment={spec['experiment']}", f"size={size}", f"name={name}",
                     f"+protocol.train_fraction={f}", "trainer.enable_progress_bar=false", f"paths.checkpoint_dir={runs / name / 'checkpoints'}",
                     f"paths.report_dir={runs / name / 'reports'}", f"paths.metrics_file={runs / name / 'reports' / 'metrics.json'}",
                     f"paths.headline_file={runs / name / 'reports' / 'headline.json'}",
                     *spec.get("overrides", []), *extra])
    return cmds


def row_values(runs: Path, name: str, row: dict[str, Any]) -> np.ndarray:
    """The per-fold (or per-key) test values of one row of run ``name``."""
    if row.get("keys"):
        metrics = json.loads((runs / name / "reports" / "metrics.json").read_text())
        values = np.array([v for k, v in sorted(metrics.items()) if fnmatch.fnmatch(k, row["keys"])], float)
        if not len(values):
            raise ConfigError(f"run {name}: no metric matches '{row['keys']}' in {runs / name / 'reports' / 'metrics.json'}")
        return values
    path = runs / name / "reports" / "folds_table.csv"
    table = pd.read_csv(path)
    prefix = str(row.get("fold_prefix", ""))
    folds = table[table["fold"].astype(str).str.startswith(prefix) & ~table["fold"].astype(str).str.rpartition("/")[2].isin(["mean", "sd"])]
    if folds.empty or row["column"] not in folds:
        raise ConfigError(f"run {name}: no fold rows '{prefix}*' with column '{row['column']}' in {path}")
    return folds[row["column"]].to_numpy(float)


def scaling_frame(spec: dict[str, Any], runs: Path) -> pd.DataFrame:
    """Long table: row label, training share, n training recordings (mean over folds), values (mean, SD, n)."""
    out = []
    for f in spec["fractions"]:
        name = run_name(spec["experiment"], f)
        for label, row in spec["rows"].items():
            v = row_values(runs, name, row)
            out.append({"row": label, "fraction": float(f), "mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                        "n": int(len(v)), "run": name})
    return pd.DataFrame(out)


def crossing_note(df: pd.DataFrame, model: str, baseline: str, higher_is_better: bool) -> str:
    """Where the model passes the baseline, if it does, on the means."""
    m = df[df["row"] == model].set_index("fraction")["mean"]
    b = df[df["row"] == baseline].set_index("fraction")["mean"]
    better = (m > b) if higher_is_better else (m < b)
    if better.all():
        return f"{model} beats {baseline} at every training share."
    if not better.any():
        return f"{model} does not beat {baseline} at any training share measured (the crossing, if any, lies beyond 100 %)."
    shares = sorted(better.index)
    if bool(better[shares[-1]]):
        first = min(f for f in shares if all(better[g] for g in shares if g >= f))
        return f"{model} beats {baseline} from {100 * first:.0f} % of the training recordings on."
    wins = ", ".join(f"{100 * f:.0f} %" for f in shares if better[f])
    return f"{model} beats {baseline} at {wins} of the training recordings but not at {100 * shares[-1]:.0f} %."


def write_study(spec: dict[str, Any], runs: Path, out_dir: Path) -> list[Path]:
    """The table (Markdown / CSV / LaTeX) and the figure of one family's study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = scaling_frame(spec, runs)
    metric = spec["metric"]
    labels = list(spec["rows"])
    wide = pd.DataFrame({"training share": [f"{100 * f:.0f} %" for f in spec["fractions"]]})
    for label in labels:
        sub = df[df["row"] == label].set_index("fraction")
        wide[label] = [mean_sd(sub.loc[float(f), "mean"], sub.loc[float(f), "sd"], 3) for f in spec["fractions"]]
    note = crossing_note(df, labels[0], labels[1], bool(metric["higher_is_better"])) if len(labels) > 1 else ""
    spread = "test groups" if any(r.get("keys") for r in spec["rows"].values()) else "folds"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = write_table(wide, out_dir / "data_scaling", title=f"{spec['experiment']}: test {metric['name']} against the share of training recordings",
                        footnote=f"mean ± SD over {spread}; each share keeps a nested random subset of every fold's training recordings "
                                 f"(same validation and test recordings). {note}")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for label in labels:
        sub = df[df["row"] == label].sort_values("fraction")
        ax.errorbar(100 * sub["fraction"], sub["mean"], yerr=sub["sd"], marker="o", capsize=3, label=label)
    ax.set_xlabel("training recordings used (%)")
    ax.set_ylabel(f"test {metric['name']}")
    ax.set_title(spec["experiment"])
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = out_dir / "data_scaling.png"
    tmp = png.with_name(".data_scaling.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(png)
    long_csv = out_dir / "data_scaling_long.csv"
    atomic_write_text(long_csv, df.to_csv(index=False))
    return [*paths, png, long_csv]


def main(argv: list[str]) -> None:
    args = OmegaConf.from_dotlist(argv)
    spec = OmegaConf.to_container(OmegaConf.load(str(args.spec)), resolve=True)
    size = str(args.get("size", "default"))
    study = Path(str(args.spec)).stem
    runs = Path(str(args.get("runs", f"studies/runs/{study}")))
    if bool(args.get("train", False)):
        for cmd in train_commands(spec, size, runs, list(args.get("overrides", []) or [])):
            log.info("running %s", " ".join(cmd[1:]))
            subprocess.run(cmd, check=True)
    out = Path(str(args.get("out", f"studies/reports/{study}")))
    for p in write_study(spec, runs, out):
        print(p)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    main(sys.argv[1:])
