"""Study designs as data: presets in studies/*.yaml (spec section 5) and custom files alike.

A study file names its factors and their levels; each level sets TrialConfig fields. Conditions
are the full factorial of the levels (or an explicit list of level combinations), identified as
the level ids joined by "-" in factor order (e.g. ``adaptive-biased-2.5hz``). The order of
conditions per participant comes from an n x n Latin square: Williams-balanced by default (every
condition once per position and once per participant; for even n every ordered pair of
conditions adjacent exactly once; for odd n two squares, the second the mirror of the first),
or cyclic. Participant k (0-based, label ``sub-<k+1>`` zero-padded) gets row k mod rows.

Also in the file: training phases (run before the counterbalanced trials), the surveys given
after each trial, the tracks (by position in the order, or by condition), the restart rule
(restart a trial when an obstacle is hit, at most ``max_restarts`` times) and the base
configuration shared by every trial. Format reference: docs/studies.md.

``masc study list`` and ``masc study schedule NAME --participants N [--json]`` (``main``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from schemas import TrialConfig
from schemas.trial import task_urgency

STUDIES_DIR = Path(__file__).resolve().parents[2] / "studies"

_ID = re.compile(r"^[A-Za-z0-9_.]{1,32}$")
_TRACK = re.compile(r"^([1-6]|gen:\d{1,9}(:\d{3,5})?)$")
#: TrialConfig fields a study may set; the rest belong to the runner (ids, seeds, run mode).
SETTABLE = frozenset(TrialConfig.model_fields) - {
    "trial_id",
    "mode",
    "t0_mono_ns",
    "participant_seed",
    "seed",
    "track",
    "task_only",
}
Survey = Literal["nasa_tlx", "workload_scale", "trust_scale", "jian_trust"]


class _S(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False)


def _check_settable(d: dict[str, Any], where: str) -> dict[str, Any]:
    bad = sorted(set(d) - SETTABLE)
    if bad:
        raise ValueError(
            f"{where}: cannot set {bad}; settable TrialConfig fields: {sorted(SETTABLE)}"
        )
    return d


class Level(_S):
    id: str
    label: str = ""
    set: dict[str, Any] = {}

    @model_validator(mode="after")
    def _ok(self) -> Level:
        if not _ID.match(self.id):
            raise ValueError(f"level id {self.id!r}: letters, digits, '_' or '.' (no '-')")
        _check_settable(self.set, f"level {self.id!r}")
        return self


class Factor(_S):
    name: str
    label: str = ""
    levels: Annotated[list[Level], Field(min_length=2)]
    #: part of the assistance scheme (spider plots compare schemes over the other factors)
    scheme: bool = False

    @model_validator(mode="after")
    def _ok(self) -> Factor:
        if not _ID.match(self.name):
            raise ValueError(f"factor name {self.name!r}: letters, digits, '_' or '.'")
        ids = [lv.id for lv in self.levels]
        if len(set(ids)) != len(ids):
            raise ValueError(f"factor {self.name!r}: duplicate level ids {ids}")
        return self


TrackLength = Annotated[float, Field(ge=200.0, le=20000.0)]


def track_of_length(track: str, length_m: float | None) -> str:
    """`track` made `length_m` long: reference track N becomes its generator seed at that length
    (the same start, world.track.REFERENCE_SEEDS), gen:SEED[:L] becomes gen:SEED:length."""
    from world.track import REFERENCE_SEEDS

    if length_m is None:
        return track
    seed = track.split(":")[1] if track.startswith("gen:") else str(REFERENCE_SEEDS[int(track)])
    return f"gen:{seed}:{round(length_m)}"


class TrainingTrial(_S):
    label: str
    kind: Literal["drive", "surveillance-only", "combined"] = "drive"
    #: the longest it runs: a surveillance-only trial's schedule runs over it; a trial that
    #: drives ends at the end of its track (a cap above the drive)
    max_time_s: Annotated[float, Field(gt=0, le=3600)]
    #: its track's length (the protocol's duration at the trial's speed), else the study's
    track_length_m: TrackLength | None = None
    set: dict[str, Any] = {}

    @model_validator(mode="after")
    def _ok(self) -> TrainingTrial:
        _check_settable(self.set, f"training trial {self.label!r}")
        return self


class LatinSpec(_S):
    size: Annotated[int, Field(ge=1, le=64)]
    balance: Literal["williams", "cyclic"] = "williams"


class RestartRule(_S):
    on_obstacle_hit: bool = True
    max_restarts: Annotated[int, Field(ge=0, le=20)] = 3


class SsqSpec(_S):
    """Simulator-sickness questionnaire (Kennedy et al. 1993) before and after the trials, and its
    stop rule: the session ends when a total score reaches ``stop_total`` or a nausea, vertigo
    or dizziness symptom is rated severe (3)."""

    before: bool = True
    after: bool = True
    at_breaks: bool = False
    #: 75 is a choice: in the upper range of scores reported for driving simulators; labs set
    #: their own ethics-approved value
    stop_total: Annotated[float, Field(ge=0.0)] = 75.0


class SessionSpec(_S):
    """The steps of a session around the trials (spec section 5: consent and demographics before
    anything else; the eye tracker's calibration and pupil baseline where the study uses it)."""

    consent: bool = True
    demographics: bool = True
    ssq: SsqSpec = SsqSpec()
    #: wheel set-up: torque-sensor zero and drift check, wheel centred, +-90 deg range, autocentre
    wheel_setup: bool = True
    #: eye-tracker calibration and the pupil baseline: "auto" when a trial uses the estimator
    eye_setup: Literal["auto", "yes", "no"] = "auto"
    pupil_baseline_recordings: Annotated[int, Field(ge=1, le=5)] = 2
    pupil_baseline_s: Annotated[float, Field(gt=0.0, le=300.0)] = 30.0
    #: a break after every N counterbalanced trials (0: no breaks)
    break_every: Annotated[int, Field(ge=0, le=100)] = 0
    #: the preset's expected session length, minutes (information for scheduling people)
    expected_minutes: Annotated[float, Field(gt=0.0, le=600.0)] | None = None


def _validated(fields: dict[str, Any]) -> TrialConfig:
    cfg = TrialConfig.model_validate(fields)
    urgency = task_urgency(cfg.urgency, cfg.pace_schedule)
    return cfg if urgency == cfg.urgency else cfg.model_copy(update={"urgency": urgency})


class Study(_S):
    name: str
    title: str = ""
    source: str = ""
    participants: Annotated[int, Field(ge=1, le=1000)]
    factors: Annotated[list[Factor], Field(min_length=1)]
    #: "all" (full factorial) or a list of {factor: level id}
    conditions: Literal["all"] | list[dict[str, str]] = "all"
    base: dict[str, Any] = {}
    latin_square: LatinSpec
    tracks: Annotated[list[str], Field(min_length=1)]
    #: every track made this long (track_of_length), else the tracks' own lengths
    track_length_m: TrackLength | None = None
    track_assignment: Literal["position", "condition"] = "position"
    #: the side of a biased autonomy's bias by position in the order (position mod the list's
    #: length; left keeps the sign of bias_m, right flips it): Experiment 1's "left or right".
    #: With a Williams square every biased condition meets each side equally often.
    bias_sides: list[Literal["left", "right"]] = []
    surveys: list[Survey] = []
    #: surveys asked once per half of the track (Experiment 2: the pace changes at half way),
    #: both halves after the trial, one page each
    surveys_per_half: list[Survey] = []
    #: NASA-TLX followed by its 15 pairwise comparisons (the weighted score)
    tlx_pairwise: bool = False
    training: list[TrainingTrial] = []
    restart: RestartRule = RestartRule()
    session: SessionSpec = SessionSpec()
    notes: str = ""

    @model_validator(mode="after")
    def _ok(self) -> Study:
        if not _ID.match(self.name):
            raise ValueError(f"study name {self.name!r}: letters, digits, '_' or '.'")
        names = [f.name for f in self.factors]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate factor names {names}")
        _check_settable(self.base, "base")
        for t in self.tracks:
            if not _TRACK.match(t):
                raise ValueError(f"track {t!r}: expected 1..6, gen:SEED or gen:SEED:LENGTH_M")
        combos = self.level_combinations()
        if len(combos) != self.latin_square.size:
            raise ValueError(
                f"latin_square.size {self.latin_square.size} != number of conditions {len(combos)}"
            )
        ids = [self.condition_id(c) for c in combos]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate conditions {ids}")
        both = sorted(set(self.surveys) & set(self.surveys_per_half))
        if both:
            raise ValueError(f"surveys {both} are asked per trial and per half: choose one")
        # Every condition and training trial must make a valid TrialConfig.
        for c in combos:
            try:
                self._config_for(c)
            except ValidationError as exc:
                e = exc.errors(include_url=False)[0]
                raise ValueError(
                    f"condition {self.condition_id(c)!r}: "
                    f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                ) from None
        for i, tt in enumerate(self.training):
            try:
                self.training_config(tt, i)
            except ValidationError as exc:
                e = exc.errors(include_url=False)[0]
                raise ValueError(f"training {tt.label!r}: {e['loc']}: {e['msg']}") from None
        return self

    # -- conditions ---------------------------------------------------------------------------

    def level_combinations(self) -> list[dict[str, str]]:
        """Conditions as {factor: level id}, in design order."""
        if self.conditions == "all":
            grids = itertools.product(*[[lv.id for lv in f.levels] for f in self.factors])
            return [dict(zip([f.name for f in self.factors], g, strict=True)) for g in grids]
        out = []
        for c in self.conditions:
            if set(c) != {f.name for f in self.factors}:
                raise ValueError(
                    f"condition {c}: needs exactly the factors {[f.name for f in self.factors]}"
                )
            for f in self.factors:
                if c[f.name] not in [lv.id for lv in f.levels]:
                    raise ValueError(f"condition {c}: {c[f.name]!r} is no level of {f.name!r}")
            out.append(dict(c))
        return out

    def condition_id(self, combo: dict[str, str]) -> str:
        return "-".join(combo[f.name] for f in self.factors)

    @property
    def condition_ids(self) -> list[str]:
        return [self.condition_id(c) for c in self.level_combinations()]

    def levels_of(self, condition: str) -> dict[str, str]:
        for c in self.level_combinations():
            if self.condition_id(c) == condition:
                return c
        raise KeyError(
            f"study {self.name}: no condition {condition!r}; known: {self.condition_ids}"
        )

    def _config_for(self, combo: dict[str, str], **extra: Any) -> TrialConfig:
        fields: dict[str, Any] = dict(self.base)
        for f in self.factors:
            lv = next(lv for lv in f.levels if lv.id == combo[f.name])
            fields.update(lv.set)
        fields.update(extra)
        return _validated(fields)

    def trial_config(self, condition: str, position: int, **extra: Any) -> TrialConfig:
        """TrialConfig of `condition` at `position` in a participant's order (track chosen by the
        study's track assignment); `extra` sets runner fields (trial_id, seeds, max_time_s...)."""
        combo = self.levels_of(condition)
        if self.track_assignment == "position":
            track = self.tracks[position % len(self.tracks)]
        else:
            track = self.tracks[self.condition_ids.index(condition) % len(self.tracks)]
        track = track_of_length(track, self.track_length_m)
        return self._sided(self._config_for(combo, track=track, **extra), position)

    def _sided(self, cfg: TrialConfig, position: int) -> TrialConfig:
        """`cfg` with its bias on the side of `position` (bias_sides)."""
        if not self.bias_sides or cfg.bias_m == 0.0:
            return cfg
        side = self.bias_sides[position % len(self.bias_sides)]
        return cfg.model_copy(update={"bias_m": cfg.bias_m if side == "left" else -cfg.bias_m})

    def training_config(self, tt: TrainingTrial, index: int, **extra: Any) -> TrialConfig:
        track = self.tracks[index % len(self.tracks)]
        track = track_of_length(track, tt.track_length_m or self.track_length_m)
        fields = {**self.base, **tt.set, "max_time_s": tt.max_time_s, "track": track, **extra}
        return self._sided(_validated(fields), index)

    # -- duration -------------------------------------------------------------------------------

    def estimated_minutes(self) -> float:
        """A session's length for planning people's time: 10 min for consent, demographics and
        the wheel set-up (+5 with the eye tracker), 1 min per sickness questionnaire, each
        training trial's length plus 0.5 min, each trial's drive (track length at its speed:
        12.5, 22.5 or about 15 m/s) plus 0.5 min and its surveys (NASA-TLX 1.5 min with the
        pairwise comparisons 3, a scale 0.5, the Jian checklist 1.5; per half twice), 3 min per
        break, and 10 % for restarts."""
        from world.track import load_track

        ss = self.session
        cfgs = [self.trial_config(c, i) for i, c in enumerate(self.condition_ids)]
        est = any(c.workload == "estimator" for c in cfgs)
        m = 10.0 + (5.0 if ss.eye_setup == "yes" or (ss.eye_setup == "auto" and est) else 0.0)
        m += float(ss.ssq.before) + float(ss.ssq.after)
        speed = {"low": 12.5, "high": 22.5}

        def drive_min(c: TrialConfig) -> float:
            length = load_track(c.track, c.obstacles, c.obstacle_count).length_m
            return min(c.max_time_s, length / speed.get(c.speed, 15.0) + 10.0) / 60.0

        for i, tt in enumerate(self.training):
            if tt.kind == "surveillance-only":
                m += tt.max_time_s / 60.0 + 0.5
            else:
                m += drive_min(self.training_config(tt, i)) + 0.5
        per = {"nasa_tlx": 3.0 if self.tlx_pairwise else 1.5, "jian_trust": 1.5}
        surveys = sum(per.get(s, 0.5) for s in self.surveys)
        surveys += 2 * sum(per.get(s, 0.5) for s in self.surveys_per_half)
        for c in cfgs:
            m += drive_min(c) + 0.5 + surveys
        if ss.break_every:
            m += 3.0 * ((len(cfgs) - 1) // ss.break_every)
        return 1.1 * m

    # -- counterbalancing ---------------------------------------------------------------------

    def square(self) -> list[list[int]]:
        n = self.latin_square.size
        return williams_square(n) if self.latin_square.balance == "williams" else cyclic_square(n)

    def order(self, k: int) -> list[str]:
        """Condition ids in order for participant k (0-based): row k mod rows."""
        sq = self.square()
        ids = self.condition_ids
        return [ids[i] for i in sq[k % len(sq)]]

    def schedule(self, participants: int) -> dict[str, list[str]]:
        return {participant_label(k, participants): self.order(k) for k in range(participants)}

    def design(self) -> dict[str, Any]:
        """What the analysis needs (DIR/study.json): factors and levels, scheme factors."""
        return {
            "name": self.name,
            "title": self.title,
            "factors": {f.name: [lv.id for lv in f.levels] for f in self.factors},
            "scheme_factors": [f.name for f in self.factors if f.scheme],
            "conditions": self.condition_ids,
            "latin_square": self.latin_square.model_dump(),
            "surveys": list(self.surveys),
        }


def participant_label(k: int, n: int | None = None) -> str:
    """Pseudonymous label of participant k (0-based): sub-01, sub-02, ... (width >= 2)."""
    width = max(2, len(str(n if n is not None else k + 1)))
    return f"sub-{k + 1:0{width}d}"


def cyclic_square(n: int) -> list[list[int]]:
    """Row r: r, r+1, ..., (mod n)."""
    return [[(r + j) % n for j in range(n)] for r in range(n)]


def williams_square(n: int) -> list[list[int]]:
    """Williams design: first row 0, 1, n-1, 2, n-2, ...; row r adds r (mod n). For even n every
    ordered pair is adjacent exactly once; for odd n the mirrored rows are appended (2n rows),
    which balances first-order carry-over across the two squares (Williams 1949)."""
    if n < 1:
        raise ValueError("square size must be >= 1")
    first = [0]
    lo, hi = 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(v + r) % n for v in first] for r in range(n)]
    if n % 2 == 1 and n > 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


# -- loading --------------------------------------------------------------------------------------


class StudyError(ValueError):
    """A study file that cannot be used, with a message saying why."""


def list_studies(directory: Path = STUDIES_DIR) -> list[str]:
    return sorted(p.stem for p in directory.glob("*.yaml"))


def load_study(name_or_path: str | Path, directory: Path = STUDIES_DIR) -> Study:
    """A preset by name (studies/NAME.yaml) or a custom study file by path."""
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml") or not p.exists():
        cand = directory / f"{name_or_path}.yaml"
        if not cand.exists():
            raise StudyError(
                f"no study {str(name_or_path)!r}: presets are {', '.join(list_studies(directory))}"
                " (or give the path of a .yaml file)"
            )
        p = cand
    try:
        raw = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise StudyError(f"{p}: not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise StudyError(f"{p}: top level must be a mapping")
    try:
        return Study.model_validate(raw)
    except ValidationError as exc:
        msgs = []
        for e in exc.errors(include_url=False):
            loc = ".".join(str(x) for x in e["loc"]) or "(file)"
            msgs.append(f"  {loc}: {e['msg']}")
        raise StudyError(f"{p}: invalid study:\n" + "\n".join(msgs)) from None


# -- command line ---------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc study", description="study presets and schedules")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the study presets")
    p = sub.add_parser("schedule", help="condition order per participant")
    p.add_argument("name", help="preset name or path of a study .yaml")
    p.add_argument("--participants", type=int, default=None, help="default: the study's number")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("show", help="conditions and their trial settings")
    p.add_argument("name")
    a = ap.parse_args(argv)
    try:
        if a.cmd == "list":
            for name in list_studies():
                st = load_study(name)
                print(
                    f"{name:8s} {st.participants:3d} participants  "
                    f"{len(st.condition_ids):2d} conditions"
                    f"  {st.title}"
                )
            return 0
        st = load_study(a.name)
        if a.cmd == "schedule":
            n = a.participants or st.participants
            if n < 1:
                print("masc study: --participants must be >= 1", file=sys.stderr)
                return 2
            sched = st.schedule(n)
            if a.json:
                print(json.dumps(sched, indent=2))
            else:
                for who, order in sched.items():
                    print(f"{who}: {' '.join(order)}")
            return 0
        defaults = TrialConfig().model_dump()
        for c in st.condition_ids:
            cfg = st.trial_config(c, 0)
            diff = {k: v for k, v in cfg.model_dump().items() if k in SETTABLE and v != defaults[k]}
            print(f"{c:28s} {json.dumps(diff, sort_keys=True)}")
        return 0
    except StudyError as exc:
        print(f"masc study: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
