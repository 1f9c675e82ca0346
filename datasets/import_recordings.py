"""Import real recordings into a store (Hydra entry point).

    python -m datasets.import_recordings dataset=<family> importer=<family's importer> importer.files='raw/*.csv' importer.out=data/lab.h5
    python train.py experiment=<experiment> dataset.store=data/lab.h5

(docs/importing.md has each family's command)

The family's ``importer.import_from_config`` does the work (``datasets.plugins``).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from core.errors import ConfigError

log = logging.getLogger("import")


@hydra.main(version_base="1.3", config_path="../conf", config_name="import")
def main(cfg: DictConfig) -> None:
    from core.errors import user_errors_without_traceback
    from datasets.plugins import family_function
    from datasets.store.reader import open_store

    with user_errors_without_traceback(log, "import"):
        if cfg.importer.family != cfg.dataset.family:
            raise ConfigError(f"importer '{cfg.importer.family}' does not match dataset '{cfg.dataset.family}': "
                             f"use dataset={cfg.importer.family} or importer=<one of family {cfg.dataset.family}>")
        path = family_function(cfg.dataset, "importer", "import_from_config")(cfg)
        store = open_store(path)
        log.info("imported %d recordings into %s", len(store.manifest), path)


if __name__ == "__main__":
    main()
