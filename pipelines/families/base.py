"""The family contract: what the fold loop (``train.py``) and ``evaluate.py`` ask of a family, with
defaults for what families share. A family is a package found by its name:

- ``datasets/<family>/``: ``schema`` (the store's channels), ``generate.simulate_from_config``,
  ``importer.import_from_config``, the datamodule (see ``datasets.plugins``);
- ``models/<family>/``: its networks and estimators;
- ``pipelines/families/<family>/adapter.py``: ``FAMILY``, a ``Family`` subclass (this contract),
  with its studies, tables and controllers beside it.

One mechanism finds a family, in this repository or outside it: its dataset config
(``conf/dataset/<name>.yaml``, or one on a Hydra search path) names the adapter module in
``dataset.adapter`` (default ``pipelines.families.<family>.adapter``) and the dataset package in
``dataset.package`` (default ``datasets.<family>``); the adapter's class is the manifest of the rest:
the datamodule, stages / models, evaluation, tables and studies as methods, the exporter and the
benchmarks as module names (``exporter``, ``benchmarks``). Nothing central lists the families:
``known_families`` reads the dataset configs of the config folders it is given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, MissingFileError, MissingModuleError
from datasets.plugins import dataset_package, family_function, import_if_present, load_schema
from datasets.store.reader import RecordingStore, open_store
from pipelines.protocols import Fold
from pipelines.stages import Stage, StageOutputs


@dataclass
class FoldEvaluation:
    """A family's evaluation of one fold's test (or validation) predictions: its metrics, its tables
    (file stem -> one row per prediction, or per recording; the fold loop writes each as
    ``<out_dir>/<stem>.csv``, ``pipelines.fold_loop.write_evaluation_tables``) and the plots it drew
    under ``out_dir``. A family computes; it does not write the predictions files."""

    metrics: dict[str, float]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    plots: list[Path] = field(default_factory=list)


class Family:
    """Base of every family adapter. Subclasses set ``name`` and ``main_metrics`` and implement
    ``datamodule``, ``build_module`` (or ``stages``) and ``evaluate`` (or ``evaluate_fold``)."""

    name: str = ""
    main_metrics: tuple[str, ...] = ()  # the columns of the per-fold table
    # the manifest's modules, by dotted name (None: the family has none of that kind)
    exporter: str | None = None    # export_specs(checkpoint: Path, cfg) -> list[ExportSpec] (evaluate.py mode=export)
    benchmarks: str | None = None  # rows(tmp: Path, quick: bool) -> [(name, ratio, goal, detail)] (make bench)

    # -- data -----------------------------------------------------------------------------------
    def simulate(self, cfg: DictConfig) -> Path:
        """Write the simulated store of ``cfg.size`` (the dataset package's ``generate`` module)."""
        return family_function(cfg.dataset, "generate", "simulate_from_config")(cfg)

    def ensure_store(self, cfg: DictConfig) -> RecordingStore:
        """The store at ``cfg.dataset.store``; simulated first when missing and ``simulate_if_missing``."""
        load_schema(cfg.dataset.family, dataset_package(cfg.dataset))  # the schema the reader checks the store against
        path = Path(cfg.dataset.store)
        if not path.exists():
            if not cfg.dataset.get("simulate_if_missing", True):
                raise MissingFileError(f"store {path} does not exist; run the simulate stage (python -m datasets.simulate dataset={cfg.dataset.name})")
            self.simulate(cfg)
        return open_store(path)

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> Any:
        """The fold's datamodule (a LightningDataModule with ``ids`` = {train, val, test} lists)."""
        raise NotImplementedError(f"family '{self.name}' defines no datamodule")

    def skip_reason(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> str | None:
        """Why ``fold`` cannot run with ``cfg`` on this store (e.g. a variant needs an input the
        recordings lack; the reason names the override that leaves it out), or None. The fold loop
        records such a fold as skipped, and the experiment's other folds and variants still run."""
        return None

    # -- the models of a fold ---------------------------------------------------------------------
    def build_module(self, cfg: DictConfig, dm: Any) -> Any:
        """The single model of a one-stage family: a LightningModule or a ``FoldEstimator``."""
        raise NotImplementedError(f"family '{self.name}' defines neither build_module nor stages")

    def stages(self, cfg: DictConfig, dm: Any) -> list[Stage]:
        """The ordered stages of a fold; by default one stage, ``build_module``."""
        return [Stage("model", lambda fitted: self.build_module(cfg, dm))]

    # -- evaluation -------------------------------------------------------------------------------
    def evaluate(self, cfg: DictConfig, dm: Any, preds: list, out_dir: Path) -> FoldEvaluation:
        """Metrics, prediction tables and plots (drawn under ``out_dir``) of the last stage's test predictions."""
        raise NotImplementedError(f"family '{self.name}' defines neither evaluate nor evaluate_fold")

    def evaluate_fold(self, cfg: DictConfig, dm: Any, outputs: StageOutputs, out_dir: Path) -> FoldEvaluation:
        """Metrics of a fold from all its stages; by default ``evaluate`` on the last stage."""
        last = outputs.last
        return self.evaluate(cfg, outputs.datamodules.get(last, dm), outputs.predictions[last], out_dir)

    def stage_metrics(self, stage: str, metrics: dict[str, float]) -> dict[str, float]:
        """The fold metrics that belong to ``stage`` (logged on the stage's nested run in a fold of
        several stages); by default none, and the stage's run holds its training curves only."""
        return {}

    def experiment_tables(self, cfg: DictConfig, folds: list[tuple[str, dict[str, float]]], out_dir: Path) -> list[Path]:
        """Tables of a finished experiment beyond the per-fold table (e.g. a paper's table)."""
        return []

    # -- evaluate.py ------------------------------------------------------------------------------
    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        """``evaluate.py mode=<name>`` -> function of the config (tables from mlflow, studies)."""
        return {}


def adapter_module(dataset_cfg: Any) -> str:
    """The adapter module of the dataset's family: ``dataset.adapter`` or ``pipelines.families.<family>.adapter``."""
    return str(dataset_cfg.get("adapter") or f"pipelines.families.{dataset_cfg.family}.adapter")


def load_family(dataset_cfg: Any) -> Family:
    """The family adapter of ``dataset_cfg`` (the ``dataset`` config node), found by its name."""
    name = adapter_module(dataset_cfg)
    module = import_if_present(name)
    if module is None:
        known = sorted(p.name for p in Path(__file__).parent.iterdir() if (p / "adapter.py").exists())
        raise MissingModuleError(f"unknown family '{dataset_cfg.family}': no adapter module {name}; families here: {', '.join(known)}")
    family = getattr(module, "FAMILY", None)
    if family is None:
        raise AttributeError(f"{name} defines no FAMILY (the family's Family subclass)")
    family = family() if isinstance(family, type) else family
    if not isinstance(family, Family):
        raise TypeError(f"{name}.FAMILY is not a pipelines.families.base.Family")
    if family.name != dataset_cfg.family:
        raise ConfigError(f"{name}.FAMILY is family '{family.name}', the dataset config says '{dataset_cfg.family}'")
    return family


def known_families(conf_dirs: list[Path] | None = None) -> dict[str, dict[str, Any]]:
    """family name -> its dataset config (the raw YAML mapping: ``family``, ``adapter``, ``package``...)
    of every ``<conf>/dataset/*.yaml`` in ``conf_dirs`` (default: this repository's ``conf``; a family
    outside it adds its own config folder, as ``hydra.searchpath`` does for train.py)."""
    import yaml

    found: dict[str, dict[str, Any]] = {}
    for conf in conf_dirs or [Path(__file__).resolve().parents[2] / "conf"]:
        for path in sorted(Path(conf, "dataset").glob("*.yaml")):
            node = yaml.safe_load(path.read_text()) or {}
            if isinstance(node, dict) and node.get("family"):
                found.setdefault(str(node["family"]), node)
    return found


def known_family_adapters(conf_dirs: list[Path] | None = None) -> dict[str, Family]:
    """family name -> its adapter (its manifest), for every family of ``known_families(conf_dirs)``."""
    return {name: load_family(OmegaConf.create({k: node.get(k) for k in ("family", "adapter", "package")}))
            for name, node in known_families(conf_dirs).items()}


def check_model_family(cfg: DictConfig) -> None:
    """Refuse a model of another family (``model.family`` against ``dataset.family``), naming the
    models of the dataset's family (the files of ``conf/model/<family>/``)."""
    model_family = cfg.model.get("family")
    if model_family is None or model_family == cfg.dataset.family:
        return
    conf = Path(__file__).resolve().parents[2] / "conf" / "model" / str(cfg.dataset.family)
    valid = sorted(f"{cfg.dataset.family}/{p.stem}" for p in conf.glob("*.yaml")) if conf.is_dir() else []
    raise ConfigError(f"model '{cfg.model.name}' belongs to family '{model_family}', the dataset to '{cfg.dataset.family}'; "
                     f"valid models: {', '.join(valid) or '(see the family documentation)'} (e.g. model={valid[0] if valid else '<family>/<model>'})")
