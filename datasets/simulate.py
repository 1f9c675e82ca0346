"""Write a family's simulated store (Hydra entry point; the DVC 'simulate' stage).

    python -m datasets.simulate dataset=scleral size=default
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

log = logging.getLogger("simulate")


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    from datasets.store.reader import open_store
    from pipelines.families import FAMILIES

    family = FAMILIES.build(cfg.dataset.family)
    path = family.simulate(cfg)
    store = open_store(path)
    log.info("wrote %s: %d recordings; by user: %s", path, len(store.manifest), store.manifest.groupby("user").size().to_dict())


if __name__ == "__main__":
    main()
