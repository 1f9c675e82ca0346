"""Config overrides in which a list replaces a dict node.

A node such as ``model.inputs`` is a dict of flags by default (``model.inputs.imu=false``) and may
also be given as the list of what to use (``model.inputs=[video,kinematics]``). OmegaConf refuses to
merge a list into a dict, so such an override replaces the node instead: in the overrides of a
variant (``apply_overrides``) and on the command line (``rewrite_list_overrides``). For a dict of
boolean flags the list names the flags that are on (``model.inputs=[video,kinematics]`` is
``model.inputs.video=true model.inputs.imu=false ...``: the variants' flag overrides compose with
it); any other dict node is replaced by the list (Hydra's ``~key +key=[...]``). A
variant's flag override of a node given as a list (``model.inputs.imu=false`` on
``model.inputs=[video,imu]``) removes (false) or adds (true) the name; a list under it
(``model.inputs.only=[video]``) replaces the list.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from core.errors import ConfigError

LIST_OVERRIDE = re.compile(r"^(?P<key>[A-Za-z_][\w.]*)=(?P<value>\[.*\])$")


def apply_overrides(cfg: DictConfig, overrides: Sequence[str]) -> DictConfig:
    """``cfg`` with ``key=value`` overrides applied in order (dotlist syntax); a list given for a
    node that is a dict replaces the node."""
    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ConfigError(f"overrides must be key=value, got {bad}")
    for override in overrides:
        key = override.partition("=")[0]
        given = OmegaConf.from_dotlist([override])
        new = OmegaConf.select(given, key)
        parent, _, flag = key.rpartition(".")
        listed = OmegaConf.select(cfg, parent) if parent else None
        if isinstance(listed, ListConfig) and isinstance(new, (bool, ListConfig)):
            # a flag of a node given as the list of what to use (model.inputs=[video,imu]): true adds
            # the name to the list, false removes it (a variant's model.inputs.imu=false); a list under
            # it (model.inputs.only=[video]) is the list
            names = [str(v) for v in new] if isinstance(new, ListConfig) else \
                [str(v) for v in listed if str(v) != flag] + ([flag] if new else [])
            cfg = cfg.copy()
            OmegaConf.update(cfg, parent, names, merge=False, force_add=True)
            continue
        old = OmegaConf.select(cfg, key)
        flags = list_as_flags(old, key, new) if isinstance(old, DictConfig) and isinstance(new, ListConfig) else None
        if flags is not None:
            cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(flags))
        elif isinstance(old, DictConfig) and isinstance(new, ListConfig):
            cfg = cfg.copy()
            OmegaConf.update(cfg, key, new, merge=False, force_add=True)
        else:
            cfg = OmegaConf.merge(cfg, given)
    return cfg


def list_as_flags(node: DictConfig, key: str, names: Sequence[Any]) -> list[str] | None:
    """A list of names given for a dict of boolean flags (``model.inputs=[video,kinematics]`` on
    ``{video: true, imu: true, modulus: true, kinematics: false, grey: 0, ...}``) as the overrides
    that switch exactly those on and every other boolean flag off, its other keys left as they are;
    None when the node has no boolean flag or a name is not one of them (the list then replaces it)."""
    flags = [str(k) for k, v in node.items_ex(resolve=False) if isinstance(v, bool)]
    wanted = [str(n) for n in names]
    if not flags or not wanted or any(n not in flags for n in wanted):
        return None
    return [f"{key}.{f}={'true' if f in wanted else 'false'}" for f in flags]


def rewrite_list_overrides(argv: list[str], config_dir: str | Path, config_name: str) -> list[str]:
    """``argv`` with each ``key=[...]`` whose ``key`` is a dict node of the config composed from the
    other overrides rewritten: to its flags (``list_as_flags``) for a dict of boolean flags naming
    them, else to ``~key +key=[...]``. Unchanged when there is no such argument or the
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
        node = OmegaConf.select(cfg, m["key"]) if m is not None else None
        if isinstance(node, DictConfig):
            given = OmegaConf.select(OmegaConf.from_dotlist([a]), m["key"])
            flags = list_as_flags(node, m["key"], given) if isinstance(given, ListConfig) else None
            out += flags if flags is not None else [f"~{m['key']}", f"+{m['key']}={m['value']}"]
        else:
            out.append(a)
    return out
