"""ASGI middleware: the request-body policy (413 as problem JSON, before or while reading) and the
security headers a hospital network expects (no sniffing, no framing, no caching of patient data).

Body policy, decided from the headers before a byte of the body is read (by Content-Length, and by
counting the streamed bytes of a chunked body):
    a multipart upload from a caller with credentials (`Authorization: Bearer …` or the pages'
    session cookie)                                        → GAITLAB_MAX_UPLOAD_MB (200 MB)
    anything else (JSON bodies, forms, and every body from a caller without credentials)
                                                           → GAITLAB_MAX_JSON_KB (1024 kB)
FastAPI parses a JSON body before it runs the route's token check, so this limit is what bounds the
memory an unauthenticated caller can make the API spend; an upload's route checks the token before
it reads the body (a wrong token gets 401 without the body being read).
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from gaitlab.app.api.problems import PROBLEM_JSON, SLUGS, TITLES, TYPE_BASE

SESSION_COOKIE = b"gaitlab_session="  # gaitlab.app.web.session_cookie.COOKIE_NAME
BODY_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


def _problem_bytes(status: int, detail: str) -> bytes:
    return json.dumps(
        {"type": TYPE_BASE + SLUGS[status], "title": TITLES[status], "status": status, "detail": detail}
    ).encode()


def _has_credentials(headers: dict[bytes, bytes]) -> bool:
    authorization = headers.get(b"authorization", b"")
    return authorization[:7].lower() == b"bearer " or SESSION_COOKIE in headers.get(b"cookie", b"")


class BodyLimit:
    """Refuse request bodies over the policy's limit (above): at once from Content-Length, else
    while streaming, before the application parses anything."""

    def __init__(self, app: ASGIApp, *, upload_bytes: int, json_bytes: int) -> None:
        self.app, self.upload_bytes, self.json_bytes = app, upload_bytes, json_bytes

    def limit(self, headers: dict[bytes, bytes]) -> tuple[int, str]:
        multipart = headers.get(b"content-type", b"").lower().startswith(b"multipart/form-data")
        if multipart and _has_credentials(headers):
            return self.upload_bytes, "GAITLAB_MAX_UPLOAD_MB, for uploads"
        if multipart:
            return self.json_bytes, "GAITLAB_MAX_JSON_KB: send your token to upload larger files"
        return self.json_bytes, "GAITLAB_MAX_JSON_KB, for request bodies other than uploads"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") not in BODY_METHODS:
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or ())
        max_bytes, which = self.limit(headers)
        detail = f"the request body is larger than the limit of {max_bytes} bytes ({which})"
        length = headers.get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > max_bytes):
            return await send_problem(
                send,
                413 if length.isdigit() else 400,
                detail if length.isdigit() else "invalid Content-Length",
            )
        seen, started, refused = 0, False, False

        async def limited_receive() -> Message:
            # Past the limit: answer 413 here and tell the app the client went away (an exception
            # would be turned into a 400 by FastAPI's body parsing); what the app sends after
            # that is dropped.
            nonlocal seen, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > max_bytes:
                    refused = True
                    if not started:
                        await send_problem(send, 413, detail)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if refused:
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, limited_receive, guarded_send)


async def send_problem(send: Send, status: int, detail: str) -> None:
    """Answer with a problem JSON (and close the connection) from ASGI middleware, before the app."""
    body = _problem_bytes(status, detail)
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", PROBLEM_JSON.encode()),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-resource-policy", b"same-origin"),
]


class SecurityHeaders:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                names = {name.lower() for name, _ in headers}
                headers += [h for h in SECURITY_HEADERS if h[0] not in names]
                if b"cache-control" not in names:
                    headers.append((b"cache-control", b"no-store"))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, with_headers)
