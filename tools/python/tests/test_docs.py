"""docs/python.md's examples run as written (from the source tree's root)."""

import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT

EXAMPLES = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "python.md").read_text(), re.S)


def test_three_examples():
    assert len(EXAMPLES) == 3


@pytest.mark.parametrize("k", range(len(EXAMPLES)))
def test_example_runs(k):
    done = subprocess.run([sys.executable, "-c", EXAMPLES[k]], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", str(ROOT / "build" / "python"))})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()
