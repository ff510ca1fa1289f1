"""The station's controls as a person uses them: the wheel's resume button.

After a torque-path fault the motor engages again only on a fresh press of the resume button
(services/arbiter). A person notices that the wheel has stopped assisting (it is no longer
engaged) and presses the button after a moment, again now and then while it stays so. The
scripted drivers and the simulated participant stand in for that person with `ResumePress`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ResumePress:
    #: how long the wheel has not assisted before the button is pressed (s)
    after_s: float = 1.5
    #: how long a press is held (s)
    hold_s: float = 0.2
    #: a second press after this long if the wheel still does not assist (s)
    repeat_s: float = 3.0

    def __post_init__(self) -> None:
        self.engaged_once = False
        self.since: float | None = None  # the wheel not engaged since
        self.pressed_at: float | None = None

    def step(self, t_s: float, engaged: bool) -> bool:
        """Whether the button is held now."""
        if engaged:
            self.engaged_once = True
            self.since = None
        elif self.engaged_once and self.since is None:
            self.since = t_s
        if self.pressed_at is not None and t_s - self.pressed_at < self.hold_s:
            return True
        waited = self.since is not None and t_s - self.since >= self.after_s
        again = self.pressed_at is None or t_s - self.pressed_at >= self.repeat_s
        if not engaged and waited and again:
            self.pressed_at = t_s
            return True
        return False
