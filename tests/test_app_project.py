"""The web app's state on disk (cempack.interfaces.app.project, cempack.interfaces.app.jobs) and
its request guard, without a browser (tests/test_app_browser.py drives the pages)."""

from __future__ import annotations

import asyncio
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.interfaces.app import Guard, is_loopback, jobs
from cempack.interfaces.app.project import MAX_UPLOAD_BYTES, Project, safe_name
from cempack.io import load_mix, material_document
from cempack.psd.formats import read_instrument

DATA = Path(__file__).parent / "data" / "instruments"


@given(st.text(max_size=300))
def test_safe_name_is_a_plain_file_name_whatever_is_typed(name):
    s = safe_name(name)
    assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", s)
    assert len(s) <= 80
    assert "/" not in s and "\\" not in s and not s.startswith(".")
    assert safe_name(s) == s  # a clean name is kept as it is


@pytest.mark.parametrize(
    ("given_name", "expected"),
    [
        ("../../etc/passwd", "passwd"),
        ("C:\\Users\\lab\\CEM I.csv", "CEM_I.csv"),
        ("Béton 52,5.txt", "Beton_52_5.txt"),
        (".bashrc", "bashrc"),
        ("", "file"),
    ],
)
def test_safe_name_examples(given_name, expected):
    assert safe_name(given_name) == expected


def _material(project: Project, name: str, role: str, export: str) -> Path:
    psd = read_instrument(DATA / export)
    return project.save_material(
        material_document(psd, name=name, role=role, density=3.1, beta=0.6)
    )


def test_paths_cannot_leave_the_project(tmp_path):
    p = Project(tmp_path / "proj")
    assert p.inside("materials/x.toml") == p.root / "materials" / "x.toml"
    for bad in ("../x", "/etc/passwd", "materials/../../x"):
        with pytest.raises(CempackError, match="outside the project"):
            p.inside(bad)
    up = p.save_upload("../../evil.csv", b"size,passing\n1,0\n2,1\n")
    assert up.parent == p.folder("uploads") and up.name == "evil.csv"
    assert p.save_upload("evil.csv", b"x").name == "evil-2.csv"  # never over another file
    with pytest.raises(CempackError, match="not an upload"):
        p.read_upload(p.root / "materials" / "x.csv")


def test_uploads_are_size_limited_and_parsed_only(tmp_path):
    p = Project(tmp_path)
    with pytest.raises(CempackError, match=r"10\.0 MiB is larger than the 10 MiB"):
        p.save_upload("big.csv", b"0" * (MAX_UPLOAD_BYTES + 1))
    with pytest.raises(CempackError, match="empty"):
        p.save_upload("e.csv", b"")
    path = p.save_upload("x.csv", (DATA / "beckman_ls13320.csv").read_bytes())
    assert p.read_upload(path).d50 == pytest.approx(8.0, rel=1e-9)  # tests/test_psd_formats.py


def test_materials_edit_and_delete_keep_mixes_whole(tmp_path):
    p = Project(tmp_path)
    a = _material(p, "CEM I", "cement", "horiba_la960.txt")
    b = _material(p, "LF", "limestone", "microtrac_s3500.csv")
    assert [r["name"] for r in p.materials()] == ["CEM I", "LF"]
    assert _material(p, "CEM I", "cement", "horiba_la960.txt").name == "cem_i-2.toml"
    doc = p.material_doc(a.stem)
    doc["material"]["density"] = 3.2
    p.save_material(doc, replace=a.stem)
    assert next(r for r in p.materials() if r["stem"] == a.stem)["density_g_cm3"] == 3.2
    doc["material"]["density"] = -1.0
    with pytest.raises(CempackError, match="density"):
        p.save_material(doc, replace=a.stem)
    assert p.material_doc(a.stem)["material"]["density"] == 3.2  # the bad edit wrote nothing
    mix = p.save_mix("PC 30", [(a.stem, 0.3), (b.stem, 0.7)], K=9.0, classes_per_decade=10)
    m, K = load_mix(mix)
    assert K == 9.0 and m.fractions == pytest.approx([0.3, 0.7])
    with pytest.raises(CempackError, match="used by the mix"):
        p.delete_material(b.stem)
    mix.unlink()
    p.delete_material(b.stem)
    assert b.stem not in [r["stem"] for r in p.materials()]


def test_a_project_moved_elsewhere_still_loads_its_mixes(tmp_path):
    p = Project(tmp_path / "a")
    a = _material(p, "CEM I", "cement", "horiba_la960.txt")
    b = _material(p, "LF", "limestone", "microtrac_s3500.csv")
    p.save_mix("m", [(a.stem, 0.4), (b.stem, 0.6)], K=9.0, classes_per_decade=10)
    os.rename(tmp_path / "a", tmp_path / "b")
    m, _ = load_mix(tmp_path / "b" / "mixes" / "m.toml")
    assert [x.name for x in m.materials] == ["CEM I", "LF"]


def test_a_job_is_keyed_on_what_it_computes(tmp_path):
    p = Project(tmp_path)
    a = _material(p, "CEM I", "cement", "horiba_la960.txt")
    b = _material(p, "LF", "limestone", "microtrac_s3500.csv")
    mix = p.save_mix("m", [(a.stem, 0.4), (b.stem, 0.6)], K=9.0, classes_per_decade=10)
    prm = {"mix": "mixes/m.toml", "box_edge": 100.0, "seed": 0}
    first = jobs.job_id(p, "pack", prm)
    assert jobs.job_id(p, "pack", dict(prm)) == first
    assert jobs.job_id(p, "pack", {**prm, "seed": 1}) != first
    doc = p.material_doc(b.stem)
    doc["material"]["density"] = 2.8  # a material of the mix changes: a new job
    p.save_material(doc, replace=b.stem)
    assert jobs.job_id(p, "pack", prm) != first
    assert mix.is_file()
    with pytest.raises(CempackError, match="no job kind"):
        jobs.job_id(p, "bake", prm)


def test_a_worker_that_vanished_is_not_shown_as_running(tmp_path):
    p = Project(tmp_path)
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    for name, cancel, expected in (("a", False, "failed"), ("b", True, "cancelled")):
        d = p.folder("runs") / name
        d.mkdir()
        (d / "job.json").write_text(
            json.dumps({"id": name, "kind": "pack", "params": {}, "pid": int(gone), "created": 0})
        )
        (d / "state.json").write_text(json.dumps({"status": "running"}))
        if cancel:
            (d / "cancel").touch()
        assert jobs.status(d)["status"] == expected


def _call(guard: Guard, path: str, headers=(), typ="http") -> tuple[int | None, list]:
    sent: list = []
    reached: list = []

    async def app(scope, receive, send):
        reached.append(scope["path"])
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    guard.app = app
    path, _, query = path.partition("?")
    scope = {
        "type": typ,
        "path": path,
        "query_string": query.encode(),
        "headers": [(k.encode(), v.encode()) for k, v in headers],
    }

    async def send(message):
        sent.append(message)

    async def receive():
        return {"type": "http.request", "body": b""}

    asyncio.run(guard(scope, receive, send))
    status = next((m.get("status") for m in sent if m["type"] == "http.response.start"), None)
    return status, sent


def test_the_guard_asks_for_the_token_and_refuses_large_bodies():
    g = Guard(None, token="s3cret", max_body=1000)
    assert _call(g, "/")[0] == 403
    assert _call(g, "/?token=nope")[0] == 403
    status, sent = _call(g, "/?token=s3cret")
    assert status == 200
    cookie = dict(sent[0]["headers"])[b"set-cookie"].decode()
    assert cookie.startswith("cempack_token=s3cret;") and "HttpOnly" in cookie
    assert _call(g, "/import", [("cookie", "cempack_token=s3cret")])[0] == 200
    assert _call(g, "/", [("cookie", "cempack_token=s3cret"), ("content-length", "1001")])[0] == 413
    _, sent = _call(g, "/ws", typ="websocket")
    assert sent == [{"type": "websocket.close", "code": 1008}]
    open_guard = Guard(None, token=None, max_body=1000)
    assert _call(open_guard, "/")[0] == 200
    assert _call(open_guard, "/", [("content-length", "5000")])[0] == 413


def test_loopback_hosts():
    assert is_loopback("::1") and is_loopback("127.0.0.2")
    assert not is_loopback("192.168.1.10") and not is_loopback("example.org")
