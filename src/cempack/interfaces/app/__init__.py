"""``cempack serve``: the workflow in a browser (docs/app.md).

Pages (:mod:`cempack.interfaces.app.pages`, NiceGUI) over the library; state in a project folder
(:mod:`cempack.interfaces.app.project`); long computations as jobs in processes of their own
(:mod:`cempack.interfaces.app.jobs`, :mod:`cempack.interfaces.app.worker`). Needs the ``app`` extra
(``pip install cempack[app]``, or ``make serve``).
"""

from __future__ import annotations

import ipaddress
import os
import secrets
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

from ...errors import CempackError
from .project import MAX_UPLOAD_BYTES, Project

__all__ = ["serve", "is_loopback", "Guard"]

#: Cookie that carries the access token after the first visit with ``?token=``.
TOKEN_COOKIE = "cempack_token"
#: Largest request body accepted (an upload of MAX_UPLOAD_BYTES with its form overhead).
MAX_BODY_BYTES = MAX_UPLOAD_BYTES + 2**16


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1).

    Parameters
    ----------
    host : str
        A host name or an IPv4/IPv6 address.

    Returns
    -------
    bool

    Examples
    --------
    >>> is_loopback("127.0.0.1"), is_loopback("localhost"), is_loopback("0.0.0.0")
    (True, True, False)
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Guard:
    """ASGI middleware: refuses a request without the access token (when one is set) and a
    request body larger than ``max_body`` bytes, before the app sees either.

    The token is accepted as ``?token=`` (then kept in a cookie) or as the cookie itself,
    for page loads and the websocket alike.
    """

    def __init__(self, app: Any, token: str | None, max_body: int = MAX_BODY_BYTES) -> None:
        self.app, self.token, self.max_body = app, token, max_body

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        from_query = False
        if self.token is not None:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            cookie = SimpleCookie(headers.get("cookie", ""))
            given = cookie[TOKEN_COOKIE].value if TOKEN_COOKIE in cookie else None
            if query.get("token", [None])[0] == self.token:
                from_query = True
            elif not (given and secrets.compare_digest(given, self.token)):
                await self._refuse(scope, send, 403, "a valid ?token= is needed (printed at start)")
                return
        length = headers.get("content-length", "0")
        if scope["type"] == "http" and (not length.isdigit() or int(length) > self.max_body):
            await self._refuse(
                scope, send, 413, f"request larger than {self.max_body // 2**20} MiB refused"
            )
            return
        if not from_query or scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_cookie(message: dict) -> None:
            if message["type"] == "http.response.start":
                value = f"{TOKEN_COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                message = {
                    **message,
                    "headers": [*message.get("headers", []), (b"set-cookie", value.encode())],
                }
            await send(message)

        await self.app(scope, receive, send_with_cookie)

    async def _refuse(self, scope: dict, send: Any, code: int, text: str) -> None:
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})
            return
        await send(
            {
                "type": "http.response.start",
                "status": code,
                "headers": [(b"content-type", b"text/plain; charset=utf-8")],
            }
        )
        await send({"type": "http.response.body", "body": text.encode()})


def serve(
    host: str = "127.0.0.1",
    port: int = 8000,
    project: str | Path = "cempack-project",
    token: str | None = None,
) -> None:
    """Serve the web app until interrupted.

    Parameters
    ----------
    host : str
        Address to listen on; loopback by default. Any other address needs a token: the
        one given or a random one, printed with the address.
    port : int
        TCP port.
    project : str or Path
        The project folder (created if missing; :class:`cempack.interfaces.app.project.Project`).
    token : str, optional
        Access token (default: none on loopback, a random one otherwise).
    """
    proj = Project(project)
    if not (0 < int(port) < 65536):
        raise CempackError(f"--port must be 1..65535, got {port}")
    if token is None and not is_loopback(host):
        token = secrets.token_urlsafe(18)
    # NiceGUI keeps its storage under the project, not in the current folder
    os.environ.setdefault("NICEGUI_STORAGE_PATH", str(proj.root / ".nicegui"))
    try:
        from nicegui import app, ui
    except ImportError:
        raise CempackError(
            "the web app needs the 'app' extra: pip install 'cempack[app]' (or make serve)"
        ) from None
    from . import pages

    pages.mount(proj)
    app.add_middleware(Guard, token=token)
    url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"
    print(f"cempack serve: project {proj.root}", flush=True)
    print(f"open {url}" + (f"?token={token}" if token else ""), flush=True)
    ui.run(
        host=host,
        port=int(port),
        title="cempack",
        reload=False,
        show=False,
        show_welcome_message=False,
        favicon="\u26aa",
        # a browser busy drawing (a software-rendered 3-D view on a loaded laptop) misses
        # socket.io pings; NiceGUI's 3 s default then drops the page and reloads it
        reconnect_timeout=30.0,
    )
