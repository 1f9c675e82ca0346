"""Import real recordings into a store (Hydra entry point).

    python -m datasets.import_recordings importer.files='raw/scleral/*.csv' importer.out=data/scleral_lab.h5
    python train.py experiment=scleral_lstm_h500 dataset.store=data/scleral_lab.h5 protocol.train_groups=[S1]
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

log = logging.getLogger("import")


@hydra.main(version_base="1.3", config_path="../conf", config_name="import")
def main(cfg: DictConfig) -> None:
    from datasets.store.reader import open_store

    if cfg.importer.family != "scleral":
        raise SystemExit(f"no importer for family '{cfg.importer.family}'; valid: scleral")
    from datasets.scleral.fbg import FBGCalibration
    from datasets.scleral.importer import TextImportConfig, import_text_recordings

    path = import_text_recordings(
        str(cfg.importer.files), cfg.importer.out, TextImportConfig.from_config(cfg.importer.text),
        FBGCalibration.from_config(cfg.dataset.calibration),
    )
    store = open_store(path)
    log.info("imported %d recordings into %s", len(store.manifest), path)


if __name__ == "__main__":
    main()
