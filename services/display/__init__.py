"""The driver display: what the participant sees on the main screen (docs/display.md).

A process on the bus (live.py) or a replay of a trial log (replay.py) serves a three.js driver
view to browsers over a WebSocket; the picture changes at the trial's refresh rate only
(frames.py, the participant model's rule); pages a person drives with steer through it.

    python -m services.display --trial-config FILE [bus flags]     # in a trial
    python -m services.display --replay DIR/trial.mcap             # a recorded trial
"""

from __future__ import annotations

import sys


def url(host: str | None = None, port: int | None = None) -> str:
    """The driver view's address (config/display.yaml server.host/port unless given)."""
    from .params import load

    server = load().server
    h = host or server.host
    return f"http://{'[' + h + ']' if ':' in h else h}:{server.port if port is None else port}/"


def surveillance_page() -> tuple[str, dict[str, list[str]]]:
    """The surveillance page's address and answer keys, read from the surveillance task's own
    tuning file (config/surveillance.yaml page.*), so the combined page embeds the right page
    and forwards the right keys without a second copy of either."""
    from masc.runtime.config import raw_config

    page = raw_config("surveillance")["page"]
    return f"http://{page['host']}:{page['port']}/", {
        "danger": list(page["danger_keys"]),
        "clear": list(page["clear_keys"]),
    }


def main(argv: list[str] | None = None) -> int:
    """`--replay FILE` serves a recorded trial; otherwise the live process of a trial."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--replay" in args or any(a.startswith("--replay=") for a in args):
        from .replay import main as replay_main

        return replay_main(args)
    from .live import main as live_main

    return live_main(args)
