"""CLI start-up: ``train.py`` / ``evaluate.py`` answer ``--cfg job`` without importing torch,
Lightning or mlflow (the pipeline is imported when a job runs), checked in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT

PROBE = """
import contextlib, io, json, runpy, sys
sys.argv = {argv!r}
out = io.StringIO()
try:
    with contextlib.redirect_stdout(out):
        runpy.run_path(sys.argv[0], run_name="__main__")
except SystemExit:
    pass
print(json.dumps({{"heavy": [m for m in ("torch", "lightning", "mlflow") if m in sys.modules], "printed": len(out.getvalue()),
                  "text": out.getvalue()[-3000:]}}))
"""


@pytest.mark.parametrize("argv", [["train.py", "experiment=scleral_lstm_h500", "--cfg", "job"],
                                  ["evaluate.py", "dataset=endovascular", "mode=navigation", "--cfg", "job"]])
def test_cfg_job_does_not_import_the_pipeline(argv):
    proc = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["printed"] > 100 and result["heavy"] == [], result   # the config was printed; no torch / Lightning / mlflow


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["train.py", "size=huge"], ["evaluate.py", "dataset=perforation", "mode=tables", "size=huge"]])
def test_an_unknown_size_is_refused_with_the_valid_ones_before_the_pipeline_is_imported(argv, tmp_path):
    argv = [*argv, f"paths.root={tmp_path}", f"hydra.run.dir={tmp_path}/outputs"]
    proc = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    text = result["text"] + proc.stderr
    assert "size=huge is not a size of the" in text and "valid: smoke, default, paper" in text, text
    assert result["heavy"] == [], result


QUIET = """
import logging, warnings
from pipelines.quiet import quiet_logs
quiet_logs()
warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated", UserWarning)
warnings.warn("a warning a user must see", UserWarning)
print(logging.getLogger("lightning.pytorch.utilities.rank_zero").level)
"""


@pytest.mark.parametrize("verbose", ["0", "1"])
def test_known_harmless_warnings_and_the_lightning_banner_are_filtered_for_users(verbose):
    proc = subprocess.run([sys.executable, "-W", "default", "-c", QUIET], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT), SURGFORCE_VERBOSE=verbose))
    assert proc.returncode == 0, proc.stderr
    assert "a warning a user must see" in proc.stderr
    assert ("LeafSpec" in proc.stderr) == (verbose == "1")
    assert int(proc.stdout.strip()) == (30 if verbose == "0" else 0)   # WARNING; left NOTSET when verbose


def test_progress_bars_only_on_a_terminal_unless_forced(monkeypatch):
    from omegaconf import OmegaConf

    from pipelines.trainer import progress_bar

    auto = OmegaConf.create({"enable_progress_bar": None})
    for tty in (True, False):
        monkeypatch.setattr(sys.stderr, "isatty", lambda tty=tty: tty)
        assert progress_bar(auto) is tty
        assert progress_bar(OmegaConf.create({"enable_progress_bar": True})) is True
        assert progress_bar(OmegaConf.create({"enable_progress_bar": False})) is False
