"""The tools around the tests: the per-file durations (tests/helpers/durations_report.py)."""

from __future__ import annotations


def test_durations_table():
    import durations_report

    text = durations_report.table(
        {"tests/a.py": 3.0, "tests/b.py": 1.0}, {"tests/a.py": {"x", "y"}, "tests/b.py": {"z"}}, 5
    )
    lines = text.splitlines()
    assert lines[1].split() == ["tests/a.py", "2", "3.00", "75.0%"]
    assert lines[-1].split()[:3] == ["total", "3", "4.00"] and "wall time 5 s" in lines[-1]
