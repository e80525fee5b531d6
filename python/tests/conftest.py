"""Shared fixtures of the Python module's tests: the shipped files and the built `fotune` binary.

ctest sets PYTHONPATH (build/python), FOTUNE_SOURCE_DIR and FOTUNE_BINARY; run by hand:
    PYTHONPATH=build/python FOTUNE_BINARY=build/cli/fotune /usr/bin/python3 -m pytest python/tests
"""
import os
import pathlib
import subprocess

import pytest

SOURCE = pathlib.Path(os.environ.get("FOTUNE_SOURCE_DIR",
                                     pathlib.Path(__file__).resolve().parents[2]))
STUDIES = SOURCE / "studies"
BINARY = os.environ.get("FOTUNE_BINARY", str(SOURCE / "build" / "cli" / "fotune"))
PAPER_CASE = STUDIES / "cases" / "paper_chua.json"
PAPER_GAINS = STUDIES / "gains" / "paper.json"
PAPER_SPACE = STUDIES / "spaces" / "paper_core.json"


def run_cli(*args, check=True):
    """Runs the built fotune binary; returns the CompletedProcess (text output)."""
    done = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if check and done.returncode not in (0, 1):
        raise AssertionError(f"fotune {' '.join(map(str, args))}: exit {done.returncode}\n"
                             f"{done.stdout}\n{done.stderr}")
    return done


@pytest.fixture
def fotune():
    import fotune as module
    return module


@pytest.fixture
def paper(fotune):
    return fotune.load_case(str(PAPER_CASE)), fotune.load_gains(str(PAPER_GAINS))
