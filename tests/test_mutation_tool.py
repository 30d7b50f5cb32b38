"""tools/mutation.py runs (so `make mutation` does not rot between its runs): one mutant of
the gas folder in a clone of HEAD under a temporary folder, reported to a temporary file.
What is checked: the clone was mutated, not this checkout; the mutant's outcome is the one
its test command gives; the report's figures hold together."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_mutation_run_mutates_a_clone_and_reports(tmp_path):
    pytest.importorskip("cosmic_ray", reason="the extra turboelectric[mutation]")
    if subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")
    before = subprocess.run(["git", "status", "--porcelain", "src"], cwd=ROOT, capture_output=True, text=True).stdout
    work, out = tmp_path / "work", tmp_path / "mutation.json"
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "mutation.py"), "run", "--per-folder", "1",
                           "--folders", "gas", "--budget-min", "10", "--work", str(work), "--out", str(out)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    after = subprocess.run(["git", "status", "--porcelain", "src"], cwd=ROOT, capture_output=True, text=True).stdout
    assert after == before  # this checkout untouched
    assert subprocess.run(["git", "diff", "--quiet"], cwd=work / "tree").returncode == 0  # the clone restored
    r = json.loads(out.read_text())
    gas = r["folders"]["gas"]
    assert gas["sampled"] == 1 and gas["killed"] + gas["survived"] + len(gas["equivalent"]) == 1
    assert r["killed"] == gas["killed"] and r["survived"] == gas["survived"]
    lo, hi = gas["score_ci95"]
    assert 0.0 <= lo <= hi <= 1.0 and gas["population"] > 100
    (m,) = r["mutants"]
    assert m["module"].startswith("src/turboelectric/gas/") and m["diff"].count("\n+") >= 1
    assert math.isfinite(r["last_run"]["wall_s"]) and r["last_run"]["mutants_run"] == 1
