"""Config overrides in which a list replaces a dict node.

A node such as ``model.inputs`` is a dict of flags by default (``model.inputs.imu=false``) and may
also be given as the list of what to use (``model.inputs=[video,kinematics]``). OmegaConf refuses to
merge a list into a dict, so such an override replaces the node instead: in the overrides of a
variant (``apply_overrides``) and on the command line (``rewrite_list_overrides``, which turns
``key=[...]`` into Hydra's ``~key +key=[...]`` when ``key`` is a dict in the composed config).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

LIST_OVERRIDE = re.compile(r"^(?P<key>[A-Za-z_][\w.]*)=(?P<value>\[.*\])$")


def apply_overrides(cfg: DictConfig, overrides: Sequence[str]) -> DictConfig:
    """``cfg`` with ``key=value`` overrides applied in order (dotlist syntax); a list given for a
    node that is a dict replaces the node."""
    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ValueError(f"overrides must be key=value, got {bad}")
    for override in overrides:
        key = override.partition("=")[0]
        given = OmegaConf.from_dotlist([override])
        new, old = OmegaConf.select(given, key), OmegaConf.select(cfg, key)
        if isinstance(old, DictConfig) and isinstance(new, ListConfig):
            cfg = cfg.copy()
            OmegaConf.update(cfg, key, new, merge=False, force_add=True)
        else:
            cfg = OmegaConf.merge(cfg, given)
    return cfg


def rewrite_list_overrides(argv: list[str], config_dir: str | Path, config_name: str) -> list[str]:
    """``argv`` with each ``key=[...]`` whose ``key`` is a dict node of the config composed from the
    other overrides rewritten to ``~key +key=[...]``. Unchanged when there is no such argument or the
    other overrides do not compose (sweeps, errors: Hydra then reports them itself)."""
    args = argv[1:]
    lists = {i: m for i, a in enumerate(args) if (m := LIST_OVERRIDE.match(a)) and not a.startswith("hydra")}
    if not lists:
        return argv
    from hydra import compose, initialize_config_dir

    others = [a for i, a in enumerate(args) if i not in lists and "=" in a and not a.startswith(("-", "hydra"))]
    try:
        with initialize_config_dir(config_dir=str(Path(config_dir).resolve()), version_base="1.3"):
            cfg = compose(config_name, overrides=others)
    except Exception:  # noqa: BLE001 - Hydra reports the error of the real run
        return argv
    out = [argv[0]]
    for i, a in enumerate(args):
        m = lists.get(i)
        if m is not None and isinstance(OmegaConf.select(cfg, m["key"]), DictConfig):
            out += [f"~{m['key']}", f"+{m['key']}={m['value']}"]
        else:
            out.append(a)
    return out
