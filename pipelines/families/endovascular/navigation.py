"""The closed-loop navigation study of the endovascular paper (Sec. 3), on the closed-loop harness
(``pipelines.closed_loop``): conditions (navigation methods) x cases (subjects) x episodes, on the
held-out phantoms of one leave-one-phantom-out fold, common random numbers across conditions (the
same start perturbation, sensor noise and render noise for every method in one (case, episode)).

An episode: the case's scenario on a test phantom (its start state), the guidewire simulator, the
policy deciding one action at a time (its image rendered from the current state, the operating force
measured by the simulator) until the tip reaches the target area (success), the robot time exceeds
``time_limit_s`` (100 s, the paper), ``max_actions`` decisions were made or the policy has nothing
left to do (a replayed sequence that ran out). Times are robot time on the simulator's clock
(``sim.time_s``: each action's duration from the robot's speeds, rounded by the simulator to whole
physics steps), not the wall time of the computation.

Conditions (``navigation.conditions``):
  ``cnn_case``            eye-hand servoing, networks trained on the tested case group's data (case I
                          data for case I tests, case II for II, case III for III);
  ``cnn_multi``           the same with networks trained on multi-data (behaviour cloning, BC);
  ``cnn_multi_dagger``    the multi-data action network after DAgger (``mode=dagger``), the same force-mode CNN;
  ``cnn_multi_threshold`` the multi-data action network with the force-threshold baseline in place
                          of the force-mode CNN (the paper's argument: a threshold is not enough);
  ``push_servo``          the trivial baseline of the action network: always push, with the same
                          multi-data force-mode CNN and avoiding manoeuvre (what the image adds);
  ``yang_<case>``         Yang et al.'s fixed sequence generated from <case>'s reference start;
  ``random``              a random action each decision;
  ``expert``              the expert planner (the demonstrator): the upper bound.
A condition that does not apply to a case (Yang on case III, Yang's case I sequence on case II)
gives a record with ``applicable = false`` and no simulation.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, MissingFileError, UnknownNameError
from core.files import atomic_write_text
from datasets.endovascular.datamodule import case_group
from datasets.seeding import indexed_seed
from datasets.store.writer import manifest_csv_path
from models.checkpoint_io import load_lightning
from pipelines.closed_loop import ClosedLoopStudy, Episode, EpisodeKey, Traces, file_digest, require_checkpoint, run_study
from pipelines.families.endovascular import sim_api
from pipelines.families.endovascular.plots import plot_force_traces, plot_operating_times, plot_trajectories
from pipelines.families.endovascular.policies import EpisodeState, ExpertPolicy, FixedSequencePolicy, Networks, RandomPolicy, ServoPolicy, force_mode_fn
from pipelines.families.endovascular.servoing import AvoidSpec
from pipelines.families.endovascular.tables import write_study_tables
from pipelines.size_settings import sized_section
from pipelines.statistics import wilson_interval

log = logging.getLogger(__name__)

CNN_CONDITIONS = ("cnn_case", "cnn_multi", "cnn_multi_dagger", "cnn_multi_threshold", "push_servo")
MULTI_CONDITIONS = ("cnn_multi", "cnn_multi_dagger", "cnn_multi_threshold", "push_servo")   # the multi-data fold's networks


def simulator_code_digests() -> list[str]:
    """Digests of the simulator's code (datasets/endovascular: physics, rendering, planner): episodes
    of other physics are not resumed."""
    code = sorted(Path(sim_api.__file__).resolve().parents[3].joinpath("datasets", "endovascular").glob("*.py"))
    return [file_digest(p) for p in code]


def condition_label(condition: str) -> str:
    """Human name of a condition for tables and plots."""
    if condition.startswith("yang_"):
        return f"Yang's method (fixed sequence, case {condition[5:]} data)"
    return {"cnn_case": "Ours (CNN servoing, case data, BC)", "cnn_multi": "Ours (CNN servoing, multi-data, BC)",
            "cnn_multi_dagger": "Ours (CNN servoing, multi-data, BC + DAgger)",
            "cnn_multi_threshold": "CNN actions + force threshold (multi-data)", "random": "Random policy",
            "push_servo": "Always push + force-mode CNN avoid (multi-data)",
            "expert": "Expert planner (upper bound)"}.get(condition, condition)


class NavigationStudy(ClosedLoopStudy):
    """Conditions x cases x ``reps`` episodes; records per episode (success, robot time, actions,
    avoiding attempts, wrong-branch entries and recoveries, peak force). ``only_cases``: condition ->
    the cases it runs (the others: end ``not_applicable``); ``max_reps``: condition -> fewer episodes
    per case than ``reps`` (``navigation.episodes_of``; the rest: end ``not_run``); neither counts in
    the rates."""

    kind = "navigation"

    @property
    def headline_metrics(self) -> list[str]:
        """Success rate and average operating time per condition, over all cases (the Table 1 columns)."""
        return [f"{k}.{_safe(c)}" for c in self.conditions for k in ("success_rate", "aot_s")]

    def __init__(self, conditions: list[str], cases: list[str], reps: int, seed: int, phantoms: dict[str, list[Any]],
                 build_policy, settings: sim_api.SimSettings, time_limit_s: float = 100.0, max_actions: int = 400,
                 checkpoints: list[Path] | None = None, params: dict[str, Any] | None = None, plot_cfg: dict[str, Any] | None = None,
                 footnote: str = "", only_cases: dict[str, list[str]] | None = None, max_reps: dict[str, int] | None = None,
                 keep_all_traces: bool = False) -> None:
        unknown = [c for c in cases if c not in phantoms]
        if unknown:
            raise UnknownNameError(f"no test phantom for case(s) {unknown}")
        self.conditions, self.subjects, self.reps = list(conditions), list(cases), int(reps)
        self.base_seed, self.phantoms, self.build_policy = int(seed), phantoms, build_policy
        self.settings = settings
        self.time_limit_s, self.max_actions = float(time_limit_s), int(max_actions)
        self.checkpoints, self._params, self.plot_cfg, self.footnote = list(checkpoints or []), params or {}, plot_cfg or {}, footnote
        self.only_cases = {str(k): [str(c) for c in v] for k, v in (only_cases or {}).items()}
        self.max_reps = {str(k): int(v) for k, v in (max_reps or {}).items()}   # condition -> its episodes per case (fewer than reps)
        self.keep_all_traces = bool(keep_all_traces)   # every episode's trace returned (DAgger reads its policy data)

    # -- episodes ----------------------------------------------------------------------------------
    def seed(self, subject: str, rep: int) -> int:
        return indexed_seed(self.base_seed, (7_907, self.subjects.index(subject) + 1), (31, rep))

    def policy(self, condition: str) -> Any:
        return self.build_policy(condition)

    def phantom_of(self, case: str, rep: int) -> Any:
        """The test phantom of episode ``rep`` of ``case`` (the case's phantoms in turn)."""
        options = self.phantoms[case]
        return options[rep % len(options)]

    def episode(self, key: EpisodeKey, policy: Any) -> Episode:
        case = key.subject
        phantom = self.phantom_of(case, key.rep)
        base = {"condition": key.condition, "case": case, "case_group": case_group(case), "rep": key.rep, "seed": key.seed,
                "phantom": str(phantom.id)}
        skipped = not policy.applies(case) or case not in self.only_cases.get(key.condition, [case])
        if skipped or key.rep >= self.max_reps.get(key.condition, self.reps):
            return Episode({**base, "applicable": False, "success": False, "time_s": float("nan"), "n_actions": 0, "n_avoid": 0,
                            "started_in_wrong_branch": False, "entered_wrong_branch": False, "recovered": False, "max_force_n": float("nan"),
                            "end": "not_applicable" if skipped else "not_run"}, None)
        scenario = sim_api.make_scenario(phantom, case, np.random.default_rng(key.seed))
        sim = sim_api.make_sim(phantom, self.settings, key.seed + 1)
        sim.reset(sim_api.start_of(scenario))
        render_rng = np.random.default_rng(key.seed + 3)
        ep = EpisodeState(sim, phantom, case, np.random.default_rng(key.seed + 2), lambda: sim_api.observe(sim, self.settings, render_rng))
        policy.reset(ep)
        started_wrong = bool(sim.in_wrong_branch())
        tips, actions, times = [np.asarray(sim.tip_xy(), float)], [], []
        entered_wrong, success, end = False, bool(sim.reached_target()), "time_limit"
        was_wrong = started_wrong
        while not success and sim.time_s < self.time_limit_s:
            if len(actions) >= self.max_actions:
                end = "max_actions"
                break
            a = policy.act(ep)
            if a is None:
                end = "sequence_ended"
                break
            times.append(float(sim.time_s))      # the simulator's clock: actions last whole physics steps
            sim.apply(int(a))
            actions.append(int(a))
            tips.append(np.asarray(sim.tip_xy(), float))
            wrong = bool(sim.in_wrong_branch())
            entered_wrong |= wrong and not was_wrong
            was_wrong = wrong
            success = bool(sim.reached_target()) and sim.time_s <= self.time_limit_s
        if success:
            end = "target"
        force = np.asarray(sim.force_history(), float)
        n_avoid = int(getattr(policy, "n_avoid", 0))
        record = {**base, "applicable": True, "success": success, "time_s": float(sim.time_s), "n_actions": len(actions), "n_avoid": n_avoid,
                  "started_in_wrong_branch": started_wrong, "entered_wrong_branch": entered_wrong,
                  "recovered": bool(success and (entered_wrong or started_wrong)),
                  "max_force_n": float(np.abs(force).max()) if len(force) else 0.0, "end": end}
        decisions = policy.decisions() if hasattr(policy, "decisions") else []
        trace = {"tips": np.asarray(tips), "actions": np.asarray(actions, int), "force": force, "phantom": phantom,
                 "sample_hz": self.settings.sample_hz, "decisions": decisions, "tip_track": np.asarray(sim.tip_track()),
                 "events": np.asarray(sim.event_history(), bool) if hasattr(sim, "event_history") else np.zeros(0, bool),
                 "decision_times": np.asarray(times, float)}
        if hasattr(policy, "episode_data"):     # what a policy collected (DAgger: the visited states and the expert's labels)
            trace["policy_data"] = policy.episode_data()
        return Episode(record, trace)

    def fingerprint(self) -> list[str]:
        """Digests of the networks' checkpoints and of the phantom's code (physics, rendering, planner):
        a journal of episodes run with other physics is not resumed."""
        return [file_digest(p) for p in self.checkpoints] + simulator_code_digests()

    # -- reports -------------------------------------------------------------------------------
    def tables(self, frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
        atomic_write_text(out_dir / "episodes.csv", frame.to_csv(index=False))
        return write_study_tables(frame, out_dir, self.footnote)

    def plots(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame], traces: Traces, out_dir: Path) -> list[Path]:
        """Fig. 9 / 10 style: the tip trajectory and operating force of one episode of ``plots.case``
        under the servoing condition beside the expert (the first episode the servo solved, else the first);
        the distribution of operating times (Fig. 8) of case III."""
        paths = []
        case = str(self.plot_cfg.get("case", self.subjects[-1]))
        servo = str(self.plot_cfg.get("condition", "cnn_multi"))
        shown = [c for c in (servo, "expert") if c in self.conditions]
        if case in self.subjects and shown:
            rows = frame[(frame.condition == shown[0]) & (frame.case == case)]
            ok = rows[rows.success]
            rep = int(ok.rep.iloc[0]) if len(ok) else 0
            eps = {c: traces(c, case, rep) for c in shown}
            eps = {c: t for c, t in eps.items() if t is not None}
            if eps:
                labels = {c: condition_label(c) for c in eps}
                paths.append(plot_trajectories(eps, labels, out_dir / "fig9_trajectories.png", title=f"Case {case}, episode {rep}: guidewire tip trajectories"))
                paths.append(plot_force_traces(eps, labels, out_dir / "fig10_force.png", title=f"Case {case}, episode {rep}: operating force"))
        iii = frame[frame.case.map(case_group).eq("III") & frame.applicable]
        if len(iii):
            paths.append(plot_operating_times(iii, [c for c in self.conditions if c in set(iii.condition)], condition_label,
                                              out_dir / "case3_operating_times.png", self.time_limit_s))
        return paths

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        """``<metric>.<condition>`` over all cases and ``<metric>.<condition>.<case>`` (success_rate,
        aot_s, counts; see ``_rates``; 'yang_I(a)' -> 'yang_I_a', 'II(c)' -> 'II_c': mlflow's names),
        the parent run's metrics and the metrics JSON."""
        out: dict[str, float] = {}
        for c in self.conditions:
            overall, per_case = condition_rates(frame[frame.condition == c])
            out.update({f"{k}.{_safe(c)}": v for k, v in overall.items()})
            out.update({f"{k}.{_safe(c)}.{case}": v for case, m in per_case.items() for k, v in m.items()})
        out["n_cases"] = float(len(self.subjects))
        out["episodes_per_case"] = float(self.reps)
        return out

    def condition_metrics(self, condition: str, rows: pd.DataFrame) -> dict[str, float]:
        """The nested run of a condition: ``<metric>`` over all cases, ``<metric>.<case>`` per case."""
        overall, per_case = condition_rates(rows)
        return {**overall, **{f"{k}.{case}": v for case, m in per_case.items() for k, v in m.items()}}

    def params(self) -> dict[str, Any]:
        return self._params

    def keep_trace(self, key: EpisodeKey) -> bool:
        if self.keep_all_traces:
            return True
        return key.subject == str(self.plot_cfg.get("case", "")) and key.condition in (str(self.plot_cfg.get("condition", "cnn_multi")), "expert")


def _loggable(node: Any) -> Any:
    """The study settings as mlflow params: every mapping key made safe at any depth (a condition key
    of ``episodes_of``: 'yang_I(a)' -> 'yang_I_a'); values as they are."""
    if isinstance(node, dict):
        return {_safe(str(k)): _loggable(v) for k, v in node.items()}
    return node


def _safe(case: str) -> str:
    """'II(c)' -> 'II_c' (an mlflow metric name)."""
    return str(case).replace("(", "_").replace(")", "")


def condition_rates(rows: pd.DataFrame) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """The applicable episodes' rates over all cases and per case ('II(c)' -> 'II_c')."""
    rows = rows[rows.applicable.astype(bool)]
    per_case = {_safe(case): {k: v for k, v in _rates(r).items() if k in ("success_rate", "success_ci_low", "success_ci_high", "aot_s",
                                                                          "n_success", "n_episodes")}
                for case, r in rows.groupby("case", sort=False)}
    return _rates(rows), per_case


def _rates(rows: pd.DataFrame) -> dict[str, float]:
    """success_rate, aot_s (mean robot time of the successes), counts, avoiding attempts, peak force."""
    n = len(rows)
    ok = rows[rows.success.astype(bool)]
    wrong = rows[rows.entered_wrong_branch.astype(bool)]
    lo, hi = wilson_interval(len(ok), n)
    return {"success_rate": float(len(ok) / n) if n else float("nan"), "success_ci_low": lo, "success_ci_high": hi,
            "aot_s": float(ok.time_s.mean()) if len(ok) else float("nan"),
            "aot_sd_s": float(ok.time_s.std(ddof=1)) if len(ok) > 1 else float("nan"),
            "n_success": float(len(ok)), "n_episodes": float(n), "n_wrong_branch": float(len(wrong)),
            "n_recovered": float(wrong.success.astype(bool).sum()), "mean_avoid": float(rows.n_avoid.mean()) if n else float("nan"),
            "max_force_n": float(rows.max_force_n.max()) if n else float("nan")}


# ------------------------------------------------------------------------------------------- building

def load_networks(nc: DictConfig, variant: str, force: str, action_ckpt: Path | None = None) -> Networks:
    """The trained networks of one training set (``variant`` = '<variant>/<fold>' of the training
    experiment): the action module (``action_ckpt`` in place of the variant's, e.g. DAgger's) and the
    force mode (``force``: cnn | threshold | none)."""
    from models.endovascular.baselines import ThresholdForceMode
    from models.endovascular.module import ActionModule, ForceModeModule

    root = Path(str(nc.checkpoint_root)) / variant
    if action_ckpt is None:
        action_ckpt = require_checkpoint(root / "action" / "best.ckpt", "action network checkpoint")
    action = load_lightning(ActionModule, action_ckpt)
    mode, window = None, int(nc.get("window", 50))
    if force == "cnn":
        force_ckpt = require_checkpoint(root / "force" / "best.ckpt", "force-mode checkpoint")
        fm = load_lightning(ForceModeModule, force_ckpt)
        mode, window = force_mode_fn(fm), int(fm.hparams.window)
    elif force == "threshold":
        rule = ThresholdForceMode.load(require_checkpoint(root / "force_threshold" / "best.json", "force threshold checkpoint"))
        mode = rule.predict_mode
    elif force != "none":
        raise ConfigError(f"force mode '{force}' is not one of cnn, threshold, none")
    return Networks(action, mode, tuple(int(v) for v in action.hparams.input_hw), window)


def check_held_out(cfg: DictConfig, nc: DictConfig, conditions: list[str], phantom_ids: set[str]) -> None:
    """Refuse networks that saw a test phantom: no recording of the held-out phantoms (``phantom_ids``)
    may be in the training or validation split of a training fold the conditions use (read from the
    training experiment's ``folds.json``)."""
    folds_file = Path(str(nc.report_dir)) / "folds.json"
    variants = set()
    if "cnn_case" in conditions:
        variants |= {str(v) for v in nc.training_data.case.values()}
    if set(MULTI_CONDITIONS) & set(conditions):
        variants.add(str(nc.training_data.multi))
    if not variants:
        return
    if not folds_file.exists():
        raise MissingFileError(f"{folds_file} not found (the fold assignment of the training experiment); "
                                f"train it first: python train.py experiment={nc.experiment}")
    folds = {f["name"]: f for f in json.loads(folds_file.read_text())}
    manifest = pd.read_csv(manifest_csv_path(str(cfg.dataset.store)), dtype=str)
    phantom_of = dict(zip(manifest["recording_id"], manifest["phantom"], strict=True))
    for v in sorted(variants):
        if v not in folds:
            raise UnknownNameError(f"navigation.training_data names fold '{v}', which {folds_file} does not have: {', '.join(sorted(folds))}")
        seen = sorted({phantom_of.get(r, "") for r in folds[v]["train"] + folds[v]["val"]} & phantom_ids)
        if seen:
            raise ConfigError(f"fold '{v}' of {nc.experiment} trained on the test phantoms {seen} (navigation.test_index={nc.test_index}): "
                             f"use the fold that holds out phantom index {nc.test_index}")


def checkpoint_files(nc: DictConfig, conditions: list[str]) -> list[Path]:
    """Every checkpoint the study's conditions read (their digests fingerprint the journal)."""
    root = Path(str(nc.checkpoint_root))
    variants = set()
    if "cnn_case" in conditions:
        variants |= set(nc.training_data.case.values())
    if set(MULTI_CONDITIONS) & set(conditions):
        variants.add(str(nc.training_data.multi))
    files = [_dagger_checkpoint(nc)] if "cnn_multi_dagger" in conditions else []
    for v in sorted(variants):
        files += [root / v / "action" / "best.ckpt"]
        if v == str(nc.training_data.multi) and "cnn_multi_threshold" in conditions:
            files.append(root / v / "force_threshold" / "best.json")
        if {"cnn_case", "cnn_multi", "cnn_multi_dagger", "push_servo"} & set(conditions):
            files.append(root / v / "force" / "best.ckpt")
    return [require_checkpoint(f) for f in files]


def _dagger_checkpoint(nc: DictConfig) -> Path:
    path = Path(str(nc.dagger_checkpoint))
    if not path.exists():
        raise MissingFileError(f"DAgger's action network {path} not found; run it first: python evaluate.py dataset=endovascular mode=dagger")
    return path


def policy_builder(nc: DictConfig, settings: sim_api.SimSettings):
    """condition -> policy (built once per study run, on first use), from the study settings ``nc``."""
    avoid = AvoidSpec(float(nc.avoid.pull_back_mm), float(nc.avoid.rotate_deg))
    actions = sim_api.actions()
    spin = nc.get("max_rotations")
    spin = None if spin is None else int(spin)

    def build(condition: str) -> Any:
        if condition == "cnn_case":
            nets = {str(g): load_networks(nc, str(v), "cnn") for g, v in nc.training_data.case.items()}
            return ServoPolicy(nets, actions, avoid, by_case_group=True, max_rotations=spin)
        if condition == "cnn_multi":
            return ServoPolicy({"multi": load_networks(nc, str(nc.training_data.multi), "cnn")}, actions, avoid, by_case_group=False, max_rotations=spin)
        if condition == "cnn_multi_dagger":
            nets = load_networks(nc, str(nc.training_data.multi), "cnn", action_ckpt=_dagger_checkpoint(nc))
            return ServoPolicy({"multi": nets}, actions, avoid, by_case_group=False, max_rotations=spin)
        if condition == "push_servo":  # the trivial baseline of the action network: always push, the same force-mode CNN avoids
            nets = load_networks(nc, str(nc.training_data.multi), "cnn")
            nets.constant_action = sim_api.push_action()
            return ServoPolicy({"multi": nets}, actions, avoid, by_case_group=False)
        if condition == "cnn_multi_threshold":
            return ServoPolicy({"multi": load_networks(nc, str(nc.training_data.multi), "threshold")}, actions, avoid, by_case_group=False,
                               max_rotations=spin)
        if condition.startswith("yang_"):
            source = condition[5:]
            return FixedSequencePolicy(source, lambda phantom: sim_api.expert_sequence(
                phantom, source, settings, nc.yang.style, int(nc.yang.seed), float(nc.time_limit_s), int(nc.max_actions)))
        if condition == "random":
            return RandomPolicy(len(actions))
        if condition == "expert":
            return ExpertPolicy(lambda rng: sim_api.make_planner(nc.expert_style, rng))
        raise UnknownNameError(f"unknown navigation condition '{condition}'; valid: {', '.join(CNN_CONDITIONS)}, yang_<case>, random, expert")

    return build


def study_settings(cfg: DictConfig) -> DictConfig:
    """``cfg.navigation`` with ``navigation.by_size.<size>`` on top (a smoke store's cases and limits);
    keys set on the command line win over the size's."""
    return sized_section(cfg, "navigation")


def navigation_study(cfg: DictConfig) -> dict[str, float]:
    """Run the study of ``cfg.navigation`` (conf/studies/endovascular.yaml, ``by_size`` applied) on
    the held-out phantoms; Table 1, the case III table and figure, recoveries, Fig. 9 / 10; mlflow."""
    nc = study_settings(cfg)
    conditions, cases = [str(c) for c in nc.conditions], [str(c) for c in nc.cases]
    phantoms = sim_api.held_out_phantoms(cfg, cases, int(nc.test_index))
    check_held_out(cfg, nc, conditions, {str(p.id) for ps in phantoms.values() for p in ps})
    files = checkpoint_files(nc, conditions)
    fewer = {str(k): int(v) for k, v in (nc.get("episodes_of") or {}).items()}   # condition -> its episodes per case
    footnote = (f"{int(nc.episodes_per_case)} episodes per case and condition"
                + (f" ({', '.join(f'{k}: {v}' for k, v in fewer.items())})" if fewer else "") + " on the held-out phantoms "
                f"(phantom index {nc.test_index}: {', '.join(sorted({str(p.id) for ps in phantoms.values() for p in ps}))}); success = the tip in the "
                f"target area within {float(nc.time_limit_s):g} s of robot time (at most {int(nc.max_actions)} actions); AOT = mean robot time of the "
                f"successful episodes; networks from {nc.checkpoint_root} (variants {dict(nc.training_data.case)} / {nc.training_data.multi}); "
                f"avoid: pull back {nc.avoid.pull_back_mm} mm, rotate {nc.avoid.rotate_deg} deg; study seed {nc.seed}.")
    settings = sim_api.SimSettings.from_config(cfg)
    study = NavigationStudy(conditions, cases, int(nc.episodes_per_case), int(nc.seed), phantoms, policy_builder(nc, settings),
                            settings, float(nc.time_limit_s), int(nc.max_actions),
                            files, {"navigation": _loggable(OmegaConf.to_container(nc, resolve=True))}, OmegaConf.to_container(nc.plots, resolve=True),
                            footnote, OmegaConf.to_container(nc.get("only_cases") or {}, resolve=True), fewer)
    t0 = time.perf_counter()
    summary = run_study(study, cfg).summary
    log.info("navigation study: %.1f s wall; success rates %s", time.perf_counter() - t0,
             {c: round(summary.get(f"success_rate.{_safe(c)}", float("nan")), 3) for c in conditions})
    return summary
