"""The package's layers hold: the import-linter contract in pyproject.toml ([tool.importlinter],
the order stated in words above it) is kept by the whole import graph, imports inside
functions included. Run in a fresh interpreter so that grimp reads the source as it is."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_layers_contract_is_kept():
    run = subprocess.run(
        [sys.executable, "-c", "from importlinter.cli import lint_imports_command; lint_imports_command()",
         str(ROOT / "pyproject.toml"), "--no-cache", "--no-logo"],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    report = run.stdout + run.stderr
    # a missing import-linter (the `test` extra) fails here too, with its ImportError in the report
    assert run.returncode == 0, f"the layers contract is broken (broken chains below):\n{report}"
    assert "turboelectric layers KEPT" in report, report


SRC = ROOT / "src" / "turboelectric"
# a module is one job a reader takes in at once (issue 19: "none over ~400 lines")
MODULE_LINES_MAX = 400


def test_no_module_is_longer_than_one_job():
    long = {str(p.relative_to(SRC)): n for p in SRC.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MODULE_LINES_MAX}
    assert not long, f"modules over {MODULE_LINES_MAX} lines, to split by job: {long}"


def test_every_module_says_its_job():
    import ast

    silent = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
              if ast.get_docstring(ast.parse(p.read_text())) is None]
    assert not silent, f"modules without a docstring: {silent}"
