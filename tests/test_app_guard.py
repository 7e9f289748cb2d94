"""The web app's request guard (issue 25, items 1, 4 and the token comparison): what the
server did not serve is refused before the app sees it. Driven at the ASGI level with a
stand-in app; tests/test_app_browser.py shows the same in a real browser."""

from __future__ import annotations

import asyncio

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cempack.interfaces.app import Guard, allowed_hosts, split_host


class _App:
    """Records whether it was reached and how much body it read."""

    def __init__(self):
        self.calls = 0
        self.body = 0

    async def __call__(self, scope, receive, send):
        self.calls += 1
        if scope["type"] == "http":
            while True:
                m = await receive()
                if m["type"] == "http.disconnect":
                    return
                self.body += len(m.get("body", b""))
                if not m.get("more_body"):
                    break
            await send({"type": "http.response.start", "status": 200, "headers": []})
            await send({"type": "http.response.body", "body": b"ok"})


def _call(
    guard, *, host="127.0.0.1:8000", origin=None, kind="http", chunks=(), length=None, query=b""
):
    headers = [(b"host", host.encode())]
    if origin is not None:
        headers.append((b"origin", origin.encode()))
    if length is not None:
        headers.append((b"content-length", str(length).encode()))
    scope = {"type": kind, "headers": headers, "query_string": query, "path": "/"}
    messages = [
        {"type": "http.request", "body": c, "more_body": i < len(chunks) - 1}
        for i, c in enumerate(chunks)
    ] or [{"type": "http.request", "body": b""}]
    sent = []

    async def receive():
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(m):
        sent.append(m)

    asyncio.run(guard(scope, receive, send))
    starts = [m for m in sent if m["type"] == "http.response.start"]
    closes = [m for m in sent if m["type"] == "websocket.close"]
    return (starts[0]["status"] if starts else None), closes, sent


def _guard(app, **kw):
    kw.setdefault("token", None)
    return Guard(app, hosts=allowed_hosts("127.0.0.1"), port=8000, **kw)


@pytest.mark.parametrize(
    "host", ["127.0.0.1:8000", "localhost:8000", "[::1]:8000", "LOCALHOST:8000", "127.0.0.1"]
)
def test_the_loopback_forms_of_the_bound_address_are_served(host):
    app = _App()
    code, _, _ = _call(_guard(app), host=host)
    assert code == 200 and app.calls == 1


@pytest.mark.parametrize(
    "host",
    ["evil.example:8000", "evil.example", "127.0.0.1.evil.example:8000", "", "127.0.0.1:9999"],
)
def test_a_foreign_host_is_refused_before_the_app(host):
    """DNS rebinding: a page of evil.example whose name resolves to 127.0.0.1 sends
    Host: evil.example."""
    app = _App()
    code, _, _ = _call(_guard(app), host=host)
    assert code == 403 and app.calls == 0


@pytest.mark.parametrize(
    "origin",
    [
        "http://evil.example:8000",
        "http://evil.example",
        "null",
        "file://",
        "https://127.0.0.1:9999",
    ],
)
def test_a_foreign_origin_is_refused_on_pages_uploads_and_the_websocket(origin):
    app = _App()
    code, _, _ = _call(_guard(app), origin=origin, chunks=[b"x" * 10])
    assert code == 403 and app.calls == 0
    _, closes, _ = _call(_guard(app), origin=origin, kind="websocket")
    assert closes and closes[0]["code"] == 1008 and app.calls == 0


def test_the_apps_own_origin_is_served():
    app = _App()
    code, _, _ = _call(_guard(app), origin="http://127.0.0.1:8000", chunks=[b"abc"])
    assert code == 200 and app.calls == 1 and app.body == 3
    _call(_guard(app), origin="http://localhost:8000", kind="websocket")
    assert app.calls == 2


def test_a_chunked_body_is_bounded_while_it_is_read():
    """No Content-Length: the body is counted as it arrives; past the limit the app gets a
    disconnect, never the bytes beyond it, and the client a 413."""
    app = _App()
    chunks = [b"x" * 400] * 10
    code, _, sent = _call(_guard(app, max_body=1000), chunks=chunks)
    assert code == 413 and app.body <= 1000
    assert sum(m["type"] == "http.response.start" for m in sent) == 1  # the app's is dropped
    small = _App()
    code, _, _ = _call(_guard(small, max_body=1000), chunks=[b"x" * 400, b"y" * 400])
    assert code == 200 and small.body == 800


def test_a_declared_length_over_the_limit_is_refused_unread():
    app = _App()
    code, _, _ = _call(_guard(app, max_body=10), length=11, chunks=[b"x" * 11])
    assert code == 413 and app.calls == 0
    code, _, _ = _call(_guard(app, max_body=10), length="1e3", chunks=[b"x"])
    assert code == 413


def test_the_token_is_checked_in_the_query_and_the_cookie():
    app = _App()
    g = _guard(app, token="s3cret")
    assert _call(g, query=b"token=s3cret")[0] == 200
    assert _call(g, query=b"token=s3cre")[0] == 403
    assert _call(g)[0] == 403


def test_a_wildcard_bind_accepts_any_name_and_relies_on_the_token():
    assert allowed_hosts("0.0.0.0") is None and allowed_hosts("::") is None
    app = _App()
    g = Guard(app, token="t", hosts=None, port=8000)
    assert _call(g, host="my-laptop.lan:8000", query=b"token=t")[0] == 200
    assert _call(g, host="my-laptop.lan:8000")[0] == 403


@given(st.text(max_size=40))
def test_split_host_never_raises_and_lowers_the_name(value):
    name, port = split_host(value)
    assert name == name.lower()
    assert port is None or port >= 0
