import os
import subprocess
import json

import pytest

SOURCE = os.environ.get("IBRSIM_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
BINARY = os.environ.get("IBRSIM_BINARY", os.path.join(SOURCE, "build", "bin", "ibrsim"))


def case(name):
    return os.path.join(SOURCE, "cases", "paper", name + ".toml")


def cli_json(*args):
    p = subprocess.run([BINARY, *args], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.fixture
def tmp_out(tmp_path):
    return str(tmp_path)
