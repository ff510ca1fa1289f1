"""The import rule of docs/architecture.md, as the gate checks it (lint-imports, contracts in
pyproject.toml): it holds on the tree, and a deliberate violation in a copy of the tree fails it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("masc", "schemas", "services", "world", "analysis")
LINT = Path(sys.executable).with_name("lint-imports")


def _copy_tree(dst: Path) -> None:
    for pkg in PACKAGES:
        shutil.copytree(
            REPO / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__", "node_modules")
        )
    shutil.copy(REPO / "pyproject.toml", dst / "pyproject.toml")


def _lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(LINT), "--config", str(root / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture
def tree(tmp_path):
    if not LINT.exists():
        pytest.skip("lint-imports not installed (make setup)")
    _copy_tree(tmp_path)
    return tmp_path


def test_the_tree_keeps_every_contract(tree):
    r = _lint(tree)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


@pytest.mark.parametrize(
    ("module", "line", "contract"),
    [
        # the runtime importing a service, lazily inside a function as the old registry did
        (
            "masc/runtime/bus.py",
            "def _x():\n    from services.vehicle.core import VehicleCore\n",
            "the runtime knows no service",
        ),
        # one service reaching into another's internals
        (
            "services/arbiter/consolidation.py",
            "from services.autonomy.speed_limit import SpeedLimiter\n",
            "bus services import nothing of each other",
        ),
        # a service using the application layer
        ("services/vehicle/model.py", "import masc.lab.metrics\n", "no application code"),
        # the leaf package importing a service
        ("world/track.py", "import services.vehicle\n", "world is a leaf"),
    ],
)
def test_a_deliberate_violation_fails_the_gate(tree, module, line, contract):
    path = tree / module
    path.write_text(path.read_text() + "\n" + line)
    r = _lint(tree)
    assert r.returncode != 0
    assert "BROKEN" in r.stdout and contract in r.stdout, r.stdout
