"""The display's refresh model: sample-and-hold of the vehicle state at the trial's refresh rate.

The picture changes only at refresh instants, every 1 / refresh_hz from the first state, and each
change shows the first vehicle state at or after its instant; between instants the last picture
is held, whatever the browser's own frame rate. This is the rule of the simulated participant's
display model (services/participant/perception.py, ``DisplayView.display``), restated here
because services share no code; tests/services/display/test_display_frames.py runs both on the
same state streams and requires the same frames.
"""

from __future__ import annotations

import math

#: Tolerance on the refresh instants (same as the participant's display model).
EPS_S = 1e-9


class FrameScheduler:
    """Decides which states become frames (pure: time comes from the states)."""

    def __init__(self, refresh_hz: float) -> None:
        if not (refresh_hz > 0 and math.isfinite(refresh_hz)):
            raise ValueError(f"refresh_hz must be positive, got {refresh_hz!r}")
        self.refresh_hz = float(refresh_hz)
        self.period_s = 1.0 / refresh_hz
        self.anchor_s: float | None = None  # the first state's time: the refresh grid's origin
        self._next_s: float | None = None
        self.frames = 0

    @property
    def next_instant_s(self) -> float | None:
        return self._next_s

    def offer(self, t_s: float) -> bool:
        """A state at time t_s: True when it is shown (the first at or after an instant)."""
        if self._next_s is None:
            self._next_s = t_s
            self.anchor_s = t_s
        if t_s + EPS_S >= self._next_s:
            # accumulated like DisplayView.display, so both put the instants on the same floats
            while self._next_s <= t_s + EPS_S:
                self._next_s += self.period_s
            self.frames += 1
            return True
        return False

    def seek(self, t_s: float) -> None:
        """Playback jumped to t_s (a replay's seek): the caller shows the state at t_s at once;
        the next instant is the first of the original grid after it, so a replayed trial keeps
        the frame phase it had when it was recorded."""
        if self.anchor_s is None:
            return
        k = math.floor((t_s - self.anchor_s) / self.period_s + EPS_S) + 1
        self._next_s = self.anchor_s + max(k, 0) * self.period_s
