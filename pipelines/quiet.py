"""Quiet logs for the command-line entry points: the warnings every run repeats and a user cannot act
on, and Lightning's per-fit banner (hardware lines, the cloud-logging tip), filtered once at start-up.
The same list as the test suite's ``filterwarnings`` (pyproject.toml), so a user's terminal and the
tests see alike; ``SURGFORCE_VERBOSE=1`` keeps everything."""

from __future__ import annotations

import logging
import os
import warnings

HARMLESS_WARNINGS = (
    r".*does not have many workers.*",                 # Lightning: DataLoader workers on a 2-core machine (in-memory data)
    r".*No positive samples in targets.*",             # torchmetrics: a validation batch without the rare class
    r".*LeafSpec.*",                                   # Lightning's own use of a deprecated torch pytree name
    r".*Total length of .* across ranks is zero.*",    # Lightning: an empty loader of a split without recordings
    r".*You defined a `validation_step` but have no `val_dataloader`.*",
    r".*`weights_only` was not set.*",
)
CHATTY_LOGGERS = ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero", "lightning.pytorch.accelerators.cuda",
                  "lightning.pytorch.trainer.connectors.checkpoint_connector", "lightning.fabric.utilities.seed")


def quiet_logs() -> None:
    """Filter ``HARMLESS_WARNINGS`` and lower Lightning's banner loggers to WARNING (not with ``SURGFORCE_VERBOSE=1``)."""
    if os.environ.get("SURGFORCE_VERBOSE") == "1":
        return
    for pattern in HARMLESS_WARNINGS:
        warnings.filterwarnings("ignore", message=pattern)
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    for name in CHATTY_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
