"""Where the surveillance page gets its sets from, and where its keyboard answers go.

A source follows `SetSource`: the page server asks it for the current public state (never the
truth), for the (truth, difficulty) of a stimulus seed it has announced (server side only, to
render the PNG), for sets it expects next (to render ahead), and hands it keyboard answers.

* `InProcessSource` owns a `SurveillanceCore` and steps it by a clock: surveillance-only
  training trials and tests, no bus needed.
* `FeedSource` is fed `surveillance/set` messages by whoever holds a bus subscription
  (``feed.on_set(msg)``) and passes answers to a publish callable (``surveillance/response``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import schemas
from masc.runtime.core import Inputs
from schemas import Header, SurveillanceSet, unstamped
from schemas.surveillance import Answer, SurveillanceResponse, SurveillanceSummary

from .core import ScheduleBy, SurveillanceCore
from .params import SurveillanceParams, resolve


@dataclass(frozen=True)
class PublicState:
    """What the participant's page may know about the screen: no truth, no difficulty."""

    version: int
    set_id: int
    phase: str  # "set" | "transition" | "idle"
    stimulus_seed: int | None  # only while a set is shown
    onset_s: float | None
    deadline_s: float | None
    pace_s: float | None

    def as_json(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "set_id": self.set_id,
            "phase": self.phase,
            "stimulus_seed": self.stimulus_seed,
            "onset_s": self.onset_s,
            "deadline_s": self.deadline_s,
            "pace_s": self.pace_s,
        }


@dataclass(frozen=True)
class StimulusKey:
    seed: int
    danger: bool
    difficulty: float


class SetSource(Protocol):
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def client_connected(self) -> None: ...
    def state(self) -> PublicState | None: ...
    def stimulus(self, seed: int) -> StimulusKey | None: ...
    def upcoming(self) -> list[StimulusKey]: ...
    def respond(self, set_id: int, answer: Answer) -> None: ...
    def add_listener(self, fn: Callable[[PublicState], None]) -> None: ...


class _Tracker:
    """Public state and known stimuli from the stream of surveillance/set messages."""

    KNOWN_SEEDS = 64

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._state: PublicState | None = None
        self._seeds: dict[int, StimulusKey] = {}
        self._listeners: list[Callable[[PublicState], None]] = []

    def add_listener(self, fn: Callable[[PublicState], None]) -> None:
        self._listeners.append(fn)

    def on_set(self, msg: SurveillanceSet) -> None:
        changed = None
        with self._lock:
            if msg.phase == "set" and msg.truth is not None:
                self._seeds[msg.stimulus_seed] = StimulusKey(
                    msg.stimulus_seed, msg.truth == "danger", msg.difficulty
                )
                while len(self._seeds) > self.KNOWN_SEEDS:
                    self._seeds.pop(next(iter(self._seeds)))
            cur = self._state
            if cur is None or (cur.set_id, cur.phase) != (msg.set_id, msg.phase):
                showing = msg.phase == "set"
                self._state = PublicState(
                    version=0 if cur is None else cur.version + 1,
                    set_id=msg.set_id,
                    phase=msg.phase,
                    stimulus_seed=msg.stimulus_seed if showing else None,
                    onset_s=msg.onset_s if showing else None,
                    deadline_s=msg.deadline_s if showing else None,
                    pace_s=msg.pace_s if showing else None,
                )
                changed = self._state
        if changed is not None:
            for fn in self._listeners:
                fn(changed)

    def state(self) -> PublicState | None:
        with self._lock:
            return self._state

    def stimulus(self, seed: int) -> StimulusKey | None:
        with self._lock:
            return self._seeds.get(seed)


def planner(
    cfg: schemas.TrialConfig, params: SurveillanceParams | dict | None = None
) -> Callable[[int], StimulusKey]:
    """set_id -> the stimulus the core will show for it (same trial config and params), so a
    page fed over the bus can render the next set before it is announced."""
    from .task import PaceSchedule, SurveillanceTask

    task = SurveillanceTask(resolve(params), PaceSchedule(("high",)), cfg.seed)

    def predict(set_id: int) -> StimulusKey:
        seed, truth, difficulty = task.planned(set_id)
        return StimulusKey(seed, truth == "danger", difficulty)

    return predict


class FeedSource(_Tracker):
    """Sets pushed in from a bus subscription; answers published through `publish`.

    With `predict` (see `planner`) the page renders the next set ahead of its announcement.
    """

    def __init__(
        self,
        publish: Callable[[SurveillanceResponse], None],
        predict: Callable[[int], StimulusKey] | None = None,
    ) -> None:
        super().__init__()
        self._publish = publish
        self._predict = predict

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass

    def client_connected(self) -> None:
        pass

    def set_planner(self, predict: Callable[[int], StimulusKey] | None) -> None:
        """A new trial's stimulus plan (its seed)."""
        self._predict = predict

    def upcoming(self) -> list[StimulusKey]:
        st = self.state()
        if self._predict is None or st is None:
            return []
        # After set k (or during its transition) comes set k + 1; idle carries the next id.
        return [self._predict(st.set_id if st.phase == "idle" else st.set_id + 1)]

    def respond(self, set_id: int, answer: Answer) -> None:
        # The bus shell stamps the header (time of the key press as it publishes).
        self._publish(
            SurveillanceResponse(header=unstamped(), set_id=set_id, answer=answer, input="keyboard")
        )


class InProcessSource(_Tracker):
    """Owns a SurveillanceCore and steps it by `clock` (default: monotonic seconds).

    With ``threaded=True`` (the default) `start()` runs a stepping thread at the core's period;
    with ``threaded=False`` the owner calls `step_to(t)` itself (deterministic tests).
    ``start_on="connect"`` starts the trial clock when the first page connects (the
    participant's screen is up) instead of when the server starts.
    """

    def __init__(
        self,
        cfg: schemas.TrialConfig,
        params: SurveillanceParams | dict | None = None,
        *,
        schedule_by: ScheduleBy = "time",
        clock: Callable[[], float] = time.monotonic,
        threaded: bool = True,
        start_on: Literal["serve", "connect"] = "serve",
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.params = resolve(params)
        self.core = SurveillanceCore(cfg, self.params, schedule_by=schedule_by)
        self.inputs = Inputs(self.core.inputs)
        self._clock = clock
        self._threaded = threaded
        self._start_on = start_on
        self._serving = False
        self._t0: float | None = None
        self._t_last = 0.0
        self._pending: list[tuple[float, int, Answer]] = []
        self._seq = 0
        self._step_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.outcomes: list[schemas.SurveillanceOutcome] = []
        self.finished = threading.Event()

    # time since start, s
    def now(self) -> float:
        if self._t0 is None:
            return 0.0
        return self._clock() - self._t0

    def start(self) -> None:
        """Called when the server starts; starts the trial unless it waits for a page."""
        self._serving = True
        if self._start_on == "serve":
            self._begin()

    def client_connected(self) -> None:
        if self._serving and self._start_on == "connect":
            self._begin()

    def _begin(self) -> None:
        with self._step_lock:
            if self._t0 is not None:
                return
            self._t0 = self._clock()
        self.step_to(0.0)
        if self._threaded:
            self._thread = threading.Thread(target=self._run, name="surveillance-core", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        with self._step_lock:
            for key, msg in self.core.shutdown(self._t_last):
                self._handle(key, msg)

    def respond(self, set_id: int, answer: Answer) -> None:
        with self._step_lock:
            self._pending.append((max(self.now(), self._t_last), set_id, answer))

    def upcoming(self) -> list[StimulusKey]:
        seed, truth, difficulty = self.core.planned(self.core.task.next_set_id)
        return [StimulusKey(seed, truth == "danger", difficulty)]

    def summary(self) -> SurveillanceSummary:
        return self.core.summary()

    def step_to(self, t_s: float) -> None:
        """Deliver the keyboard answers received so far and step the core at trial time t_s."""
        with self._step_lock:
            for t_press, set_id, answer in self._pending:
                self._seq += 1
                header = Header(
                    t_mono_ns=0,
                    t_sim_s=t_press,
                    seq=self._seq,
                    valid=True,
                    trial_id=self.cfg.trial_id,
                    source="surveillance_page",
                )
                resp = SurveillanceResponse(
                    header=header, set_id=set_id, answer=answer, input="keyboard"
                )
                self.inputs.deliver("surveillance/response", resp, t_press)
            self._pending.clear()
            self._t_last = t_s
            outs = self.core.step(t_s, self.inputs)
            for key, msg in outs:
                self._handle(key, msg)
            if self.core.done():
                self.finished.set()

    def _handle(self, key: str, msg: schemas.Message) -> None:
        if key == "surveillance/set":
            assert isinstance(msg, SurveillanceSet)
            self.on_set(msg)
        elif key == "surveillance/outcome":
            assert isinstance(msg, schemas.SurveillanceOutcome)
            self.outcomes.append(msg)

    def _run(self) -> None:
        period = self.core.period_s
        k = 0
        while not self._stop.is_set() and not self.core.done():
            k += 1
            target = k * period
            delay = target - self.now()
            if delay > 0 and self._stop.wait(delay):
                break
            self.step_to(self.now())
