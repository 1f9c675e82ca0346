"""`make bench` keeps running (tiny sizes; no timing is asserted): every family's benchmark module
reports rows with a positive ratio."""

import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def test_benchmarks_run_quick():
    from benchmarks.run import family_modules

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--quick"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [ln for ln in proc.stdout.splitlines()[1:] if ln.strip()]
    families = family_modules()
    assert {"scleral", "perforation", "palpation"} <= set(families)
    for family in families:
        assert any(ln.split()[0] == family for ln in lines), f"no benchmark row of {family}:\n{proc.stdout}"
    for ln in lines:
        ratio = re.search(r"\s(\d+\.\d{3})\s", ln)
        assert ratio is not None and float(ratio.group(1)) > 0, ln
