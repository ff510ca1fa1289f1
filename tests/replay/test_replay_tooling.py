"""The tools around the tests: the coverage floors (tests/check_coverage.py) and the per-file
durations (tests/helpers/durations_report.py)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


check_coverage = _load("check_coverage", REPO / "tests" / "check_coverage.py")


def test_coverage_floors_check():
    floors = check_coverage.floors()
    assert "services/wheel_gateway/envelope.py" in floors
    assert all(p.startswith("services/") and 0 < f <= 100 for p, f in floors.items())
    got = {"a.py": 91.0, "b.py": 80.0, "c.py": None}
    bad = check_coverage.check(got, {"a.py": 90, "b.py": 85, "c.py": 50})
    assert bad == ["b.py: 80.0 % < floor 85 %", "c.py: not run by the suite (floor 50 %)"]


def test_durations_table():
    import durations_report

    text = durations_report.table(
        {"tests/a.py": 3.0, "tests/b.py": 1.0}, {"tests/a.py": {"x", "y"}, "tests/b.py": {"z"}}, 5
    )
    lines = text.splitlines()
    assert lines[1].split() == ["tests/a.py", "2", "3.00", "75.0%"]
    assert lines[-1].split()[:3] == ["total", "3", "4.00"] and "wall time 5 s" in lines[-1]
