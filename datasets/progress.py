"""The progress-bar switch every long loop shares (simulations, episode studies, folds)."""

from __future__ import annotations


def bar_disabled(progress: bool | None) -> bool | None:
    """tqdm's ``disable`` for a ``progress`` setting: None lets tqdm decide (a bar on a terminal, none in a
    redirected log), True / False force the bar on / off."""
    return None if progress is None else not progress
