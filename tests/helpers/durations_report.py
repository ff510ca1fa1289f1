"""pytest plugin (tests/conftest.py loads it): the suite's time per test file.

At the end of a run it prints a table (file, tests, seconds of setup + call + teardown, share),
with the number of tests and the wall time; a run of the whole suite (pytest without paths, as
`make pytest`) also writes it to var/test-durations.txt.
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

import pytest

_OUT = Path(__file__).resolve().parents[2] / "var" / "test-durations.txt"
_seconds: dict[str, float] = defaultdict(float)
_tests: dict[str, set[str]] = defaultdict(set)
_t0 = time.perf_counter()


def pytest_sessionstart(session: pytest.Session) -> None:
    global _t0
    _t0 = time.perf_counter()
    _seconds.clear()
    _tests.clear()


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    path = report.nodeid.split("::", 1)[0]
    _seconds[path] += report.duration
    _tests[path].add(report.nodeid)


def table(seconds: dict[str, float], tests: dict[str, set[str]], wall_s: float) -> str:
    total = sum(seconds.values())
    n = sum(len(v) for v in tests.values())
    width = max([len(p) for p in seconds] + [4])
    lines = [f"{'file':{width}s} {'tests':>5s} {'seconds':>8s} {'share':>6s}"]
    for path, s in sorted(seconds.items(), key=lambda kv: -kv[1]):
        share = 100.0 * s / total if total > 0 else 0.0
        lines.append(f"{path:{width}s} {len(tests[path]):5d} {s:8.2f} {share:5.1f}%")
    lines.append(f"{'total':{width}s} {n:5d} {total:8.2f} (wall time {wall_s:.0f} s)")
    return "\n".join(lines)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if not _seconds:
        return
    text = table(_seconds, _tests, time.perf_counter() - _t0)
    terminalreporter.write_sep("=", "time per test file")
    terminalreporter.write_line(text)
    if terminalreporter.config.args_source is not pytest.Config.ArgsSource.TESTPATHS:
        return  # a part of the suite: the whole suite's table stays
    try:
        _OUT.parent.mkdir(parents=True, exist_ok=True)
        _OUT.write_text(text + "\n")
        terminalreporter.write_line(f"(written to {_OUT.relative_to(_OUT.parents[1])})")
    except OSError as exc:  # a read-only checkout still gets the table on the terminal
        terminalreporter.write_line(f"(not written: {exc})")
