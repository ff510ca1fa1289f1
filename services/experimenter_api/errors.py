"""Errors of the API as clear 4xx answers, never a 5xx for bad input."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from masc.lab.session import InvalidAnswer, SessionError
from masc.lab.studies import StudyError

from .store import Missing, StoreError


class Invalid(ValueError):
    """Input that cannot be used (422)."""


class NotFound(LookupError):
    """An unknown item (404)."""


def install(app: FastAPI) -> None:
    def answer(status: int):  # type: ignore[no-untyped-def]
        async def handler(request: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=status)

        return handler

    app.add_exception_handler(Invalid, answer(422))
    app.add_exception_handler(InvalidAnswer, answer(422))
    app.add_exception_handler(NotFound, answer(404))
    app.add_exception_handler(StudyError, answer(404))
    app.add_exception_handler(Missing, answer(404))
    app.add_exception_handler(StoreError, answer(409))
    app.add_exception_handler(SessionError, answer(409))
