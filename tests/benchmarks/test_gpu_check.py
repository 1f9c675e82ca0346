"""`make gpu-check` on a machine without a GPU says so and exits 0; its measuring code runs (on the CPU, tiny sizes)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from benchmarks.gpu import check
from tests.conftest import ROOT


@pytest.mark.slow
def test_without_a_gpu_it_says_so_and_exits_0():
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="")      # a machine without a GPU, even where one is installed
    proc = subprocess.run([sys.executable, "-m", "benchmarks.gpu.check"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "no CUDA device" in proc.stdout


@pytest.mark.slow
def test_measurements_run_on_the_cpu(capsys):
    assert check.main(["--device", "cpu", "--quick"]) == 0
    out = capsys.readouterr().out
    for name in ("palpation densenet201", "suture inception-resnet", "endovascular action CNN", "streaming LSTM"):
        assert name in out
    assert "bf16+channels_last" in out and "x)" in out
