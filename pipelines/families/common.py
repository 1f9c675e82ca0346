"""What the family adapters share: opening the dataset's store, simulating it first when missing."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from omegaconf import DictConfig

from datasets.store.reader import RecordingStore, open_store


def open_or_simulate(cfg: DictConfig, simulate: Callable[[DictConfig], Path]) -> RecordingStore:
    """The store at ``cfg.dataset.store``; simulated first when missing and ``simulate_if_missing``."""
    path = Path(cfg.dataset.store)
    if not path.exists():
        if not cfg.dataset.get("simulate_if_missing", True):
            raise FileNotFoundError(f"store {path} does not exist; run the simulate stage (python -m datasets.simulate dataset={cfg.dataset.name})")
        simulate(cfg)
    return open_store(path)
