"""Shared fixtures: the source tree, the built CLI (ctest passes CROWDGAIL_BIN) and scenes."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(os.environ.get("CROWDGAIL_ROOT", pathlib.Path(__file__).resolve().parents[3]))
SCENES = ROOT / "scenes"
MODELS = ROOT / "assets" / "models" / "circle_crossing"


@pytest.fixture(scope="session")
def cli():
    """Runs build/crowdgail with the given arguments; returns its stdout."""
    binary = os.environ.get("CROWDGAIL_BIN", str(ROOT / "build" / "crowdgail"))

    def run(*args):
        done = subprocess.run([binary, *map(str, args)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout

    return run
