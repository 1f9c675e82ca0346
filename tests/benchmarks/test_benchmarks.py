"""`make bench` keeps running (tiny sizes; no timing is asserted): every benchmark module (the topics and
each family's) reports rows with a positive ratio, one test each in this process (they spread over the
xdist workers, no interpreter start-up each); ``python -m benchmarks.run`` prints them as its table."""

import math
import os
import re
import subprocess
import sys
from importlib import import_module

import pytest

from benchmarks.run import benchmark_modules
from tests.conftest import ROOT

pytestmark = pytest.mark.slow

MODULES = benchmark_modules()


def test_every_family_with_benchmarks_is_listed():
    assert {"cli", "export", "frames"} <= set(MODULES)
    assert {"scleral", "perforation", "palpation", "suture", "endovascular"} <= set(MODULES)


@pytest.mark.parametrize("label", sorted(MODULES))
def test_a_benchmark_module_runs_quick(label, tmp_path):
    rows = import_module(MODULES[label]).rows(tmp_path, True)
    assert rows, label
    for name, ratio, goal, detail in rows:
        assert name and goal and isinstance(detail, str), (label, name)
        assert math.isfinite(ratio) and ratio > 0, (label, name, ratio)


def test_the_command_prints_the_table():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--quick", "--family", "frames"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    header, *lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert header.split()[:4] == ["family", "benchmark", "ratio", "goal"] and lines
    for ln in lines:
        assert ln.split()[0] == "frames", ln
        ratio = re.search(r"\s(\d+\.\d{3})\s", ln)
        assert ratio is not None and float(ratio.group(1)) > 0, ln
