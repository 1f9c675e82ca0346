"""Checks of a composed config that refuse a wrong setting before anything is imported or run."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError


def check_size(cfg: DictConfig) -> None:
    """Refuse a ``size`` that the dataset does not define (``dataset.sizes``), listing the valid ones."""
    sizes = OmegaConf.select(cfg, "dataset.sizes")
    size = cfg.get("size")
    if sizes is None or size is None or str(size) in sizes:
        return
    family = OmegaConf.select(cfg, "dataset.family", default="?")
    raise ConfigError(f"size={size} is not a size of the {family} dataset; valid: {', '.join(map(str, sizes))} "
                     f"(dataset.sizes in conf/dataset/{family}.yaml)")
