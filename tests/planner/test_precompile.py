"""The README's install command compiles the search kernels once (python -m planner.search.precompile)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_install_block_precompiles_right_after_the_package_install() -> None:
    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- ci:install -->", 1)[1].split("```", 2)[1]
    steps = [step.strip() for step in block.removeprefix("bash").split("&&")]
    assert steps[:2] == ["python -m pip install -e '.[test]'", "python -m planner.search.precompile"]


def test_precompile_loads_every_kernel_and_says_so() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "planner.search.precompile"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("planner: search kernels compiled or loaded in ")
    help_run = subprocess.run([sys.executable, "-m", "planner.search.precompile", "--help"], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=60)
    assert help_run.returncode == 0 and "install" in help_run.stdout
    bad = subprocess.run([sys.executable, "-m", "planner.search.precompile", "--fast"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--fast" in bad.stderr
