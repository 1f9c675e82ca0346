"""``name=<experiment>`` on evaluate.py's command line: which experiment's tables to build."""

from __future__ import annotations

from omegaconf import OmegaConf

from core.errors import ConfigError
from pipelines.tracking.client import tracker_from_config
from pipelines.tracking.queries import latest_parent_runs


def chosen_experiment(cfg) -> str | None:
    """The experiment named by ``name=<experiment>`` on evaluate.py's command line (None: evaluate's
    own default name '<dataset>_<mode>', i.e. the ``tables.experiments`` list)."""
    name = str(cfg.get("name") or "")
    return None if not name or name == f"{cfg.dataset.name}_{cfg.get('mode', 'tables')}" else name


def named_experiment(cfg):
    """(``cfg``, None) for evaluate's default name; for ``name=<experiment>`` (any name, by its
    ``surgforce.experiment`` tag) ``cfg`` with ``tables.experiments=[<experiment>]`` and the name, or a
    ValueError listing the completed experiments when mlflow has no completed run of it (the
    families' ``mode=tables``)."""
    only = chosen_experiment(cfg)
    if only is None:
        return cfg, None
    tracker = tracker_from_config(cfg)
    known = sorted(latest_parent_runs(tracker, None))
    if only not in known:
        raise ConfigError(f"no completed experiment '{only}' in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; "
                         f"completed: {', '.join(known) or '(none)'}")
    return OmegaConf.merge(cfg, {"tables": {"experiments": [only]}}), only