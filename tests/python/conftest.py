"""Fixtures of the Python module's tests: the source tree, the command line built beside the module, and a runner.

ctest sets DELTATUNE_SOURCE_DIR, DELTATUNE_CLI (the deltatune executable of the same build) and PYTHONPATH (the
build's python/ folder); run by hand:
  DELTATUNE_CLI=build/deltatune PYTHONPATH=build/python python3 -m pytest tests/python
"""
import json
import os
import subprocess
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("DELTATUNE_SOURCE_DIR", Path(__file__).resolve().parents[2]))
CLI = os.environ.get("DELTATUNE_CLI", str(SOURCE / "build" / "deltatune"))


@pytest.fixture(autouse=True)
def in_source_tree(monkeypatch):
    """Every test runs in the source tree, so that the module and the CLI are given the same relative paths."""
    monkeypatch.chdir(SOURCE)


def cli(*args, expect=0):
    """Runs the command line; returns (stdout, stderr). `expect`: the exit code it must give."""
    p = subprocess.run([CLI, *args], cwd=SOURCE, capture_output=True, text=True)
    assert p.returncode == expect, f"deltatune {' '.join(args)}: exit {p.returncode}\n{p.stderr}"
    return p.stdout, p.stderr


def cli_json(*args, expect=0):
    return json.loads(cli(*args, "--json", expect=expect)[0])
