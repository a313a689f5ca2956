"""What stands between a request and the work: the bearer token and the body size limit."""

from __future__ import annotations

import hmac

from fastapi import Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .problems import BodyTooLarge, Problem, ProblemError, problem_response

bearer = HTTPBearer(auto_error=False, description="FLYALONG_API_TOKEN, when the API has one")


# The dashboard keeps the token in this cookie: an EventSource cannot send a header. The
# cookie is SameSite=Strict (set by the page), so another site's page cannot use it.
TOKEN_COOKIE = "flyalong_token"


def require_token(request: Request, credentials: HTTPAuthorizationCredentials | None) -> None:
    token = request.app.state.ctx.config.token
    if token is None:
        return
    cookie = request.cookies.get(TOKEN_COOKIE)
    given = credentials.credentials if credentials is not None else (cookie or "")
    if not hmac.compare_digest(given.encode(), token.encode()):
        raise ProblemError(401, "unauthorized",
                           "this API needs `Authorization: Bearer <token>` (FLYALONG_API_TOKEN)"
                           if credentials is None and cookie is None else "wrong token",
                           headers={"WWW-Authenticate": 'Bearer realm="flyalong"'})


class BodyLimit:
    """Refuse bodies over `limit` bytes: by Content-Length before reading, and by counting
    while reading (chunked bodies say no length)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = False
                if too_big:
                    await self._refuse(scope, receive, send)
                    return
        seen = 0

        async def counting() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise BodyTooLarge(self.limit)
            return message

        await self.app(scope, counting, send)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = problem_response(Request(scope), 413, "body-too-large", "Content Too Large",
                                    f"a request body may have at most {self.limit} bytes "
                                    "(FLYALONG_API_MAX_BODY)")
        await response(scope, receive, send)


__all__ = ["BodyLimit", "Problem", "bearer", "require_token"]
