"""The page's HTTP server: Starlette on uvicorn, in a thread of its own beside the run.

Why this stack: Starlette is a small, maintained ASGI toolkit whose streaming responses carry
server-sent events without an extra package, and uvicorn is its reference server; both are
pure Python wheels on every platform gaitlab supports. The page needs one-way pushes (new
trials, the operator's state) and a few POSTs (the buttons), which is exactly SSE plus fetch:
no WebSocket protocol to keep alive through a phone's sleep, and EventSource reconnects by itself.

Access: on a loopback address the page is open to this machine only (and a request whose Host
is not a loopback name is refused, so a web page elsewhere cannot reach it by DNS rebinding).
On any other address every request needs the token printed in the URL (``?token=...``, kept by
the page as a same-site cookie for its own scripts); without
it the answer is 403 and nothing changes. Every action also needs the page's CSRF token in a
header, which a cross-site form cannot send, and an ``Origin`` (when the browser sends one) of
the page's own host. A failing request is logged; nothing the server does reaches the run.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import logging
import secrets
import socket
import threading
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, PlainTextResponse, Response, StreamingResponse
from starlette.routing import Route
from starlette.types import ASGIApp, Receive, Scope, Send

from gaitlab.operator import Operator
from gaitlab.web.state import JobState

LOG = logging.getLogger("gaitlab")
STATIC = Path(__file__).parent / "static"
#: the files the page loads (nothing else under static/ is served)
ASSETS = {"app.js": "text/javascript", "app.css": "text/css", "uPlot.iife.min.js": "text/javascript",
          "uPlot.min.css": "text/css"}
#: how often an open event stream looks for a change (s), and sends a keep-alive when nothing changed
STREAM_POLL_S, KEEPALIVE_S = 0.1, 15.0
#: how soon a page reconnects after its event stream broke (s)
RECONNECT_S = 0.5
TOKEN_COOKIE = "gaitlab_token"
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}
#: the page's buttons as console lines (``gaitlab.operator.Console``); the text follows ``i`` and ``n``
ACTIONS = {"ready": "", "invalid": "i", "pause": "p", "resume": "r", "quit": "q", "note": "n"}


def is_loopback(host: str) -> bool:
    """Whether ``host`` is an address only this machine reaches."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Page:
    """The jobs this process shows, who may see them, and the operators the buttons act through."""

    def __init__(self, host: str, port: int, refresh: Callable[[], None] | None = None):
        self.host, self.port = host, port
        self.token = "" if is_loopback(host) else secrets.token_urlsafe(16)
        self.csrf = secrets.token_urlsafe(16)
        self.jobs: dict[str, JobState] = {}
        self.operators: dict[str, Operator] = {}
        self.refresh = refresh          # ``gaitlab serve``: read the records again before answering
        self.current = ""               # the job a page shows first: the latest one
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self._sent: dict[int, tuple[int, ...]] = {}  # open event stream -> the versions it last sent
        self._stream_closed = -1e9                   # when an event stream last closed (time.monotonic())

    # ------------------------------------------------------------------ jobs

    def add_job(self, job: JobState, operator: Operator | None = None) -> None:
        self.jobs[job.label] = job
        self.current = job.label
        if operator is not None:
            self.operators[job.label] = operator

    def versions(self) -> tuple[int, ...]:
        return tuple(job.version for job in list(self.jobs.values()))

    def state(self, label: str | None) -> dict[str, Any]:
        """What the page draws: the chosen job (the latest by default) and the sweep's grid."""
        if self.refresh is not None:
            self.refresh()
        jobs = list(self.jobs.values())
        job = self.jobs.get(label or self.current) or (jobs[-1] if jobs else None)
        return {"jobs": [j.label for j in jobs], "job": job.snapshot() if job else None,
                "grid": [j.grid_cell() for j in jobs] if len(jobs) > 1 else [],
                "actions": bool(job and job.label in self.operators)}

    # ------------------------------------------------------------------ serving

    def url(self) -> str:
        """The address to open, with the token when one is needed."""
        host = self.host
        if host in ("0.0.0.0", "::"):
            host = _lan_address()
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def start(self) -> str:
        """Listen (a port in use is a one-line error from here) and serve in a daemon thread; the URL."""
        import uvicorn

        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            raise OSError(f"cannot listen on {self.host}:{self.port} ({exc.strerror})") from None
        sock.listen(64)
        self.port = sock.getsockname()[1]
        config = uvicorn.Config(self.app(), log_config=None, log_level="warning", access_log=False,
                                lifespan="off", timeout_graceful_shutdown=1)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._serve, args=(sock,), daemon=True, name="gaitlab-web")
        self._thread.start()
        return self.url()

    def _serve(self, sock: socket.socket) -> None:
        try:
            self._server.run(sockets=[sock])
        except BaseException:  # the page is gone; the run is not
            LOG.exception("the live page's server stopped")

    def stop(self, linger_s: float = 5.0) -> None:
        """Stop serving, once every open page has been sent the last state (for at most ``linger_s``),
        so a page shows how the run ended."""
        deadline = time.monotonic() + linger_s
        while self._server is not None and time.monotonic() < deadline and self._pages_behind():
            time.sleep(STREAM_POLL_S / 2)
        if self._server is not None:  # open event streams end by themselves, after what they have sent
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=3)

    def _pages_behind(self) -> bool:
        """Whether an open page has not been sent the latest state, or one is reconnecting."""
        if not self._sent:
            return time.monotonic() - self._stream_closed < RECONNECT_S * 3
        return any(sent != self.versions() for sent in list(self._sent.values()))

    # ------------------------------------------------------------------ the application

    def app(self) -> Starlette:
        routes = [Route("/", self._index), Route("/static/{name}", self._asset),
                  Route("/api/state", self._state), Route("/api/stream", self._stream),
                  Route("/api/action", self._action, methods=["POST"])]
        return Starlette(routes=routes, middleware=[Middleware(_Guard, page=self)])

    def _refused(self, request: Request) -> str:
        """Why a request may not be answered ('' when it may)."""
        if self.token:
            given = (request.query_params.get("token") or request.headers.get("x-gaitlab-token")
                     or request.cookies.get(TOKEN_COOKIE, ""))
            if not hmac.compare_digest(given.encode(), self.token.encode()):
                return "gaitlab: this page needs the token printed with its URL (?token=...)\n"
            return ""
        host = (request.headers.get("host") or "").rsplit(":", 1)[0].strip("[]")
        if host and host not in LOOPBACK_NAMES and not is_loopback(host):
            return f"gaitlab: this page answers on {self.host} only (web.host=0.0.0.0 serves the lab network)\n"
        return ""

    async def _index(self, request: Request) -> Response:
        html = (STATIC / "index.html").read_text().replace("{{csrf}}", self.csrf)
        response = HTMLResponse(html, headers={"Cache-Control": "no-store"})
        if self.token:  # the page's own scripts and styles then load without the token in their URLs
            response.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="strict")
        return response

    async def _asset(self, request: Request) -> Response:
        name = request.path_params["name"]
        if name not in ASSETS:
            return PlainTextResponse("not found\n", status_code=404)
        return FileResponse(STATIC / name, media_type=ASSETS[name])

    async def _state(self, request: Request) -> Response:
        state = self.state(request.query_params.get("job"))
        return JSONResponse(state, headers={"Cache-Control": "no-store"})

    async def _stream(self, request: Request) -> Response:
        label = request.query_params.get("job")

        async def events() -> AsyncIterator[str]:
            stream, quiet = id(request), 0.0
            self._sent[stream] = ()
            yield f"retry: {int(RECONNECT_S * 1000)}\n\n"  # a page whose stream broke is back soon
            try:
                while not self._server.should_exit:
                    if self.refresh is not None:
                        self.refresh()
                    versions = self.versions()
                    if versions != self._sent[stream]:
                        quiet = 0.0
                        state = self.state(label)
                        yield f"data: {json.dumps(state)}\n\n"
                        self._sent[stream] = versions
                    elif quiet >= KEEPALIVE_S:
                        quiet = 0.0
                        yield ": keep-alive\n\n"
                    await asyncio.sleep(STREAM_POLL_S)
                    quiet += STREAM_POLL_S
            finally:
                self._sent.pop(stream, None)
                self._stream_closed = time.monotonic()

        return StreamingResponse(events(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})

    async def _action(self, request: Request) -> Response:
        if not hmac.compare_digest(request.headers.get("x-csrf-token", "").encode(), self.csrf.encode()):
            return JSONResponse({"error": "missing or wrong CSRF token: reload the page"}, status_code=403)
        origin = request.headers.get("origin")
        if origin and urlsplit(origin).netloc != request.headers.get("host", ""):
            return JSONResponse({"error": f"cross-site request from {origin} refused"}, status_code=403)
        try:
            body = await request.json()
            label, action = str(body.get("job", self.current)), str(body["action"])
            target, text = str(body.get("for", "")), " ".join(str(body.get("text", "")).split())
        except (ValueError, KeyError, AttributeError):
            return JSONResponse({"error": "an action is JSON: {job, action, for, text}"}, status_code=400)
        operator = self.operators.get(label)
        if operator is None:
            return JSONResponse({"error": f"job {label!r} is not running in this process: a recorded run "
                                          f"takes no actions"}, status_code=409)
        if action not in ACTIONS:
            return JSONResponse({"error": f"unknown action {action!r}; one of {', '.join(ACTIONS)}"},
                                status_code=400)
        line = f"{ACTIONS[action]} {text}".strip() if action in ("invalid", "note") else ACTIONS[action]
        why = operator.submit(line, target)
        if why:
            return JSONResponse({"error": why}, status_code=409)
        LOG.info("page: %s for %s%s", action, target or "-", f": {text}" if text else "")
        return JSONResponse({"ok": True, "action": action, "for": target})


class _Guard:
    """Refuses (403) every request the page's access rules do not allow, before any route sees it."""

    def __init__(self, app: ASGIApp, page: Page):
        self.app, self.page = app, page

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            refused = self.page._refused(Request(scope))
            if refused:
                await PlainTextResponse(refused, status_code=403)(scope, receive, send)
                return
        await self.app(scope, receive, send)


def _lan_address() -> str:
    """This machine's address as other machines on its network see it (its name's address)."""
    try:
        address = socket.gethostbyname(socket.gethostname())
    except OSError:
        return socket.gethostname()
    return address if not address.startswith("127.") else socket.gethostname()
