"""The dashboard (web/public, docs/dashboard.md) at `/`, same origin as the API: its page and
assets need no token (they hold none); everything they fetch does. A JSON client asking for `/`
gets the index of the API's resources."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import Depends, FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.security import HTTPAuthorizationCredentials
from fastapi.staticfiles import StaticFiles

from services.settings import Settings

from .guards import bearer, require_token
from .problems import responses

ROOT = Path(__file__).resolve().parents[2]
INDEX = {"dashboard": "/", "missions": "/missions", "sweeps": "/sweeps", "events": "/events",
         "presets": "/presets", "robots": "/robots", "recordings": "/recordings", "health": "/health",
         "system": "/system", "metrics": "/metrics", "openapi": "/openapi.json", "docs": "/docs"}
# What the page needs beside itself: the libraries `make up` / `make test` copy from npm.
VENDORED = ("vendor/lit-html/lit-html.js", "vendor/uplot/uPlot.iife.min.js", "vendor/js-yaml/js-yaml.mjs")

NOT_INSTALLED = """<!doctype html><html lang="en"><meta charset="utf-8"><title>Flyalong</title>
<body style="font-family: sans-serif; max-width: 40em; margin: 3em auto">
<h1>Flyalong dashboard: not installed</h1>
<p>The dashboard's JavaScript libraries are missing from <code>{folder}</code>. <code>make up</code>
installs them (from web/package-lock.json, with npm), or by hand:
<code>cd web &amp;&amp; npm ci &amp;&amp; node vendor.mjs</code>.</p>
<p>The API itself works: <a href="/docs">/docs</a>.</p></body></html>"""


def web_dir() -> Path:
    """FLYALONG_WEB (an installed package has no web/ beside it), else the checkout's web/public."""
    return Settings.from_env().WEB or ROOT / "web" / "public"


def installed(folder: Path) -> bool:
    return (folder / "index.html").is_file() and all((folder / f).is_file() for f in VENDORED)


def install(app: FastAPI) -> None:
    folder = web_dir()
    if folder.is_dir():
        app.mount("/ui", StaticFiles(directory=folder, check_dir=False), name="dashboard")

    @app.get("/", tags=["system"], summary="The dashboard (HTML), or where things are (JSON)",
             description="A browser (Accept: text/html) gets the dashboard; a JSON client the "
                         "index of the API's resources (it needs the token like the rest).",
             responses={200: {"content": {"text/html": {"schema": {"type": "string"}},
                                          "application/json": {"schema": {
                                              "type": "object",
                                              "additionalProperties": {"type": "string"}}}},
                              "description": "The dashboard or the index"}, **responses(401)},
             response_class=JSONResponse)
    def index(request: Request,
              credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]):
        if "text/html" not in request.headers.get("accept", ""):
            require_token(request, credentials)
            return JSONResponse(INDEX)
        if not installed(folder):
            return HTMLResponse(NOT_INSTALLED.format(folder=folder), status_code=503)
        # The page changes with the checkout: never a stale copy after an update.
        return FileResponse(folder / "index.html", media_type="text/html",
                            headers={"Cache-Control": "no-cache"})
