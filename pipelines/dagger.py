"""DAgger (Ross, Gordon and Bagnell 2011, "A reduction of imitation learning and structured prediction
to no-regret online learning", Alg. 3.1) as a resumable loop of rounds, family-agnostic.

Round 0 is the behaviour-cloned learner (trained on the expert's demonstrations). Round i >= 1:
  1. roll out the mixture policy pi_i = beta_i pi* + (1 - beta_i) pi_hat_{i-1} on the *training*
     scenes (the expert's action executed with probability beta_i at each decision);
  2. label every visited state with the expert pi* (``collect``: it stores the round's data set D_i);
  3. train pi_hat_i on the demonstrations and D_1 ... D_i (aggregated; ``train``);
  4. evaluate pi_hat_i on the *validation* scenes (``evaluate``: the success rate with its interval).
The learner returned is the round of highest validation success (the latest round on a tie: it saw
the most on-policy states); the test scenes never host a rollout and never select anything.

``beta_i = start * decay ** (i - 1)`` (Ross et al.: beta_1 = 1 and p^(i-1); here round 0 is already
the pure-expert round, so ``start`` < 1 mixes in the learner from the first DAgger round).

Resumable per round: ``rounds.json`` in the work folder lists the finished rounds (atomically
rewritten after each); a killed run continues at its last finished round, and a round's data set is
kept once collected (``collect`` writes it atomically, the family's ``train`` resumes its fit), so a
resumed run equals an uninterrupted one (given seeded rollouts and training).
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

from core.errors import ConfigError
from core.files import atomic_write_text

log = logging.getLogger(__name__)

ROUNDS_FILE = "rounds.json"


@dataclass(frozen=True)
class BetaSchedule:
    """The expert's share of the executed actions in round i >= 1: ``start * decay ** (i - 1)``."""

    start: float = 0.5
    decay: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.start) <= 1.0 or not 0.0 <= float(self.decay) <= 1.0:
            raise ConfigError(f"dagger.beta: start and decay must be in [0, 1], got {self}")

    def beta(self, round_: int) -> float:
        if int(round_) < 1:
            raise ConfigError(f"DAgger rounds count from 1 (round 0 is behaviour cloning), got {round_}")
        return float(self.start) * float(self.decay) ** (int(round_) - 1)


@dataclass
class RoundResult:
    """One finished round: its beta (nan for round 0), the learner's checkpoint (relative to the work
    folder, or absolute for round 0's), the states it collected and the aggregate's size, and the
    learner's validation metrics (``val_success_rate`` and whatever ``evaluate`` gives)."""

    round: int
    beta: float
    checkpoint: str
    n_states: int
    n_aggregated: int
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def val_success(self) -> float:
        return float(self.metrics.get("val_success_rate", float("nan")))


class DaggerHooks(Protocol):
    """What a family gives the loop."""

    def collect(self, learner: Path, beta: float, round_: int, out: Path) -> dict[str, float]:
        """Roll out the mixture of ``learner`` and the expert on the training scenes, label every visited
        state with the expert, write the data set to ``out`` (atomically); metrics of the rollouts
        (``n_states`` at least)."""

    def train(self, datasets: list[Path], init: Path, round_: int, folder: Path) -> tuple[Path, dict[str, float]]:
        """Fit the learner on the demonstrations and ``datasets`` (from ``init``'s weights or afresh, as
        configured) with its checkpoints in ``folder`` (resumable); the best checkpoint and fit metrics."""

    def evaluate(self, learner: Path, round_: int) -> dict[str, float]:
        """The learner's metrics on the validation scenes: ``val_success_rate`` at least."""


def load_rounds(work: Path) -> list[RoundResult]:
    f = Path(work) / ROUNDS_FILE
    if not f.exists():
        return []
    return [RoundResult(**r) for r in json.loads(f.read_text())["rounds"]]


def _save_rounds(work: Path, rounds: list[RoundResult], fingerprint: str) -> None:
    atomic_write_text(Path(work) / ROUNDS_FILE, json.dumps({"fingerprint": fingerprint, "rounds": [asdict(r) for r in rounds]}, indent=1))


INITIAL = "initial"   # round 0's checkpoint field: the behaviour-cloned learner given to run_dagger (the checkout may move)


def checkpoint_of(work: Path, result: RoundResult, initial: Path) -> Path:
    """The learner checkpoint of ``result``: round 0's is ``initial``, a later round's is relative to ``work``."""
    if result.round == 0 or result.checkpoint == INITIAL:
        return Path(initial)
    return Path(work) / result.checkpoint


def run_dagger(hooks: DaggerHooks, initial: Path, rounds: int, schedule: BetaSchedule, work: Path, fingerprint: str,
               resume: bool = True, on_round: Callable[[RoundResult], None] | None = None) -> list[RoundResult]:
    """Rounds 0 (``initial``: the behaviour-cloned learner) to ``rounds``; ``on_round`` is called with
    each newly finished round (e.g. to log the curve). A work folder of another ``fingerprint``
    (configuration, initial checkpoint; not the number of rounds: more rounds extend a finished run)
    or ``resume=False`` starts afresh."""
    work = Path(work)
    done = load_rounds(work) if resume else []
    state = work / ROUNDS_FILE
    if done and json.loads(state.read_text()).get("fingerprint") != fingerprint:
        log.info("%s belongs to another configuration; DAgger starts afresh", work)
        done = []
    if not done and work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    if done:
        log.info("DAgger resumed: rounds 0..%d done in %s", done[-1].round, work)
    results = done[: int(rounds) + 1]
    if not results:
        results.append(RoundResult(0, float("nan"), INITIAL, 0, 0, hooks.evaluate(Path(initial), 0)))
        _save_rounds(work, results, fingerprint)
        if on_round:
            on_round(results[-1])
    for r in range(len(results), int(rounds) + 1):
        beta = schedule.beta(r)
        folder = work / f"round_{r}"
        data, stats_file = folder / "states.npz", folder / "states.json"
        if stats_file.exists() and data.exists():   # the stats are written last: both there = the round's collection finished
            stats = json.loads(stats_file.read_text())
        else:
            stats = hooks.collect(checkpoint_of(work, results[-1], initial), beta, r, data)
            atomic_write_text(stats_file, json.dumps(stats))
        datasets = [work / f"round_{k}" / "states.npz" for k in range(1, r + 1)]
        ckpt, fit = hooks.train(datasets, checkpoint_of(work, results[-1], initial), r, folder / "fit")
        metrics = {**{f"rollout_{k}": float(v) for k, v in stats.items()}, **fit, **hooks.evaluate(ckpt, r)}
        n_agg = results[-1].n_aggregated + int(stats.get("n_states", 0))
        results.append(RoundResult(r, beta, str(ckpt.resolve().relative_to(work.resolve())), int(stats.get("n_states", 0)), n_agg, metrics))
        _save_rounds(work, results, fingerprint)
        log.info("DAgger round %d (beta %.3f): %d states (aggregate %d), validation success %.3f", r, beta, results[-1].n_states, n_agg,
                 results[-1].val_success)
        if on_round:
            on_round(results[-1])
    return results


def select_round(results: list[RoundResult]) -> RoundResult:
    """The round of highest validation success; the latest of equal ones."""
    if not results:
        raise ConfigError("no DAgger round to select from")
    best = max(r.val_success if r.val_success == r.val_success else -1.0 for r in results)
    return [r for r in results if (r.val_success if r.val_success == r.val_success else -1.0) == best][-1]


def curve_rows(results: list[RoundResult]) -> list[dict[str, Any]]:
    """One row per round: round, beta, states, aggregate size and the round's metrics."""
    return [{"round": r.round, "beta": r.beta, "n_states": r.n_states, "n_aggregated": r.n_aggregated, **r.metrics} for r in results]
