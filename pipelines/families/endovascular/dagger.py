"""DAgger for the endovascular action network (``evaluate.py dataset=endovascular mode=dagger``):
the behaviour-cloned networks of one training fold (``dagger.training_data``, default multi-data
``multi/holdout``: the fold that holds out the navigation study's test phantoms) are improved round by
round on the closed-loop simulator (``pipelines.dagger``: the loop, its beta schedule and resume).

- Scenes: the fold's *training* phantoms (the phantoms of its training recordings) for the rollouts,
  its *validation* phantoms for the per-round success; a phantom of the validation or test split (the
  held-out instance ``navigation.test_index``) never hosts a rollout (checked, refused).
- Rollouts: the mixture policy (``DaggerPolicy``: the learner through the eye-hand servoing with the
  fold's force-mode CNN, the memoryless expert's action executed with probability beta), episodes
  run as the navigation study runs them (``NavigationStudy``, the same limits, in forked workers).
- Labels: the memoryless expert (``ExpertPlanner.label``) reads privileged simulator state (the
  route, the J bend, the physics events of the last action); the learner sees only its 64 x 64
  preprocessed frame (vessel contours, centre line, target disc, the wire) and, through the
  servoing, the force window.
- Training: the action network on the fold's training demonstrations plus every round's labelled
  states (``AggregatedActionData``: one pool, augmented as the demonstrations are), validated and
  early-stopped on the fold's validation demonstrations, from the previous round's weights
  (``dagger.init: warm``) or afresh (``scratch``), seeded per round; the training experiment's
  trainer, callbacks and datamodule settings.
- Output: ``<dagger.checkpoint_root>/<training_data>/action/best.ckpt`` (the round of best
  validation success), the curve (success vs round) as a table, a plot and mlflow metrics (step =
  round), ``reports/metrics/endovascular_dagger.json``.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, MissingFileError, UnknownNameError
from core.files import atomic_write_text
from datasets.endovascular.datamodule import AggregatedActionData, Demonstration, case_group, resize_frames
from datasets.seeding import indexed_seed, named_seed
from datasets.store.reader import RecordingStore
from models.checkpoint_io import load_lightning
from pipelines.closed_loop import file_digest, require_checkpoint, run_episodes
from pipelines.dagger import BetaSchedule, RoundResult, checkpoint_of, curve_rows, run_dagger, select_round
from pipelines.families.endovascular import sim_api
from pipelines.families.endovascular.navigation import NavigationStudy, simulator_code_digests, study_settings
from pipelines.families.endovascular.policies import DaggerPolicy, Networks, ServoPolicy, force_mode_fn
from pipelines.families.endovascular.servoing import AvoidSpec
from pipelines.fold_loop import with_overrides
from pipelines.metrics_files import write_metrics
from pipelines.size_settings import sized_section
from pipelines.statistics import rate_with_interval, wilson_interval
from pipelines.tables import write_table
from pipelines.tracking import COMMIT_TAG, KIND_TAG, SIZE_TAG, Tracker, config_hash, git_commit, tracker_from_config

log = logging.getLogger(__name__)


def dagger_settings(cfg: DictConfig) -> DictConfig:
    """``cfg.dagger`` with ``dagger.by_size.<size>`` on top; keys set on the command line win over the size's."""
    return sized_section(cfg, "dagger")


def dagger_checkpoint(cfg: DictConfig) -> Path:
    """Where the DAgger stage writes the selected action network."""
    dc = dagger_settings(cfg)
    return Path(str(dc.checkpoint_root)) / str(dc.training_data) / "action" / "best.ckpt"


def training_config(cfg: DictConfig, experiment: str, variant: str, extra: list[str] | None = None) -> DictConfig:
    """The training experiment's composed config (train.py's), at ``cfg.size``, with ``extra`` overrides
    (``dagger.train_overrides``) and the variant's."""
    from hydra import compose

    tcfg = compose("train", overrides=[f"experiment={experiment}", f"size={cfg.size}", f"paths.root={cfg.paths.root}",
                                       f"tracking.uri={cfg.tracking.uri}", "trainer.enable_progress_bar=false", *(extra or [])])
    var = OmegaConf.select(tcfg, f"protocol.variants.{variant}")
    if var is not None and var.get("overrides"):
        tcfg = with_overrides(tcfg, tuple(str(o) for o in var.overrides))
    return tcfg


def fold_split(report_dir: str | Path, experiment: str, fold: str) -> dict[str, list[str]]:
    """train / val / test recording ids of ``fold`` ('<variant>/<fold>') from the training experiment's folds.json
    (in its ``report_dir``)."""
    f = Path(report_dir) / "folds.json"
    if not f.exists():
        raise MissingFileError(f"{f} not found (the fold assignment of the training experiment); train it first: python train.py experiment={experiment}")
    folds = {x["name"]: x for x in json.loads(f.read_text())}
    if fold not in folds:
        raise UnknownNameError(f"dagger.training_data names fold '{fold}', which {f} does not have: {', '.join(sorted(folds))}")
    return {k: list(folds[fold][k]) for k in ("train", "val", "test")}


def scene_phantoms(manifest: pd.DataFrame, ids: list[str], cases: list[str], seed: int) -> dict[str, list[Any]]:
    """case -> the phantoms (rebuilt from kind and instance) of the recordings ``ids`` that host ``case``'s kinds."""
    from datasets.endovascular.phantom import make_phantom

    rows = manifest[manifest.recording_id.isin(ids)]
    cells = sorted({(str(k), int(i)) for k, i in zip(rows.phantom_kind, rows.phantom_index, strict=True)})
    out: dict[str, list[Any]] = {}
    for case in cases:
        kinds = sim_api.case_kinds(case)
        out[case] = [make_phantom(k, i, seed, plaque=case_group(case) == "III") for k, i in cells if k in kinds]
    return {c: p for c, p in out.items() if p}


def _loop_modules() -> list[Any]:
    """The modules whose code decides the rounds (a change starts DAgger afresh)."""
    import pipelines.dagger
    import pipelines.families.endovascular.policies
    import pipelines.families.endovascular.servoing

    return [pipelines.dagger, pipelines.families.endovascular.policies, pipelines.families.endovascular.servoing, sys.modules[__name__]]


def _tree(phantom: Any) -> str:
    """A phantom's vessel tree: its id without the plaque suffix ('medical-2p' and 'medical-2' share one)."""
    return str(phantom.id).removesuffix("p")


def _without(phantoms: dict[str, list[Any]], ids: set[str]) -> dict[str, list[Any]]:
    """``phantoms`` less those whose vessel tree (``_tree``) or id is in ``ids`` (cases left with none dropped)."""
    out = {c: [p for p in ps if str(p.id) not in ids and _tree(p) not in ids] for c, ps in phantoms.items()}
    return {c: ps for c, ps in out.items() if ps}


class EndovascularDagger:
    """The hooks of ``pipelines.dagger.run_dagger`` for one training fold."""

    def __init__(self, cfg: DictConfig, dc: DictConfig, nc: DictConfig) -> None:
        self.cfg, self.dc, self.nc = cfg, dc, nc
        self.experiment, self.fold = str(dc.experiment), str(dc.training_data)
        self.bc_root = Path(str(dc.bc_checkpoint_root)) / self.fold
        self.settings = sim_api.SimSettings.from_config(cfg)
        self.store = RecordingStore(str(cfg.dataset.store))
        man = self.store.manifest
        self.split = fold_split(str(dc.bc_report_dir), self.experiment, self.fold)
        seed = int(OmegaConf.select(cfg.dataset, "simulate.seed", default=0))
        self.cases = [str(c) for c in dc.cases]
        test = sim_api.held_out_phantoms(cfg, self.cases, int(nc.test_index))
        test_ids = {str(p.id) for ps in test.values() for p in ps}
        self.val_phantoms = _without(scene_phantoms(man, self.split["val"], self.cases, seed), test_ids)
        held = test_ids | {str(p.id) for ps in self.val_phantoms.values() for p in ps}
        # a phantom that hosts validation recordings too (a recording-level validation split: the smoke size) is validation only
        self.train_phantoms = _without(scene_phantoms(man, self.split["train"], self.cases, seed), {i.removesuffix("p") for i in held - test_ids})
        leaked = sorted({_tree(p) for ps in self.train_phantoms.values() for p in ps} & {i.removesuffix("p") for i in test_ids})
        if leaked:
            raise ConfigError(f"DAgger rollouts would run on the test phantoms {leaked} (fold {self.fold} trained on them); "
                             f"use the fold that holds out phantom index {nc.test_index}")
        if not self.train_phantoms or not self.val_phantoms:
            raise ConfigError(f"fold {self.fold} has no training or no validation phantom of cases {self.cases} "
                             f"(training: {sorted(self.train_phantoms)}, validation: {sorted(self.val_phantoms)})")
        self.force_ckpt = require_checkpoint(self.bc_root / "force" / "best.ckpt", "force-mode checkpoint")
        self.tcfg = training_config(cfg, self.experiment, self.fold.split("/")[0], [str(o) for o in dc.get("train_overrides") or []])
        self.avoid = AvoidSpec(float(nc.avoid.pull_back_mm), float(nc.avoid.rotate_deg))
        spin = nc.get("max_rotations")
        self.max_rotations = None if spin is None else int(spin)
        self._dm = None

    @property
    def initial(self) -> Path:
        return require_checkpoint(self.bc_root / "action" / "best.ckpt", "action network checkpoint")

    def fingerprint(self) -> str:
        """What the rounds depend on: the DAgger settings (not the number of rounds: more rounds extend a
        finished run), the episodes' limits and scenes, the simulator and its code, the networks, the
        training config of the fits."""
        keep = {k: v for k, v in OmegaConf.to_container(self.dc, resolve=True).items() if k not in ("by_size", "workers", "progress", "rounds")}
        nav = {k: OmegaConf.select(self.nc, k) for k in ("time_limit_s", "max_actions", "test_index")}
        train = {k: OmegaConf.to_container(self.tcfg[k], resolve=True) for k in ("trainer", "callbacks", "datamodule", "model") if k in self.tcfg}
        sim = {"physics": repr(self.settings.physics), "robot": repr(self.settings.robot), "render": self.settings.render}
        return config_hash({"dagger": keep, "navigation": nav, "train": train, "sim": sim, "seed": OmegaConf.select(self.tcfg, "seed"),
                            "bc": file_digest(self.initial), "force": file_digest(self.force_ckpt),
                            "avoid": [self.avoid.pull_back_mm, self.avoid.rotate_deg], "max_rotations": self.max_rotations,
                            "code": simulator_code_digests() + [file_digest(Path(m.__file__)) for m in _loop_modules()]})

    # -- policies --------------------------------------------------------------------------------
    def _learner(self, action_ckpt: Path) -> ServoPolicy:
        from models.endovascular.module import ActionModule, ForceModeModule

        action = load_lightning(ActionModule, action_ckpt)
        fm = load_lightning(ForceModeModule, self.force_ckpt)
        nets = Networks(action, force_mode_fn(fm), tuple(int(v) for v in action.hparams.input_hw), int(fm.hparams.window))
        return ServoPolicy({"multi": nets}, sim_api.actions(), self.avoid, by_case_group=False, max_rotations=self.max_rotations)

    def _study(self, phantoms: dict[str, list[Any]], reps: int, seed: int, build, keep: bool):
        cases = [c for c in self.cases if c in phantoms]
        return NavigationStudy(["learner"], cases, int(reps), int(seed), phantoms, build, self.settings, float(self.nc.time_limit_s),
                               int(self.nc.max_actions), keep_all_traces=keep)

    # -- hooks -----------------------------------------------------------------------------------
    def collect(self, learner: Path, beta: float, round_: int, out: Path) -> dict[str, float]:
        """Mixture rollouts on the training phantoms (seeded by the round); every visited state's image
        (at the action network's input size) and expert label into ``out`` (npz, atomically)."""
        policy = DaggerPolicy(self._learner(learner), lambda rng: sim_api.make_planner(str(self.dc.expert_style), rng), beta)
        # the case's phantoms in turn, continued from round to round: every training phantom hosts rollouts
        k = (round_ - 1) * int(self.dc.episodes_per_case)
        turned = {c: ps[k % len(ps):] + ps[:k % len(ps)] for c, ps in self.train_phantoms.items()}
        study = self._study(turned, int(self.dc.episodes_per_case), indexed_seed(int(self.dc.seed), (101, round_)), lambda c: policy, keep=True)
        eps = run_episodes(study, None, progress=self.cfg.get("progress"), workers=int(self.cfg.get("workers", 1)))
        hw = self._input_hw(learner)
        images, labels, episode, expert_exec, phantom = [], [], [], [], []
        for k, key in enumerate(eps.keys):
            data = eps.traces.kept[key]["policy_data"]
            if not len(data["labels"]):
                continue
            images.append(resize_frames(data["images"], hw))
            labels.append(data["labels"])
            expert_exec.append(data["executed_expert"])
            episode.append(np.full(len(data["labels"]), k))
            phantom.append(np.full(len(data["labels"]), eps.records[key]["phantom"]))
        frame = eps.frame()
        if not images:   # every episode ended before its first decision (a start in the target area)
            images, labels, episode, expert_exec, phantom = [np.zeros((0, *hw), np.uint8)], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], \
                [np.zeros(0, bool)], [np.zeros(0, str)]
        arrays = {"images": np.concatenate(images), "labels": np.concatenate(labels), "episode": np.concatenate(episode),
                  "executed_expert": np.concatenate(expert_exec), "phantom": np.concatenate(phantom).astype(str),
                  "case": frame.case.to_numpy().astype(str), "success": frame.success.to_numpy().astype(bool)}
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.stem}.tmp-{os.getpid()}.npz")
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, out)
        n = len(arrays["labels"])
        return {"n_states": float(n), "n_episodes": float(len(frame)), "success_rate": float(frame.success.mean()),
                "expert_share": float(arrays["executed_expert"].mean()) if n else float("nan")}

    def _input_hw(self, ckpt: Path) -> tuple[int, int]:
        from models.endovascular.module import ActionModule

        return tuple(int(v) for v in load_lightning(ActionModule, ckpt).hparams.input_hw)

    def datamodule(self):
        if self._dm is None:
            self._dm = instantiate(self.tcfg.datamodule)(self.store, self.split["train"], self.split["val"], self.split["test"])
            self._dm.setup()
        return self._dm

    def train(self, datasets: list[Path], init: Path, round_: int, folder: Path) -> tuple[Path, dict[str, float]]:
        """The action network on the training demonstrations + the labelled states of ``datasets``."""
        from models.endovascular.module import ActionModule
        from pipelines.stages import fit_lightning_stage

        dm = self.datamodule()
        extra = []
        for f in datasets:
            with np.load(f) as z:
                imgs, labels, ep = z["images"], z["labels"].astype(np.int64), z["episode"]
            for e in np.unique(ep):
                m = ep == e
                extra.append(Demonstration(f"dagger-{f.parent.name}-e{int(e)}", imgs[m], labels[m], np.zeros(0, np.float32), np.zeros(0, np.int64)))
        data = AggregatedActionData(dm, extra)
        L.seed_everything(named_seed(int(self.dc.seed), f"dagger_round_{round_}"), workers=True, verbose=False)
        init_module = load_lightning(ActionModule, init)
        module = init_module if str(self.dc.init) == "warm" else ActionModule(**dict(init_module.hparams))
        if str(self.dc.init) not in ("warm", "scratch"):
            raise ConfigError(f"dagger.init must be warm or scratch, got {self.dc.init!r}")
        run_id = self._round_run(round_)
        try:
            module, preds, files, fit = fit_lightning_stage(self.tcfg, module, data, run_id, folder, True, "", None)
        except BaseException:
            self.tracker.fail(run_id)
            raise
        test_acc = float("nan")
        if preds:
            y = np.concatenate([p["y"].numpy() for p in preds])
            pred = np.concatenate([p["pred"].numpy() for p in preds])
            test_acc = float((y == pred).mean())
        rec = fit.get("convergence")
        out = {"n_train_images": float(len(data.split("train").labels)), "test_action_accuracy": test_acc}
        if rec is not None:
            out.update({"best_epoch": float(rec.best_epoch), "still_improving": float(rec.still_improving)})
        self.tracker.log_metrics(run_id, out)
        self.tracker.complete(run_id)
        return Path(files[0]), out

    def evaluate(self, learner: Path, round_: int) -> dict[str, float]:
        """The learner's closed-loop success on the validation phantoms (the same seeds every round)."""
        # at least one episode on each validation phantom of a case (the same seeds every round)
        reps = max([int(self.dc.val_episodes_per_case)] + [len(ps) for ps in self.val_phantoms.values()])
        study = self._study(self.val_phantoms, reps, indexed_seed(int(self.dc.seed), (7, 1)), lambda c: self._learner(learner), keep=False)
        frame = run_episodes(study, None, progress=self.cfg.get("progress"), workers=int(self.cfg.get("workers", 1))).frame()
        frame = frame[frame.applicable.astype(bool)]
        k, n = int(frame.success.sum()), len(frame)
        lo, hi = wilson_interval(k, n)
        i_ii = frame[frame.case.map(case_group).isin(("I", "II"))]
        return {"val_success_rate": k / n if n else float("nan"), "val_n_success": float(k), "val_success_ci_low": lo, "val_success_ci_high": hi,
                "val_n_episodes": float(n), "val_success_rate_I_II": float(i_ii.success.mean()) if len(i_ii) else float("nan")}

    # -- tracking --------------------------------------------------------------------------------
    parent: str | None = None
    tracker: Tracker | None = None

    def _round_run(self, round_: int) -> str:
        assert self.tracker is not None and self.parent is not None
        return self.tracker.nested_run(self.parent, f"round_{round_}")


def dagger_stage(cfg: DictConfig) -> dict[str, float]:
    """Run (or resume) DAgger from the behaviour-cloned networks; write the selected action network,
    the curve (md / csv / png) and the metrics JSON; an mlflow parent run (kind ``dagger``) with the
    curve as metrics at step = round and one nested run per round's fit."""
    dc, nc = dagger_settings(cfg), study_settings(cfg)
    hooks = EndovascularDagger(cfg, dc, nc)
    out_dir = Path(str(cfg.paths.report_dir))
    work = Path(str(dc.checkpoint_root)) / str(dc.training_data) / "rounds"
    fingerprint = hooks.fingerprint()
    tracker = tracker_from_config(cfg)
    tags = {"surgforce.family": "endovascular", "surgforce.experiment": str(cfg.name), "surgforce.run_key": str(cfg.name),
            SIZE_TAG: str(cfg.size), COMMIT_TAG: git_commit()}
    stale = tracker.client.search_runs([tracker.experiment_id], filter_string=f"tags.`{KIND_TAG}` = 'dagger' and tags.`surgforce.run_key` = '{cfg.name}' "
                                       "and attributes.status = 'RUNNING'")
    for run in stale:   # a killed earlier attempt (a SIGKILL marks nothing): its parent and round runs
        for r in [run, *tracker.child_runs(run.info.run_id)]:
            if r.info.status == "RUNNING":
                tracker.client.set_terminated(r.info.run_id, status="KILLED")
    parent, _ = tracker.parent_run(str(cfg.name), fingerprint, tags, resume=False)
    tracker.set_tags(parent, {KIND_TAG: "dagger"})
    tracker.log_params(parent, {"dagger": OmegaConf.to_container(dc, resolve=True)})
    hooks.tracker, hooks.parent = tracker, parent

    def log_round(r: RoundResult) -> None:
        tracker.log_metrics(parent, {"val_success_rate": r.val_success, "n_aggregated": float(r.n_aggregated),
                                     **{k: v for k, v in r.metrics.items() if k != "val_success_rate"}}, step=r.round)

    try:
        logged: set[int] = set()

        def on_round(r: RoundResult) -> None:
            log_round(r)
            logged.add(r.round)

        results = run_dagger(hooks, hooks.initial, int(dc.rounds), BetaSchedule(float(dc.beta.start), float(dc.beta.decay)), work,
                             fingerprint, resume=bool(cfg.get("resume", True)), on_round=on_round)
        for r in results:   # rounds of an earlier attempt: this run's curve is complete too
            if r.round not in logged:
                log_round(r)
        chosen = select_round(results)
        target = dagger_checkpoint(cfg)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp")
        shutil.copyfile(checkpoint_of(work, chosen, hooks.initial), tmp)
        os.replace(tmp, target)
        paths = write_curve(results, chosen, out_dir, dc)
        summary = {"selected_round": float(chosen.round), "rounds": float(len(results) - 1),
                   "bc_val_success_rate": results[0].val_success, "selected_val_success_rate": chosen.val_success,
                   "n_aggregated": float(results[-1].n_aggregated)}
        write_metrics(str(cfg.paths.metrics_file), summary, headline_file=str(cfg.paths.headline_file))
        tracker.log_metrics(parent, summary)
        tracker.log_artifacts(parent, paths)
        tracker.complete(parent)
    except BaseException:
        tracker.fail(parent)
        raise
    log.info("DAgger: round %d selected (validation success %.3f; behaviour cloning %.3f) -> %s", chosen.round, chosen.val_success,
             results[0].val_success, target)
    return summary


def write_curve(results: list[RoundResult], chosen: RoundResult, out_dir: Path, dc: DictConfig) -> list[Path]:
    """The DAgger curve: validation success (with its Wilson interval) per round, table and plot."""
    import matplotlib.pyplot as plt

    from pipelines.plots import save_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = curve_rows(results)

    def pct(r: dict, key: str) -> str:
        return f"{100 * r.get(key, float('nan')):.0f}%"

    df = pd.DataFrame([{"Round": r["round"], "beta": "-" if r["round"] == 0 else f"{r['beta']:.3f}",
                        "States collected": r["n_states"], "Aggregated states": r["n_aggregated"],
                        "Rollout success (mixture)": "-" if r["round"] == 0 else pct(r, "rollout_success_rate"),
                        "Validation SR [95% CI]": rate_with_interval(int(r.get("val_n_success", 0)), int(r.get("val_n_episodes", 0))),
                        "Validation SR I + II": pct(r, "val_success_rate_I_II"),
                        "Test action accuracy (offline)": "-" if r["round"] == 0 else f"{r.get('test_action_accuracy', float('nan')):.3f}",
                        "selected": "yes" if r["round"] == chosen.round else ""} for r in rows])
    foot = (f"DAgger on fold {dc.training_data}: rollouts on its training phantoms ({int(dc.episodes_per_case)} episodes per case and round, "
            f"beta_i = {float(dc.beta.start):g} x {float(dc.beta.decay):g}^(i-1)), labels by the memoryless expert ({dc.expert_style}); "
            f"the learner retrained ({dc.init} start) on the demonstrations + all rounds' states; success on the validation phantoms "
            f"({int(dc.val_episodes_per_case)} episodes per case, the same seeds every round); round 0 = behaviour cloning. The round of "
            f"highest validation success is kept (the latest on a tie). The test phantoms host no rollout and select nothing; "
            f"the offline test accuracy is reported only.")
    paths = write_table(df, out_dir / "dagger_curve", title="DAgger: validation success per round", footnote=foot)
    atomic_write_text(out_dir / "dagger_curve_raw.csv", pd.DataFrame(rows).to_csv(index=False))
    fig, ax = plt.subplots(figsize=(5, 3.2))
    x = [r["round"] for r in rows]
    y = np.array([r.get("val_success_rate", np.nan) for r in rows])
    lo = np.array([r.get("val_success_ci_low", np.nan) for r in rows])
    hi = np.array([r.get("val_success_ci_high", np.nan) for r in rows])
    ax.fill_between(x, lo, hi, alpha=0.25, label="Wilson 95 % interval")
    ax.plot(x, y, "o-", label="validation success")
    ax.set_xlabel("DAgger round (0 = behaviour cloning)")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.set_xticks(x)
    ax.legend(fontsize=8)
    ax.set_title("DAgger: closed-loop success on the validation phantoms", fontsize=9)
    return [*(paths or []), out_dir / "dagger_curve_raw.csv", save_figure(fig, out_dir / "dagger_curve.png")]
