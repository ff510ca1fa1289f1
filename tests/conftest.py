import os
import shutil
import subprocess
import sys

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

# the time per test file, printed at the end and written to var/test-durations.txt
pytest_plugins = ("durations_report",)


def _coverage_paused(item: pytest.Item):
    """Line coverage is measured on the tests that are not marked slow (docs/testing.md): the
    slow ones (whole in-process studies, real-time trials) add no line the floors need and
    tracing doubles their time. Returns the running Coverage to resume, or None."""
    if item.get_closest_marker("slow") is None:
        return None
    try:
        from coverage import Coverage
    except ImportError:
        return None
    cov = Coverage.current()
    if cov is None:
        return None
    cov.stop()
    return cov


def _without_coverage_if_slow(item: pytest.Item):
    cov = _coverage_paused(item)
    try:
        return (yield)
    finally:
        if cov is not None:
            cov.start()


# set-up, call and tear-down of a slow test each run with coverage paused
pytest_runtest_setup = pytest.hookimpl(wrapper=True)(_without_coverage_if_slow)
pytest_runtest_call = pytest.hookimpl(wrapper=True)(_without_coverage_if_slow)
pytest_runtest_teardown = pytest.hookimpl(wrapper=True)(_without_coverage_if_slow)


@pytest.fixture
def router():
    """A real Zenoh router process on a free loopback port; yields its endpoint."""
    from masc.runtime.bus import free_port

    port = free_port()
    p = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    assert p.stdout is not None
    line = p.stdout.readline().decode()
    assert "listening" in line, line
    yield f"tcp/127.0.0.1:{port}"
    p.terminate()
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()


CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture
def chromium_path():
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed (make browser-deps)")
    return CHROMIUM


@pytest.fixture(scope="session")
def acados_overwritten(tmp_path_factory):
    """casadi 3.8's folder with comma-deps-acados' copies written over it (skips if those
    copies are not on disk)."""
    from casadi_scratch import acados_overwritten_site

    return acados_overwritten_site(tmp_path_factory)
