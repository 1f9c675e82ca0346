"""The key of one job's files and of its mlflow run name (``paths.run_key``): the experiment name in
a single run, so the DVC chain's paths stay ``checkpoints/<name>/``; ``<name>/<overrides>`` in a
Hydra multirun, so the jobs of one sweep never share checkpoints, reports or metrics files (a fresh
fold clears its own checkpoint folder only) and are told apart in the mlflow UI.

The overrides are Hydra's ``hydra.job.override_dirname`` (keys that do not change what a job
computes are excluded in ``conf/train.yaml``), with ``/`` made ``-`` and long keys shortened with
a hash. The OmegaConf resolver ``${job_key:${name}}`` (``register_resolver``, called by the entry points).
"""

from __future__ import annotations

import hashlib

from omegaconf import OmegaConf

MAX_LEN = 120  # characters of the overrides part before it is shortened (file-name limits)


BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"
BASIC_LAUNCHER = "hydra._internal.core_plugins.basic_launcher.BasicLauncher"


def sweep_overrides() -> str | None:
    """The job's ``override_dirname`` in a Hydra multirun (its job number when it has none), else None.
    A multirun of the basic sweeper and launcher (the jobs one after another in this process, swept
    on the command line) keys a job by the overrides it sweeps only (``swept_part``): the ones every
    job shares are a single run's, so ``-m experiment=a,b size=default`` writes ``checkpoints/a/``
    and ``checkpoints/b/`` as two single runs would."""
    try:
        import sys

        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        if "MULTIRUN" not in str(hc.mode):
            return None
        dirname = str(hc.job.override_dirname or "")
        if str(hc.sweeper.get("_target_", "")) == BASIC_SWEEPER and str(hc.launcher.get("_target_", "")) == BASIC_LAUNCHER:
            part = swept_part(dirname, sys.argv[1:])
            if part is not None:
                return part or None
        return dirname or f"job{hc.job.num}"
    except (ImportError, ValueError, AttributeError):
        return None


def swept_part(override_dirname: str, argv: list[str]) -> str | None:
    """The items of ``override_dirname`` whose key the command line ``argv`` sweeps (a value list,
    range, glob or choice), without ``experiment`` (the job's name says it); '' when the only swept
    key is ``experiment`` or nothing is swept (a multirun of one job: a single run); None when
    ``argv`` does not parse or sweeps only keys the job's dirname leaves out (then the whole dirname
    keys the job, as before)."""
    try:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        parsed = OverridesParser.create().parse_overrides([a for a in argv if "=" in a and not a.startswith("-")])
    except Exception:  # noqa: BLE001 - an unparsable command line keeps the whole dirname
        return None
    swept = {o.key_or_group.lstrip("+~") for o in parsed if o.is_sweep_override()}
    if not swept:
        return ""
    items = split_overrides(override_dirname) if override_dirname else []
    kept = [i for i in items if i.lstrip("+~").partition("=")[0] in swept - {"experiment"}]
    if not kept and "experiment" not in swept:
        return None
    return ",".join(kept)


def job_key(name: str, overrides: str | None = None) -> str:
    """``name`` alone, or ``name/<overrides>`` for a sweep job (``overrides``: by default the current
    Hydra job's, see ``sweep_overrides``)."""
    overrides = sweep_overrides() if overrides is None else overrides
    if not overrides:
        return str(name)
    safe = overrides.replace("/", "-").replace("\\", "-")
    if len(safe) > MAX_LEN:
        safe = f"{safe[:MAX_LEN - 13]}-{hashlib.sha256(overrides.encode()).hexdigest()[:12]}"
    return f"{name}/{safe}"


def split_overrides(overrides: str) -> list[str]:
    """``a=1,b=[x,y],+c=2`` -> ``['a=1', 'b=[x,y]', '+c=2']``: Hydra's ``override_dirname`` items (commas
    inside brackets, braces or quotes belong to the value)."""
    items, depth, quote, cur = [], 0, "", []
    for ch in overrides:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    if cur:
        items.append("".join(cur))
    return items


def run_label(run_key: str) -> str:
    """The mlflow run name of a job: the experiment name alone, or for a sweep job its values first,
    without Hydra's ``+`` / ``=`` syntax: ``my_lstm/+optuna.trial=3,model.lr=0.001`` ->
    ``trial 3: lr 0.001 | my_lstm`` (a key by its last part unless two share it; the
    ``experiment`` override, the name itself, left out). ``paths.run_key`` stays the files' key."""
    name, sep, overrides = run_key.partition("/")
    if not sep:
        return run_key
    pairs = [item.lstrip("+~").partition("=") for item in split_overrides(overrides)]
    pairs = [(k, v) for k, eq, v in pairs if eq and k != "experiment"] or [(overrides, "")]
    trial = next((v for k, v in pairs if k == "optuna.trial"), None)
    rest = [(k, v) for k, v in pairs if k != "optuna.trial"]
    last = [k.rsplit(".", 1)[-1] for k, _ in rest]
    shown = ", ".join(f"{tail if last.count(tail) == 1 else k} {v}".strip() for (k, v), tail in zip(rest, last, strict=True))
    head = f"trial {trial}: {shown}" if trial is not None else shown
    return f"{head.rstrip(': ')} | {name}"


def register_resolver() -> None:
    """Register ``${job_key:<name>}`` (``paths.run_key`` in ``conf/paths``) with OmegaConf; the entry
    points (train.py, evaluate.py) call it before Hydra composes, and so does code composing configs
    itself (the tests' ``compose_cfg``). Idempotent."""
    if not OmegaConf.has_resolver("job_key"):
        OmegaConf.register_new_resolver("job_key", lambda name: job_key(str(name)))
