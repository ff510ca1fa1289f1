"""Live trials in Foxglove or Lichtblick: every logged topic with its JSON Schema over the
Foxglove WebSocket protocol, and the track, obstacles and vehicle as 3D scene entities
(docs/display.md, "Foxglove"). The same trial's MCAP opens afterwards with the layout in
docs/foxglove_layout.json."""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    from .bridge import main as bridge_main

    return bridge_main(argv)
