"""`masc display`: --replay serves a recorded trial (the same server as
`python -m services.display --replay`); without a mode it prints its help; `masc demo` names
the view's address from the display's config."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import urllib.request

from masc.lab.trial import run_inprocess
from masc.runtime.bus import free_port
from schemas import TrialConfig


def test_masc_display_replay_serves_the_trial(tmp_path):
    run_inprocess(TrialConfig(track="gen:3:450", obstacles=False, max_time_s=5.0), tmp_path)
    port = free_port()
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "masc.lab.cli", "display", "--replay"),
            *(str(tmp_path / "trial.mcap"), "--port", str(port), "--paused"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        end = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/replay", timeout=1) as r:
                    state = json.loads(r.read())
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < end
                time.sleep(0.2)
        assert not state["playing"] and state["t_end_s"] > 4.9
    finally:
        proc.terminate()
        proc.wait(10)


def test_masc_display_without_a_mode_prints_help(capsys):
    from masc.lab.display_cli import main

    assert main([]) == 2
    assert "--replay" in capsys.readouterr().out


def test_bad_replay_file_is_a_clear_error(tmp_path, capsys):
    from services.display import main

    (tmp_path / "x.mcap").write_bytes(b"not a log")
    assert main(["--replay", str(tmp_path / "x.mcap")]) == 2
    assert "x.mcap" in capsys.readouterr().err
