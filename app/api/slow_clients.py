"""Time limits for slow clients, which uvicorn does not have itself (its keep-alive timeout only
runs between requests): a connection must finish sending a request's headers within
`header_timeout_s` of opening (or of its previous response), and each chunk of a body must
arrive within `body_timeout_s`, else the connection is closed (headers) or answered 408 (body).

    TimedH11Protocol, TimedHttpToolsProtocol  uvicorn's HTTP protocols with the header deadline
                                              (GAITLAB_HEADER_TIMEOUT_S, default 10 s)
    BodyTimeout(app, body_timeout_s)          ASGI wrapper: a body chunk later than this → 408
                                              (GAITLAB_BODY_TIMEOUT_S, default 30 s), answered
                                              here (the app is told the client went away: an
                                              exception in `receive` would be FastAPI's 400)
"""

from __future__ import annotations

import asyncio
import importlib.util
import os
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.h11_impl import H11Protocol

from gaitlab.app.api.middleware import send_problem
from gaitlab.pipeline.errors import GaitlabError

# httptools is optional (the `fast` extra): --http h11 needs nothing more
HAS_HTTPTOOLS = importlib.util.find_spec("httptools") is not None
HEADER_TIMEOUT_S = float(os.environ.get("GAITLAB_HEADER_TIMEOUT_S", "10"))
BODY_TIMEOUT_S = float(os.environ.get("GAITLAB_BODY_TIMEOUT_S", "30"))


class _HeaderDeadline(asyncio.Protocol):
    """Mixin for uvicorn's H11Protocol / HttpToolsProtocol (asyncio protocols both, with these
    attributes; each subclass calls `_request_started` and `_response_done` from its own hooks)."""

    loop: asyncio.AbstractEventLoop
    transport: asyncio.Transport
    header_timeout_s = HEADER_TIMEOUT_S
    _deadline: asyncio.TimerHandle | None = None

    def _arm(self) -> None:
        self._disarm()
        self._deadline = self.loop.call_later(self.header_timeout_s, self._too_slow)

    def _disarm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def _too_slow(self) -> None:
        cycle = getattr(self, "cycle", None)
        if cycle is not None and not cycle.response_complete:
            return  # a request is being served: not a header wait
        if not self.transport.is_closing():
            self.transport.close()

    def _request_started(self) -> None:
        cycle = getattr(self, "cycle", None)
        if cycle is not None and not cycle.response_complete:
            self._disarm()

    def _response_done(self) -> None:
        if not self.transport.is_closing():
            self._arm()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        self._arm()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)


class TimedH11Protocol(_HeaderDeadline, H11Protocol):
    """uvicorn's pure-Python HTTP/1.1 protocol with the header deadline."""

    def handle_events(self) -> None:
        super().handle_events()
        self._request_started()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._response_done()


if HAS_HTTPTOOLS:
    from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

    class TimedHttpToolsProtocol(_HeaderDeadline, HttpToolsProtocol):
        """uvicorn's httptools protocol (the C parser) with the header deadline."""

        def on_headers_complete(self) -> None:
            super().on_headers_complete()
            self._request_started()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            self._response_done()


def protocol_path(http: str) -> str:
    """The import path uvicorn takes for `--http` (h11 | httptools): an import string, because
    `--api-processes` > 1 hands the configuration to spawned processes."""
    if http == "httptools" and not HAS_HTTPTOOLS:
        raise GaitlabError("--http httptools: httptools is not installed (pip install 'gaitlab[fast]')")
    name = "TimedHttpToolsProtocol" if http == "httptools" else "TimedH11Protocol"
    return f"{__name__}:{name}"


class BodyTimeout:
    """Wrap an ASGI app: a request body chunk that takes longer than `body_timeout_s` → 408."""

    def __init__(self, app: ASGIApp, body_timeout_s: float) -> None:
        self.app, self.body_timeout_s = app, body_timeout_s

    def __getattr__(self, name: str) -> Any:  # app.state etc. stay reachable
        return getattr(self.app, name)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        body_done, timed_out, started = False, False, False

        async def timed_receive() -> Message:
            nonlocal body_done, timed_out
            if timed_out:
                return {"type": "http.disconnect"}
            if body_done:  # e.g. waiting for a disconnect while streaming the answer
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), self.body_timeout_s)
            except TimeoutError:
                timed_out = True
                if not started:
                    detail = (
                        f"the request body stalled for more than {self.body_timeout_s:g} s; send it again"
                    )
                    await send_problem(send, 408, detail)
                return {"type": "http.disconnect"}
            body_done = message["type"] != "http.request" or not message.get("more_body", False)
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if timed_out:
                return  # the 408 has been sent
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, timed_receive, guarded_send)
