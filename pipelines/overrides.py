"""Config overrides of a variant (a fold's ``overrides``, Hydra's dotlist syntax) applied to a composed
config, in order: ``key=value`` merged as the command line would."""

from __future__ import annotations

from collections.abc import Sequence

from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError


def apply_overrides(cfg: DictConfig, overrides: Sequence[str]) -> DictConfig:
    """``cfg`` with ``key=value`` overrides merged in order (a new config; ``cfg`` is left as it was)."""
    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ConfigError(f"overrides must be key=value, got {bad}")
    return OmegaConf.merge(cfg, OmegaConf.from_dotlist(list(overrides))) if overrides else cfg
