"""Errors as RFC 9457 problem details (`application/problem+json`), for every response that
is not a success: the API's own, FastAPI's validation errors, unknown routes, crashes.

`type` is a relative URI (`/problems/<name>`, described in docs/api.md); a validation problem
lists every bad field in `errors`, worded as the CLI words it (`trajectory[1].circle.radius:
Input should be greater than 0`).
"""

from __future__ import annotations

import logging
from http import HTTPStatus

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

from .store import UNAVAILABLE
from .submission import FieldError, SubmissionError

MEDIA_TYPE = "application/problem+json"
DATABASE_RETRY_AFTER = 5  # s
log = logging.getLogger("flyalong.api")


class FieldProblem(BaseModel):
    field: str  # the path, e.g. trajectory[1].circle.radius (query and header names as they are)
    message: str


class Problem(BaseModel):
    type: str = "about:blank"
    title: str
    status: int
    detail: str = ""
    instance: str | None = None
    errors: list[FieldProblem] | None = None


class BodyTooLarge(Exception):
    def __init__(self, limit: int) -> None:
        super().__init__(limit)
        self.limit = limit


class ProblemError(Exception):
    def __init__(self, status: int, name: str, detail: str = "", *, title: str | None = None,
                 errors: list[FieldError] | None = None, headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status = status
        self.name = name
        self.title = title or HTTPStatus(status).phrase
        self.detail = detail
        self.errors = errors
        self.headers = headers or {}


def problem_response(request: Request, status: int, name: str, title: str, detail: str = "",
                     errors: list[FieldError] | None = None,
                     headers: dict[str, str] | None = None) -> JSONResponse:
    body = Problem(type=f"/problems/{name}" if name != "about:blank" else name, title=title,
                   status=status, detail=detail, instance=request.url.path,
                   errors=[FieldProblem(field=e.field, message=e.message) for e in errors]
                   if errors is not None else None)
    return JSONResponse(body.model_dump(exclude_none=True), status_code=status, media_type=MEDIA_TYPE,
                        headers=headers)


def from_submission(err: SubmissionError) -> ProblemError:
    if err.kind == "media-type":
        return ProblemError(415, "unsupported-media-type", err.detail)
    if err.kind == "too-large":
        return ProblemError(422, "mission-too-large", err.detail, title="Mission too large",
                            errors=err.errors)
    if err.kind == "malformed":
        return ProblemError(400, "malformed-body", err.detail, title="Malformed body",
                            errors=err.errors or None)
    return ProblemError(422, "validation", err.detail, title="Invalid mission", errors=err.errors)


def _field(loc: tuple) -> str:
    """FastAPI's error location, without where it was (query, header...), as the CLI writes paths."""
    parts = list(loc)
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out or "(top level)"


def install(app: FastAPI) -> None:
    @app.exception_handler(ProblemError)
    async def _problem(request: Request, exc: ProblemError) -> JSONResponse:
        return problem_response(request, exc.status, exc.name, exc.title, exc.detail, exc.errors,
                                exc.headers)

    @app.exception_handler(BodyTooLarge)
    async def _too_large(request: Request, exc: BodyTooLarge) -> JSONResponse:
        return problem_response(request, 413, "body-too-large", "Content Too Large",
                                f"a request body may have at most {exc.limit} bytes "
                                "(FLYALONG_API_MAX_BODY)")

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [FieldError(_field(tuple(e.get("loc", ()))),
                             str(e.get("msg", "")).removeprefix("Value error, "))
                  for e in exc.errors()]
        return problem_response(request, 422, "validation", "Invalid request",
                                "; ".join(f"{e.field}: {e.message}" for e in errors), errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        name = {404: "not-found", 405: "method-not-allowed"}.get(exc.status_code, "about:blank")
        title = HTTPStatus(exc.status_code).phrase
        detail = exc.detail if isinstance(exc.detail, str) and exc.detail != title else ""
        return problem_response(request, exc.status_code, name, title, detail,
                                headers=dict(exc.headers or {}))

    async def _database(request: Request, exc: Exception) -> JSONResponse:
        log.warning("%s %s: the database is unavailable: %s", request.method, request.url.path,
                    str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        return problem_response(request, 503, "database-unavailable", "Service Unavailable",
                                "the API's database does not answer (down, unreachable or "
                                "full): nothing was stored; try again",
                                headers={"Retry-After": str(DATABASE_RETRY_AFTER)})

    for kind in UNAVAILABLE:
        app.add_exception_handler(kind, _database)

    @app.exception_handler(Exception)
    async def _crash(request: Request, exc: Exception) -> JSONResponse:
        log.exception("%s %s crashed", request.method, request.url.path)
        return problem_response(request, 500, "internal", "Internal Server Error",
                                f"the API failed on this request ({type(exc).__name__}); "
                                "its log says more")


def responses(*codes: int) -> dict:
    """OpenAPI declarations of the problem responses an operation can give."""
    return {c: {"model": Problem, "description": HTTPStatus(c).phrase,
                "content": {MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}}
            for c in codes}
