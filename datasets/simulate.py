"""Write a family's simulated store (Hydra entry point; the DVC 'simulate' stage).

    python -m datasets.simulate dataset=scleral size=default
    python -m datasets.simulate dataset=perforation size=default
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
    group = next((c for c in ("user", "operator") if c in store.manifest.columns), None)
    counts = store.manifest.groupby(group).size().to_dict() if group else {}
    log.info("wrote %s: %d recordings; by %s: %s", path, len(store.manifest), group, counts)


if __name__ == "__main__":
    main()
