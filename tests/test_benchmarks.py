"""`make bench` keeps running (tiny sizes; no timing is asserted)."""

import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def test_benchmarks_run_quick():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--quick"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [ln for ln in proc.stdout.splitlines() if "/" in ln and "goal" not in ln]
    assert len(lines) == 13, proc.stdout  # 5 scleral + 5 perforation + 3 palpation rows
    for ln in lines:
        ratio = re.search(r"\s(\d+\.\d{3})\s", ln)
        assert ratio is not None and float(ratio.group(1)) > 0, ln
