"""One-time pairing codes: how the participant's tablet gets its session token without the token
ever being in a URL.

The experimenter's dashboard asks for a code for a session (`POST /api/sessions/{id}/pairing`)
and shows it with a link and a QR code of `/survey#pair=CODE`: the code travels in the URL's
fragment, which a browser never sends to the server (so no access log prints it), and can also
be typed on the survey page. The survey page trades it once for the session's participant token
(`POST /api/participant/pair`) and keeps the token in the tab's sessionStorage. A code works
once and for `TTL_S`; they live in memory only (a restarted service asks for a new one).
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time

#: letters and digits that cannot be mistaken for each other when typed (no 0/O, 1/I/L)
ALPHABET = "23456789ABCDEFGHJKMNPQRSTUVWXYZ"
CODE_CHARS = 8
TTL_S = 600.0
#: codes outstanding at most (the oldest go first)
MAX_CODES = 64


def normalise(code: str) -> str:
    """What the participant typed, as a code: upper case, without spaces and dashes."""
    return "".join(c for c in code.upper() if c not in " -")


class Pairing:
    def __init__(self) -> None:
        self._codes: dict[str, tuple[int, float]] = {}
        self._lock = threading.Lock()

    def issue(self, sid: int, now: float | None = None) -> tuple[str, float]:
        """A new code for session `sid` (the session's earlier codes stop working)."""
        t = time.monotonic() if now is None else now
        code = "".join(secrets.choice(ALPHABET) for _ in range(CODE_CHARS))
        with self._lock:
            self._expire(t)
            self._codes = {c: v for c, v in self._codes.items() if v[0] != sid}
            while len(self._codes) >= MAX_CODES:
                self._codes.pop(next(iter(self._codes)))
            self._codes[code] = (sid, t + TTL_S)
        return code, TTL_S

    def redeem(self, code: str, now: float | None = None) -> int | None:
        """The session of `code` (which then stops working), or None."""
        t = time.monotonic() if now is None else now
        want = normalise(code)
        with self._lock:
            self._expire(t)
            for c, (sid, _exp) in list(self._codes.items()):
                if hmac.compare_digest(c, want):
                    del self._codes[c]
                    return sid
        return None

    def _expire(self, now: float) -> None:
        self._codes = {c: v for c, v in self._codes.items() if v[1] > now}

    @staticmethod
    def pretty(code: str) -> str:
        """ABCD-EFGH: easier to read out and type."""
        return f"{code[:4]}-{code[4:]}"
