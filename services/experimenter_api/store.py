"""Persistence of the experimenter service: SQLite in WAL mode with ``synchronous=FULL`` (a
committed transaction survives a power cut), schema migrations, and a separate identity store.

What is kept: custom studies, participants (pseudonymous ``sub-XX`` codes only), sessions, each
session's engine journal (the source of truth: a session is the replay of its journal, so a
service killed at any moment resumes exactly where it was), attempts with their flags and
metrics, survey submissions (an idempotency key makes a second submission of the same answer a
no-op), participant tokens, and an event log of experimenter actions.

The identity store (names, e-mail addresses, if a lab enters them at all) is another file,
``identity.sqlite``, read by nothing else and never exported.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Ordered migrations: the store's schema version is the number applied.
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE studies (
        name TEXT PRIMARY KEY,
        source TEXT NOT NULL,          -- the study as JSON (validated by masc.lab.studies)
        created_at REAL NOT NULL
    );
    CREATE TABLE participants (
        code TEXT PRIMARY KEY,         -- sub-XX: pseudonymous
        created_at REAL NOT NULL,
        notes TEXT NOT NULL DEFAULT ''
    );
    CREATE TABLE sessions (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        participant TEXT NOT NULL REFERENCES participants(code),
        study TEXT NOT NULL,
        seed INTEGER NOT NULL,
        kind TEXT NOT NULL,            -- human | simulated
        executor TEXT NOT NULL,        -- realtime | inprocess
        options TEXT NOT NULL,         -- JSON: training, overrides, start policy
        token TEXT NOT NULL UNIQUE,    -- the participant UI's token for this session
        created_at REAL NOT NULL,
        ended TEXT
    );
    CREATE TABLE journal (
        session INTEGER NOT NULL REFERENCES sessions(id),
        seq INTEGER NOT NULL,
        event TEXT NOT NULL,
        at REAL NOT NULL,
        PRIMARY KEY (session, seq)
    );
    CREATE TABLE submissions (
        session INTEGER NOT NULL REFERENCES sessions(id),
        key TEXT NOT NULL,             -- idempotency key
        step TEXT NOT NULL,
        at REAL NOT NULL,
        PRIMARY KEY (session, key)
    );
    CREATE TABLE events (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        session INTEGER,
        actor TEXT NOT NULL,
        action TEXT NOT NULL,
        detail TEXT NOT NULL,
        at REAL NOT NULL
    );
    """,
)


def _statements(sql: str) -> list[str]:
    """The statements of a migration (no ';' inside them), comments dropped."""
    lines = [ln.split("--", 1)[0] for ln in sql.splitlines()]
    return [s.strip() for s in "\n".join(lines).split(";") if s.strip()]


class StoreError(ValueError):
    """A request the store refuses (a duplicate item), with a message."""


class Missing(StoreError, LookupError):
    """An unknown item."""


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False, timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=FULL")
    con.execute("PRAGMA foreign_keys=ON")
    con.row_factory = sqlite3.Row
    return con


#: Fault injection for the crash tests: SIGKILL this process right after its N-th journal commit.
KILL_AFTER_ENV = "MASC_FAULT_KILL_AFTER_COMMIT"


class Store:
    def __init__(self, data: Path) -> None:
        self.commits = 0
        kill = os.environ.get(KILL_AFTER_ENV, "")
        self._kill_after = int(kill) if kill.isdigit() else None
        self.data = Path(data)
        self.data.mkdir(parents=True, exist_ok=True)
        self.path = self.data / "masc.sqlite"
        self._lock = threading.RLock()
        self.con = _connect(self.path)
        self.migrate()

    # -- plumbing ---------------------------------------------------------------------------------

    @contextmanager
    def tx(self) -> Iterator[sqlite3.Connection]:
        """One transaction (committed at the end of the block, rolled back on error)."""
        with self._lock:
            self.con.execute("BEGIN IMMEDIATE")
            try:
                yield self.con
            except BaseException:
                self.con.execute("ROLLBACK")
                raise
            self.con.execute("COMMIT")

    def version(self) -> int:
        return int(self.con.execute("PRAGMA user_version").fetchone()[0])

    def migrate(self) -> None:
        with self._lock:
            v = self.version()
            for i, sql in enumerate(MIGRATIONS[v:], start=v + 1):
                self.con.execute("BEGIN IMMEDIATE")
                try:
                    for stmt in _statements(sql):
                        self.con.execute(stmt)
                    self.con.execute(f"PRAGMA user_version={i}")
                except BaseException:
                    self.con.execute("ROLLBACK")
                    raise
                self.con.execute("COMMIT")

    def close(self) -> None:
        with self._lock:
            self.con.close()

    # -- studies ----------------------------------------------------------------------------------

    def add_study(self, name: str, source: dict[str, Any]) -> None:
        with self.tx() as c:
            if c.execute("SELECT 1 FROM studies WHERE name=?", (name,)).fetchone():
                raise StoreError(f"a study named {name!r} exists already")
            c.execute(
                "INSERT INTO studies VALUES (?, ?, ?)", (name, json.dumps(source), time.time())
            )

    def studies(self) -> dict[str, dict[str, Any]]:
        rows = self.con.execute("SELECT name, source FROM studies ORDER BY name").fetchall()
        return {r["name"]: json.loads(r["source"]) for r in rows}

    # -- participants -----------------------------------------------------------------------------

    def add_participant(self, code: str) -> None:
        with self.tx() as c:
            if c.execute("SELECT 1 FROM participants WHERE code=?", (code,)).fetchone():
                raise StoreError(f"participant {code} exists already")
            c.execute(
                "INSERT INTO participants (code, created_at) VALUES (?, ?)", (code, time.time())
            )

    def participants(self) -> list[str]:
        return [r[0] for r in self.con.execute("SELECT code FROM participants ORDER BY code")]

    def has_participant(self, code: str) -> bool:
        return bool(self.con.execute("SELECT 1 FROM participants WHERE code=?", (code,)).fetchone())

    # -- sessions ---------------------------------------------------------------------------------

    def add_session(
        self,
        participant: str,
        study: str,
        seed: int,
        kind: str,
        executor: str,
        options: dict[str, Any],
    ) -> tuple[int, str]:
        token = secrets.token_urlsafe(24)
        with self.tx() as c:
            cur = c.execute(
                "INSERT INTO sessions (participant, study, seed, kind, executor, options, token,"
                " created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (participant, study, seed, kind, executor, json.dumps(options), token, time.time()),
            )
            sid = int(cur.lastrowid or 0)
        return sid, token

    def session(self, sid: int) -> dict[str, Any]:
        r = self.con.execute("SELECT * FROM sessions WHERE id=?", (sid,)).fetchone()
        if r is None:
            raise Missing(f"no session {sid}")
        d = dict(r)
        d["options"] = json.loads(d["options"])
        return d

    def sessions(self) -> list[dict[str, Any]]:
        out = []
        for r in self.con.execute("SELECT * FROM sessions ORDER BY id"):
            d = dict(r)
            d["options"] = json.loads(d["options"])
            out.append(d)
        return out

    def session_of_token(self, token: str) -> int | None:
        r = self.con.execute("SELECT id FROM sessions WHERE token=?", (token,)).fetchone()
        return int(r[0]) if r else None

    def set_ended(self, sid: int, reason: str) -> None:
        with self.tx() as c:
            c.execute("UPDATE sessions SET ended=? WHERE id=?", (reason, sid))

    # -- journal ----------------------------------------------------------------------------------

    def journal(self, sid: int) -> list[dict[str, Any]]:
        rows = self.con.execute(
            "SELECT event FROM journal WHERE session=? ORDER BY seq", (sid,)
        ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def append(
        self,
        sid: int,
        events: list[dict[str, Any]],
        submission: tuple[str, str] | None = None,
    ) -> None:
        """Append engine events (and record a survey submission's idempotency key) in one
        transaction: both are there after a crash, or neither."""
        if not events and submission is None:
            return
        with self.tx() as c:
            n = int(
                c.execute(
                    "SELECT COALESCE(MAX(seq), 0) FROM journal WHERE session=?", (sid,)
                ).fetchone()[0]
            )
            now = time.time()
            for i, ev in enumerate(events, start=n + 1):
                c.execute(
                    "INSERT INTO journal VALUES (?, ?, ?, ?)",
                    (sid, i, json.dumps(ev, sort_keys=True), now),
                )
            if submission is not None:
                key, step = submission
                c.execute("INSERT INTO submissions VALUES (?, ?, ?, ?)", (sid, key, step, now))
        self.commits += 1
        if self._kill_after is not None and self.commits >= self._kill_after:
            os.kill(os.getpid(), signal.SIGKILL)

    def submitted(self, sid: int, key: str) -> str | None:
        r = self.con.execute(
            "SELECT step FROM submissions WHERE session=? AND key=?", (sid, key)
        ).fetchone()
        return str(r[0]) if r else None

    # -- event log --------------------------------------------------------------------------------

    def log(self, actor: str, action: str, detail: dict[str, Any], sid: int | None = None) -> None:
        with self.tx() as c:
            c.execute(
                "INSERT INTO events (session, actor, action, detail, at) VALUES (?, ?, ?, ?, ?)",
                (sid, actor, action, json.dumps(detail, sort_keys=True), time.time()),
            )

    def events(self, sid: int | None = None) -> list[dict[str, Any]]:
        q = (
            "SELECT * FROM events"
            + (" WHERE session=?" if sid is not None else "")
            + " ORDER BY id"
        )
        rows = self.con.execute(q, (sid,) if sid is not None else ()).fetchall()
        return [{**dict(r), "detail": json.loads(r["detail"])} for r in rows]


class IdentityStore:
    """Names or contact details a lab chooses to keep, keyed by participant code, in a file of
    their own (mode 0600). Nothing reads it but the endpoint that writes it; exports, logs and the
    main store never see its content."""

    def __init__(self, data: Path) -> None:
        self.path = Path(data) / "identity.sqlite"
        new = not self.path.exists()
        self.con = _connect(self.path)
        if new:
            self.path.chmod(0o600)
        self.con.execute(
            "CREATE TABLE IF NOT EXISTS identity (code TEXT PRIMARY KEY, value TEXT NOT NULL)"
        )
        self._lock = threading.Lock()

    def put(self, code: str, value: dict[str, str]) -> None:
        with self._lock:
            self.con.execute(
                "INSERT OR REPLACE INTO identity VALUES (?, ?)", (code, json.dumps(value))
            )

    def close(self) -> None:
        self.con.close()
