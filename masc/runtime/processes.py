"""Process table entries and deployment profiles: what the launcher reads to start processes.

The runtime knows no service by name. The application layer declares one table of
:class:`ProcessEntry` (``masc.lab.processes.PROCESSES``: a name, a module string, when it runs and
which host roles run it); a profile (``deploy/profiles/*.yaml``) places roles on hosts, sets the
router and the restart policy, and may give a process extra flags. Everything that starts or
lists processes (the launcher, ``masc up``, the trial runners, the in-process runner) reads the
same table, so a new process is one line there and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

from masc.runtime.config import REPO_ROOT
from schemas import TrialConfig

PROFILES_DIR = REPO_ROOT / "deploy" / "profiles"
#: Host roles of a lab (docs/architecture.md): the simulation host, the eye-tracker host and the
#: experimenter's machine. A single machine takes every role.
Role = Literal["sim", "eye", "experimenter"]
ROLES: tuple[Role, ...] = ("sim", "eye", "experimenter")


def always(cfg: TrialConfig) -> bool:
    return True


@dataclass(frozen=True)
class ProcessEntry:
    """One process of the table.

    ``kind="core"``: ``module`` defines ``build(cfg, argv) -> Core``; the process is
    ``python -m masc.runtime.service MODULE ...`` (the generic shell) and the in-process runner
    builds the same core. ``kind="program"``: ``module`` is run as ``python -m MODULE
    --trial-config FILE <bus flags>`` (a page server, a recorder, a bridge)."""

    name: str
    module: str
    kind: Literal["core", "program"] = "core"
    #: the bus identity (header.source, liveliness token) when it differs from the name: two
    #: processes may stand for one identity in different trials (scripted driver, participant)
    identity: str | None = None
    #: whether the process takes part in a trial of this configuration
    run_if: Callable[[TrialConfig], bool] = always
    roles: tuple[Role, ...] = ("sim",)
    #: not in lockstep runs (where the clock process records the trial itself)
    realtime_only: bool = False
    #: a program the runner waits for like a core: an attempt starts only once it reports
    #: ready for it (the recorder: no attempt runs unrecorded)
    awaited: bool = False
    doc: str = ""

    @property
    def bus_name(self) -> str:
        return self.identity or self.name


def active(table: Iterable[ProcessEntry], cfg: TrialConfig) -> list[ProcessEntry]:
    """The entries that take part in a trial of `cfg`, in table order."""
    return [e for e in table if e.run_if(cfg)]


class _P(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RouterSpec(_P):
    listen: list[str]
    #: the host whose launcher starts the router (the others connect to it)
    host: str = "local"
    #: the endpoints the other hosts' processes connect to (default: `listen`); `masc up
    #: --connect` overrides them on a host
    connect: list[str] = Field(default_factory=list)


class HostSpec(_P):
    roles: list[Role] = Field(min_length=1)


class RestartPolicy(_P):
    policy: Literal["never", "on-failure"] = "on-failure"
    max_restarts: int = Field(default=3, ge=0)


class ProcessOverride(_P):
    """A profile's settings for one process of the table."""

    args: list[str] = Field(default_factory=list)  # extra flags, e.g. --wheel-backend hardware
    restart: Literal["never", "on-failure"] | None = None
    max_restarts: int | None = Field(default=None, ge=0)
    enabled: bool = True


class Profile(_P):
    name: str
    description: str = ""
    router: RouterSpec | None = None
    hosts: dict[str, HostSpec] = Field(default_factory=lambda: {"local": HostSpec(roles=["sim"])})
    restart: RestartPolicy = RestartPolicy()
    processes: dict[str, ProcessOverride] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _ok(self) -> Profile:
        if self.router is not None and self.router.host not in self.hosts:
            raise ValueError(f"router host {self.router.host!r} is not one of {list(self.hosts)}")
        return self

    def roles_of(self, host: str | None) -> set[str]:
        """Roles of one host, or of every host (None: one machine runs the whole profile)."""
        if host is None:
            return {r for h in self.hosts.values() for r in h.roles}
        if host not in self.hosts:
            raise KeyError(f"profile {self.name!r} has no host {host!r}; hosts: {list(self.hosts)}")
        return set(self.hosts[host].roles)

    def override(self, name: str) -> ProcessOverride:
        return self.processes.get(name, ProcessOverride())

    def check_names(self, table: Sequence[ProcessEntry]) -> None:
        known = {e.name for e in table}
        bad = sorted(set(self.processes) - known)
        if bad:
            raise ValueError(
                f"profile {self.name!r}: no process {bad} in the table; known: {sorted(known)}"
            )

    def select(
        self, table: Sequence[ProcessEntry], cfg: TrialConfig | None, host: str | None = None
    ) -> list[ProcessEntry]:
        """The table's processes this host runs: for a trial of `cfg`, or (None) every process
        its roles may need, long-lived for a whole session."""
        self.check_names(table)
        roles = self.roles_of(host)
        entries = active(table, cfg) if cfg is not None else list(table)
        return [e for e in entries if set(e.roles) & roles and self.override(e.name).enabled]


def load_profile(name_or_path: str | Path) -> Profile:
    p = Path(name_or_path)
    if not p.exists():
        p = PROFILES_DIR / f"{name_or_path}.yaml"
    if not p.exists():
        known = sorted(x.stem for x in PROFILES_DIR.glob("*.yaml"))
        raise FileNotFoundError(f"no profile {str(name_or_path)!r}; known: {known}")
    return Profile.model_validate(yaml.safe_load(p.read_text()))
