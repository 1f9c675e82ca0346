"""Write a family's simulated store (Hydra entry point; the DVC 'simulate' stages).

    python -m datasets.simulate dataset=<family> size=default      # e.g. the default simulated store of a family

The family's ``generate.simulate_from_config`` does the work (``datasets.plugins``).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

log = logging.getLogger("simulate")


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    from core.errors import user_errors_without_traceback
    from datasets.plugins import family_function
    from datasets.store.reader import open_store

    with user_errors_without_traceback(log, "simulate"):
        path = family_function(cfg.dataset, "generate", "simulate_from_config")(cfg)
    store = open_store(path)
    man = store.manifest
    group = next((c for c in store.schema.manifest_columns if c in man.columns and man[c].nunique() < len(man)), None)
    counts = man.groupby(group).size().to_dict() if group else {}
    log.info("wrote %s: %d recordings; by %s: %s", path, len(man), group, counts)


if __name__ == "__main__":
    main()
