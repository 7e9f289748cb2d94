"""``cempack serve``: the workflow in a browser (docs/app.md).

Pages (:mod:`cempack.interfaces.app.pages`, NiceGUI) over the library; state in a project folder
(:mod:`cempack.interfaces.app.project`); long computations as jobs in processes of their own
(:mod:`cempack.interfaces.app.jobs`, :mod:`cempack.interfaces.app.worker`). Needs the ``app`` extra
(``pip install cempack[app]``, or ``make serve``).
"""

from __future__ import annotations

import hmac
import ipaddress
import os
import secrets
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

from ...errors import CempackError
from .project import MAX_UPLOAD_BYTES, Project

__all__ = ["serve", "is_loopback", "Guard", "allowed_hosts", "split_host"]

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


def split_host(value: str) -> tuple[str, int | None]:
    """The host name and port of a ``Host`` header or of an origin's authority
    (``name:port``, ``[v6]:port``); the name lower-cased, without brackets.

    Parameters
    ----------
    value : str
        ``127.0.0.1:8000``, ``localhost``, ``[::1]:8000`` ...

    Returns
    -------
    tuple
        (name, port or None).

    Examples
    --------
    >>> split_host("[::1]:8000"), split_host("LocalHost"), split_host("127.0.0.1:80")
    (('::1', 8000), ('localhost', None), ('127.0.0.1', 80))
    """
    v = value.strip().lower()
    if v.startswith("["):
        name, _, rest = v[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    elif v.count(":") == 1:
        name, _, port = v.partition(":")
    else:
        name, port = v, ""
    return name, int(port) if port.isascii() and port.isdigit() else None


def allowed_hosts(host: str) -> frozenset[str] | None:
    """The names a request's ``Host`` (and ``Origin``) may carry for a server bound to
    ``host``: on loopback, the bound address and the loopback forms of it (``localhost``,
    ``127.0.0.1``, ``::1``), so that a foreign name resolved to 127.0.0.1 (DNS rebinding) is
    refused; on a specific other address, that address only; on a wildcard address (0.0.0.0,
    ::) any name (None), the access token then guarding the server.

    Parameters
    ----------
    host : str
        The address the server listens on.

    Returns
    -------
    frozenset of str or None

    Examples
    --------
    >>> sorted(allowed_hosts("127.0.0.1"))
    ['127.0.0.1', '::1', 'localhost']
    >>> allowed_hosts("0.0.0.0") is None, sorted(allowed_hosts("192.0.2.7"))
    (True, ['192.0.2.7'])
    """
    name = split_host(host)[0] if host.startswith("[") else host.strip().lower()
    if name in ("0.0.0.0", "::", ""):
        return None
    if is_loopback(name):
        return frozenset({name, "localhost", "127.0.0.1", "::1"})
    return frozenset({name})


class Guard:
    """ASGI middleware: what the server did not serve is refused before the app sees it.

    * ``Host``: a name not in ``hosts`` (:func:`allowed_hosts`), or another port than
      ``port``, is refused (403): a page of another site whose name was made to resolve to
      this address (DNS rebinding) reaches nothing.
    * ``Origin``: a request that carries one (scripts, uploads, the websocket) must come
      from this server's own origin; a foreign one is refused (403), so nothing is answered
      to it with credentials.
    * The access token, when one is set: as ``?token=`` (then kept in a cookie) or as the
      cookie itself, compared in constant time, for page loads and the websocket alike.
    * A request body larger than ``max_body`` bytes: refused (413) from its
      ``Content-Length``, and while it is read when it has none (chunked), so that no more
      than ``max_body`` bytes are ever held.
    """

    def __init__(
        self,
        app: Any,
        token: str | None,
        max_body: int = MAX_BODY_BYTES,
        hosts: frozenset[str] | None = None,
        port: int | None = None,
    ) -> None:
        self.app, self.token, self.max_body = app, token, max_body
        self.hosts, self.port = hosts, port

    def _foreign(self, authority: str) -> bool:
        name, port = split_host(authority)
        if self.hosts is not None and name not in self.hosts:
            return True
        return self.port is not None and port is not None and port != self.port

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        if self._foreign(headers.get("host", "")):
            await self._refuse(scope, send, 403, "this server answers to its own address only")
            return
        origin = headers.get("origin")
        if origin is not None and (
            origin == "null" or "://" not in origin or self._foreign(origin.split("://", 1)[1])
        ):
            await self._refuse(scope, send, 403, "requests from other sites are refused")
            return
        from_query = False
        if self.token is not None:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            cookie = SimpleCookie(headers.get("cookie", ""))
            given = cookie[TOKEN_COOKIE].value if TOKEN_COOKIE in cookie else None
            in_query = query.get("token", [None])[0]
            if in_query is not None and hmac.compare_digest(in_query, self.token):
                from_query = True
            elif not (given and hmac.compare_digest(given, self.token)):
                await self._refuse(scope, send, 403, "a valid ?token= is needed (printed at start)")
                return
        length = headers.get("content-length")
        too_large = f"request larger than {self.max_body // 2**20} MiB refused"
        if (
            scope["type"] == "http"
            and length is not None
            and (not (length.isascii() and length.isdigit()) or int(length) > self.max_body)
        ):
            await self._refuse(scope, send, 413, too_large)
            return
        if scope["type"] == "http" and length is None:
            receive, send = self._bounded(receive, scope, send, too_large)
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

    def _bounded(self, receive: Any, scope: dict, send: Any, text: str) -> tuple[Any, Any]:
        """``receive`` and ``send`` for a body of unknown length: the body is counted as it
        comes; past ``max_body`` a 413 is answered, the app gets a disconnect instead of
        more bytes, and what it still sends is dropped."""
        state = {"seen": 0, "refused": False}

        async def bounded_receive() -> dict:
            if state["refused"]:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                state["seen"] += len(message.get("body", b""))
                if state["seen"] > self.max_body:
                    state["refused"] = True
                    await self._refuse(scope, send, 413, text)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: dict) -> None:
            if not state["refused"]:
                await send(message)

        return bounded_receive, guarded_send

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


def _check_port_free(host: str, port: int) -> None:
    """Refuse a port another server listens on before printing an address that would be
    that server's (binding as the web server does, with SO_REUSEADDR)."""
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise CempackError(f"--host {host}: cannot be resolved ({exc.strerror})") from None
    family, _, _, _, addr = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            raise CempackError(
                f"--port {port}: {host}:{port} is in use ({exc.strerror}), perhaps by another "
                "cempack serve; give another --port"
            ) from None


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
    if token is not None and not token.strip():
        raise CempackError("--token must not be empty (leave it out on loopback)")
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
    app.add_middleware(Guard, token=token, hosts=allowed_hosts(host), port=int(port))
    _check_port_free(host, int(port))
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
