"""What one job adds to its config, built once by the entry point and passed down explicitly: its rank
in a distributed launch (detected here, nowhere else) and the callback factories that every fit of
the job adds (an Optuna trial's pruning reporter). Callbacks a config chooses are ``callbacks.extra``
(``_target_`` nodes, see ``pipelines.trainer.build_trainer``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from lightning.pytorch.callbacks import Callback

from pipelines.launch_ranks import global_rank

# (monitor, mode) -> a callback for the next fit, or None (e.g. a fit without a validation metric)
FitCallbackFactory = Callable[[str, str], Callback | None]


@dataclass(frozen=True)
class RunContext:
    """``rank``: this process's global rank (0: it tracks and reports); ``fit_callbacks``: factories
    called once per fit with the monitored metric and its mode."""

    rank: int = 0
    fit_callbacks: tuple[FitCallbackFactory, ...] = ()

    @classmethod
    def detect(cls, fit_callbacks: Sequence[FitCallbackFactory] = ()) -> RunContext:
        """The context of this process: its rank from the launcher's environment (``global_rank``)."""
        return cls(global_rank(), tuple(fit_callbacks))

    def callbacks_for_fit(self, monitor: str, mode: str) -> list[Callback]:
        """The callbacks the factories give for one fit (those that give one)."""
        return [cb for cb in (f(monitor, mode) for f in self.fit_callbacks) if cb is not None]
