"""A config section's settings for the run's data size: ``<section>.by_size.<size>`` merged on top of
the section (a smoke store's fewer cases, the default size's episode counts), except for the keys
the command line sets, which always win (``navigation.conditions=[...]`` at a size whose ``by_size``
names conditions runs the conditions given, not the size's)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf


def command_line_keys(section: str) -> list[str]:
    """Dotted keys below ``section`` that this Hydra job's command line overrides (none outside a job)."""
    try:
        from hydra.core.hydra_config import HydraConfig
    except ImportError:  # pragma: no cover - hydra is a dependency
        return []
    if not HydraConfig.initialized():
        return []
    keys = []
    for override in HydraConfig.get().overrides.task:
        key = str(override).split("=", 1)[0].lstrip("+~")
        if key.startswith(section + ".") and not key.startswith(f"{section}.by_size"):
            keys.append(key[len(section) + 1:])
    return keys


def sized_section(cfg: DictConfig, section: str, cli_keys: list[str] | None = None) -> DictConfig:
    """``cfg.<section>`` resolved, with ``by_size.<cfg.size>`` on top and the command line's keys
    (``cli_keys``, default: this job's) restored over the size's values."""
    base = OmegaConf.create(OmegaConf.to_container(cfg[section], resolve=True))   # not in struct mode: a size may add keys
    over = base.get("by_size", {}).get(str(cfg.size))
    if over is None:
        return base
    merged = OmegaConf.merge(base, over)
    for key in command_line_keys(section) if cli_keys is None else cli_keys:
        value = OmegaConf.select(base, key, default=None)
        if value is not None:
            OmegaConf.update(merged, key, value, merge=False)
    return merged
