"""The key of one job's files and of its mlflow run name (``paths.run_key``): the experiment name in
a single run, so the DVC chain's paths stay ``checkpoints/<name>/``; ``<name>/<overrides>`` in a
Hydra multirun, so the jobs of one sweep never share checkpoints, reports or metrics files (a fresh
fold clears its own checkpoint folder only) and are told apart in the mlflow UI.

The overrides are Hydra's ``hydra.job.override_dirname`` (keys that do not change what a job
computes are excluded in ``conf/train.yaml``), with ``/`` made ``-`` and long keys shortened with
a hash. Registered as the OmegaConf resolver ``${job_key:${name}}`` when ``pipelines`` is imported.
"""

from __future__ import annotations

import hashlib

from omegaconf import OmegaConf

MAX_LEN = 120  # characters of the overrides part before it is shortened (file-name limits)


def sweep_overrides() -> str | None:
    """The job's ``override_dirname`` in a Hydra multirun (its job number when it has none), else None."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        if "MULTIRUN" not in str(hc.mode):
            return None
        return str(hc.job.override_dirname or f"job{hc.job.num}")
    except (ImportError, ValueError, AttributeError):
        return None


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


if not OmegaConf.has_resolver("job_key"):
    OmegaConf.register_new_resolver("job_key", lambda name: job_key(str(name)))
