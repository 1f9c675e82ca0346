"""Import real recordings into a store (Hydra entry point).

    python -m datasets.import_recordings importer.files='raw/scleral/*.csv' importer.out=data/scleral_lab.h5
    python train.py experiment=scleral_lstm_h500 dataset.store=data/scleral_lab.h5 protocol.train_groups=[S1]
    python -m datasets.import_recordings dataset=perforation importer=perforation importer.files='raw/perforation/*.csv'
    python train.py experiment=perforation_table1 dataset.store=data/perforation_imported.h5
    python -m datasets.import_recordings dataset=palpation importer=palpation importer.files=raw/palpation/index.csv
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

log = logging.getLogger("import")


@hydra.main(version_base="1.3", config_path="../conf", config_name="import")
def main(cfg: DictConfig) -> None:
    from datasets.store.reader import open_store

    family = cfg.importer.family
    if family == "scleral":
        from datasets.scleral.fbg import FBGCalibration
        from datasets.scleral.importer import TextImportConfig, import_text_recordings

        path = import_text_recordings(
            str(cfg.importer.files), cfg.importer.out, TextImportConfig.from_config(cfg.importer.text),
            FBGCalibration.from_config(cfg.dataset.calibration),
        )
    elif family == "perforation":
        from datasets.perforation.importer import PerforationImportConfig, import_demonstrations

        path = import_demonstrations(str(cfg.importer.files), cfg.importer.out, PerforationImportConfig.from_config(cfg.importer.settings))
    elif family == "palpation":
        from datasets.palpation.importer import PalpationImportConfig, import_palpation

        path = import_palpation(str(cfg.importer.files), cfg.importer.out, PalpationImportConfig.from_config(cfg.importer.settings))
    else:
        raise SystemExit(f"no importer for family '{family}'; valid: scleral, perforation, palpation")
    store = open_store(path)
    log.info("imported %d recordings into %s", len(store.manifest), path)


if __name__ == "__main__":
    main()
