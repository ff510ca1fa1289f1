"""The two web pages the service serves: the experimenter's dashboard (/dashboard) and the
participant's survey page (/survey), their scripts (/ui/static/...) and the browser modules they
use, installed from the pages' package-lock.json by `make setup` (/ui/vendor/...: nothing is
fetched from a CDN; a lab network is often offline). docs/dashboard.md describes both pages."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

WEB = Path(__file__).resolve().parents[1] / "web"
STATIC = WEB / "static"
NODE_MODULES = WEB / "node_modules"
#: browser modules served to the pages: URL name -> folder in node_modules
VENDOR = {"qrcode": NODE_MODULES / "qrcode-generator" / "dist"}

router = APIRouter(include_in_schema=False)
#: pages are never cached: a page from before an update must not talk to a newer service
NO_STORE = {"Cache-Control": "no-store"}


def mount(app) -> None:  # type: ignore[no-untyped-def]
    """The static folders (the vendor ones only where `make setup` installed them: the pages
    work without a QR code)."""
    app.mount("/ui/static", StaticFiles(directory=STATIC), name="ui-static")
    for name, folder in VENDOR.items():
        if folder.is_dir():
            app.mount(f"/ui/vendor/{name}", StaticFiles(directory=folder), name=f"ui-{name}")


@router.get("/")
def root() -> RedirectResponse:
    return RedirectResponse("/dashboard")


@router.get("/dashboard")
def dashboard() -> FileResponse:
    return FileResponse(STATIC / "dashboard.html", headers=NO_STORE)


@router.get("/survey")
def survey() -> FileResponse:
    return FileResponse(STATIC / "survey.html", headers=NO_STORE)
