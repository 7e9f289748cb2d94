"""``cempack serve`` in a real headless Chromium (Debian's ``chromium``, driven by Playwright).

The server is started through the ``cempack`` entry point on a free loopback port, on a
fresh project folder. The walk is the technologist's: three instrument exports in, three
materials, the CPM-densest blend at 25 % PC saved as a mix, the batch sheet downloaded as
xlsx and checked against ``cempack batch``, a small packing run and its PC spacing checked
against ``cempack spacing`` on the same files. Then bad uploads, a reload mid-job and
cancel, and the access token off loopback.

Screenshots of every page go to ``$CEMPACK_SCREENSHOTS`` when it is set (docs/screenshots
was made so), else to a temporary folder.

Without Chromium or Playwright these tests are skipped, except under CI (``CI`` set), where
``.ci/run`` installs them and a missing browser is a failure.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data" / "instruments"
EXPORTS = {  # file: (material name, role, density)
    "horiba_la960.txt": ("CEM I 52.5 R", "cement", 3.15),
    "mastersizer3000_vertical.csv": ("GGBS", "slag", 2.9),
    "microtrac_s3500.csv": ("LF limestone", "limestone", 2.71),
}
CLI = str(Path(sys.executable).with_name("cempack"))
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


def _need(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI must run the browser tests: .ci/run installs chromium)")
    pytest.skip(reason)


def _chromium() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        _need("Debian's chromium is not installed")
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(project: Path, *args: str) -> tuple[subprocess.Popen, int, list[str]]:
    port = _free_port()
    proc = subprocess.Popen(
        [CLI, "serve", "--port", str(port), "--project", str(project), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        # NiceGUI runs in its own test mode when it sees pytest's variable; a user's
        # server does not, and neither does this one
        env={k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"},
    )
    lines: list[str] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        if proc.poll() is not None:
            raise AssertionError("the server stopped: " + (proc.stdout.read() or ""))
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                break
        except OSError:
            time.sleep(0.2)
    else:
        proc.kill()
        raise AssertionError("the server did not listen within 60 s")
    while len(lines) < 2:  # the project line and the address line
        lines.append(proc.stdout.readline().strip())
    return proc, port, lines


def _stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    _chromium()
    project = tmp_path_factory.mktemp("project")
    proc, port, _ = _start(project)
    yield f"http://127.0.0.1:{port}", project, proc
    _stop(proc)


@pytest.fixture(scope="module")
def browser():
    chromium = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _need("playwright is not installed (pip install -e '.[test,app]')")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1200, "height": 800}, accept_downloads=True)
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    yield pg
    ctx.close()


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    d = os.environ.get("CEMPACK_SCREENSHOTS")
    folder = Path(d) if d else tmp_path_factory.mktemp("screenshots")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _shot(page, shots: Path, name: str, full_page: bool = True) -> None:
    page.wait_for_timeout(600)  # plots draw after the page settles
    path = shots / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    if os.environ.get("CEMPACK_SCREENSHOTS"):  # for docs/: 128 colours, a third of the size
        from PIL import Image

        Image.open(path).convert("RGB").quantize(colors=128).save(path, optimize=True)


def _until(page, testid: str, pattern: str, timeout: float = 30_000) -> None:
    """Wait until the element's text matches ``pattern`` (retried, also while the page
    reloads and the element is not there yet)."""
    from playwright.sync_api import expect

    expect(page.get_by_test_id(testid)).to_contain_text(re.compile(pattern), timeout=timeout)


def _job_done(page, timeout: float) -> None:
    """Wait for the job shown on the page to end, and assert that it ended done."""
    _until(page, "job-status", r": (done|failed)", timeout=timeout)
    status = page.get_by_test_id("job-status").inner_text()
    assert ": done" in status, status


def _choose(page, scope, testid: str, option: str) -> None:
    """Pick ``option`` in a Quasar select."""
    scope.get_by_test_id(testid).click()
    page.get_by_role("option", name=option, exact=True).click()


def _cli_json(*args: str) -> dict:
    r = subprocess.run([CLI, *args, "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout)


def test_a_technologist_reaches_a_batch_sheet_and_a_packing(server, page, shots, tmp_path):
    url, project, proc = server
    # --- import three exports, make three materials
    page.goto(f"{url}/import")
    page.locator("input[type=file]").set_input_files([str(DATA / f) for f in EXPORTS])
    for fname, (name, role, density) in EXPORTS.items():
        card = page.get_by_test_id(f"upload-{fname}")
        card.wait_for()
        assert "layout detected" in card.get_by_test_id("preview").inner_text()
        card.get_by_test_id("mat-name").fill(name)
        if role == "cement":  # no role is taken for granted (a cement saved as a filler)
            card.get_by_test_id("mat-save").click()
            card.get_by_test_id("error").filter(has_text="choose the role").wait_for()
        _choose(page, card, "mat-role", role)
        card.get_by_test_id("mat-density").fill(str(density))
        card.get_by_test_id("mat-beta").fill("0.6")
        card.get_by_test_id("mat-save").click()
        card.get_by_test_id("saved").wait_for()
    _shot(page, shots, "import")
    # the plots carry their axis titles (issue 25, item 16: plotly.js 3+ drops a title given
    # as a bare string, so every plot was drawn without them)
    page.locator("text.xtitle").first.wait_for()
    assert any("size [" in t for t in page.locator("text.xtitle").all_text_contents())
    assert any("passing [%]" in t for t in page.locator("text.ytitle").all_text_contents())
    from cempack.io import load_material, load_mix

    mats = sorted(load_material(f).name for f in (project / "materials").glob("*.toml"))
    assert mats == sorted(v[0] for v in EXPORTS.values())

    page.goto(f"{url}/materials")
    for name, _, _ in EXPORTS.values():
        page.get_by_text(name, exact=True).wait_for()
    _shot(page, shots, "materials")

    # --- the CPM-densest blend at 25 % PC, saved as a mix
    page.goto(f"{url}/blend")
    page.get_by_test_id("blend-pc").fill("0.25")
    page.get_by_test_id("blend-find").click()
    densest = page.get_by_test_id("densest")
    densest.wait_for(timeout=60_000)
    page.locator("text.atitle").first.wait_for()
    corners = {page.locator(f"text.{a}title").first.text_content() for a in "abc"}
    assert corners == {v[0] for v in EXPORTS.values()}  # material names, not "Component A"
    page.get_by_test_id("mix-name").fill("PC25 densest")
    page.get_by_test_id("mix-save").click()
    page.get_by_test_id("mix-saved").wait_for()
    _shot(page, shots, "blend")
    mix_file = project / "mixes" / "pc25_densest.toml"
    mix, K = load_mix(mix_file)
    shares = dict(zip((m.name for m in mix.materials), mix.fractions, strict=True))
    assert shares["CEM I 52.5 R"] == pytest.approx(0.25)
    # the library's own search on the same materials gives the same blend
    from cempack.mix.optimize import combination_grid

    lib = [load_material(f) for f in sorted((project / "materials").glob("*.toml"))]
    pc = next(i for i, m in enumerate(lib) if m.role == "cement")
    # at the size classes of the saved mix, which the page searches with too (issue 25,
    # item 16: the Blend and Batch pages gave different Phi at 7 and 10 classes per decade)
    grid = combination_grid(
        lib, 0.01, K, fixed={pc: 0.25}, classes_per_decade=mix.classes_per_decade
    )
    best = {m.name: f for m, f in zip(lib, grid.fractions[0], strict=True) if f > 0}
    assert shares == pytest.approx(best)
    for name, f in best.items():
        assert f"{name} {f:.3f}" in densest.inner_text()

    # --- the batch sheet, downloaded as xlsx, against cempack batch
    page.goto(f"{url}/batch")
    page.get_by_test_id("batch-wc").fill("0.45")
    page.get_by_test_id("batch-air").fill("0.02")
    page.get_by_test_id("batch-sp").fill("1.0")
    page.get_by_test_id("batch-volume").fill("20")
    page.get_by_test_id("batch-go").click()
    page.get_by_test_id("batch-table").wait_for()
    with page.expect_download() as dl:
        page.get_by_test_id("dl-xlsx").click()
    xlsx = tmp_path / "sheet.xlsx"
    dl.value.save_as(xlsx)
    _shot(page, shots, "batch")
    from openpyxl import load_workbook

    ws = load_workbook(xlsx).active
    got = {r[0]: r for r in ws.iter_rows(min_row=3, values_only=True) if r and r[0]}
    ref = _cli_json(
        "batch", str(mix_file), "--wc", "0.45", "--air", "0.02", "--sp", "1.0", "--volume", "20"
    )
    assert ref["rows"]
    for row in ref["rows"]:
        cells = got[row["constituent"]]
        assert cells[2] == pytest.approx(row["kg_per_m3"], rel=1e-12)
        assert cells[4] == pytest.approx(row["kg_per_batch"], rel=1e-12)
    assert got["w/c"][1] == pytest.approx(ref["wc"], rel=1e-12)
    with page.expect_download() as dl:
        page.get_by_test_id("dl-csv").click()
    sheet_csv = tmp_path / "sheet.csv"
    dl.value.save_as(sheet_csv)
    import csv

    with open(sheet_csv, encoding="utf-8", newline="") as fh:
        rows = {r[0]: r for r in csv.reader(fh) if r}
    for row in ref["rows"]:  # the CSV keeps 6 significant digits
        assert float(rows[row["constituent"]][2]) == pytest.approx(row["kg_per_m3"], rel=1e-5)
    # the same mix specified by its water content instead of w/c
    page.get_by_test_id("batch-by").get_by_text("by water").click()
    page.get_by_test_id("batch-water").fill("250")
    page.get_by_test_id("batch-go").click()
    ref = _cli_json("batch", str(mix_file), "--water", "250", "--air", "0.02", "--sp", "1.0")
    ratios = page.get_by_test_id("batch-ratios")
    ratios.wait_for()
    assert f"w/c {ref['wc']:.3f}," in ratios.inner_text()
    water_row = next(r for r in ref["rows"] if r["role"] == "water")
    assert f"{water_row['kg_per_m3']:.5g}" in page.get_by_test_id("batch-table").inner_text()

    # --- a small packing, its PC spacing against cempack spacing on the same files
    page.goto(f"{url}/packing")
    # the solid fraction defaults to the mix's last batch sheet (by water, just above)
    shown_pd = float(page.get_by_test_id("pack-pd").input_value())
    assert shown_pd == pytest.approx(ref["solid_fraction"], abs=1e-4)
    assert "batch sheet" in page.get_by_test_id("pack-pd-source").inner_text()
    page.get_by_test_id("pack-pd").fill("0.6")
    page.get_by_test_id("pack-box").fill("200")
    page.get_by_test_id("pack-dmin").fill("6")
    est = page.get_by_test_id("pack-estimate")
    _until(page, "pack-estimate", r"particles")
    assert "GB of memory" in est.inner_text()
    page.get_by_test_id("pack-run").click()
    page.wait_for_url(re.compile(r"job=pack-"))
    _job_done(page, timeout=240_000)
    page.get_by_test_id("spacing-table").wait_for()
    shown = float(page.get_by_test_id("spacing-mean").inner_text())
    _shot(page, shots, "packing")
    jid = page.url.split("job=")[1]
    # the form keeps the run's values instead of falling back to its defaults
    assert float(page.get_by_test_id("pack-box").input_value()) == 200.0
    assert float(page.get_by_test_id("pack-pd").input_value()) == 0.6
    ref = _cli_json("spacing", str(project / "runs" / jid / "packing"), "--k", "100")
    assert shown == pytest.approx(ref["mean_um"], rel=1e-5)
    assert np.isfinite(ref["poisson_baseline_um"])

    page.goto(f"{url}/study")
    page.get_by_test_id("study-run").wait_for()
    _shot(page, shots, "study")
    page.goto(url)
    assert "3 materials, 1 mixes, 1 runs" in page.get_by_test_id("project").inner_text()
    _shot(page, shots, "start")
    assert proc.poll() is None


def test_bad_uploads_give_a_message_and_the_server_keeps_serving(server, page, tmp_path):
    url, project, proc = server
    binary = tmp_path / "scan.csv"
    binary.write_bytes(bytes(range(256)) * 40)
    numbers = tmp_path / "notes.csv"
    numbers.write_text("size,passing\nfine,most\ncoarse,all\n", encoding="utf-8")
    big = tmp_path / "huge.csv"
    with open(big, "wb") as fh:
        fh.truncate(50 * 2**20)
    before = set((project / "uploads").iterdir())
    page.goto(f"{url}/import")
    for f, words in ((binary, "scan.csv"), (numbers, "notes.csv"), (big, "refused")):
        page.locator("input[type=file]").set_input_files(str(f))
        page.get_by_test_id("error").filter(has_text=words).first.wait_for()
    assert len(page.get_by_test_id("error").all()) == 3
    assert set((project / "uploads").iterdir()) == before  # nothing kept of the bad files
    # a good file still goes through, and the other pages still answer
    page.locator("input[type=file]").set_input_files(str(DATA / "sympatec_helos.csv"))
    page.get_by_test_id("upload-sympatec_helos.csv").wait_for()
    page.goto(f"{url}/materials")
    page.get_by_text("Materials").first.wait_for()
    assert proc.poll() is None
    # a body announced over the limit is refused before the app reads a byte of it
    import http.client

    host, port = url.removeprefix("http://").split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=30)
    conn.putrequest("POST", "/_nicegui/client/x/upload/y")
    conn.putheader("Content-Length", str(50 * 2**20))
    conn.endheaders()
    assert conn.getresponse().status == 413
    conn.close()


def _a_mix(project: Path) -> None:
    """A mix in the project when the walk above has not made one (this test run alone)."""
    from cempack.interfaces.app.project import Project
    from cempack.io import material_document
    from cempack.psd.formats import read_instrument

    p = Project(project)
    if p.mixes():
        return
    stems = []
    for fname, (name, role, density) in EXPORTS.items():
        doc = material_document(
            read_instrument(DATA / fname), name=name, role=role, density=density, beta=0.6
        )
        stems.append(p.save_material(doc).stem)
    p.save_mix(
        "PC25", list(zip(stems, (0.25, 0.15, 0.6), strict=True)), K=9.0, classes_per_decade=10
    )


def test_a_reload_mid_job_reattaches_and_cancel_stops_it(server, browser, page):
    url, project, proc = server
    _a_mix(project)
    page.goto(f"{url}/packing")
    # a run long enough to outlast a reload and a second tab on a loaded CI machine (the
    # 700 um box of before placed in the time it took, once the placement got faster); it
    # is cancelled long before it ends
    page.get_by_test_id("pack-box").fill("1000")
    page.get_by_test_id("pack-dmin").fill("3")
    page.get_by_test_id("pack-seed").fill("7")
    _until(page, "pack-estimate", r"particles")
    page.get_by_test_id("pack-run").click()
    page.wait_for_url(re.compile(r"job=pack-"))
    jid = page.url.split("job=")[1]
    _until(page, "job-status", r"running - placing: [\d,]+ of [\d,]+ particles")
    page.reload()
    _until(page, "job-status", r"running")
    assert jid in page.get_by_test_id("job-status").inner_text()
    # another tab finds the run in the list and attaches to it
    other = browser.new_page()
    other.goto(f"{url}/packing")
    other.get_by_role("link", name=jid).click()
    _until(other, "job-status", r"running")
    other.get_by_test_id("job-cancel").click()
    for pg in (other, page):
        _until(pg, "job-status", r"cancelled", timeout=30_000)
    other.close()
    job = json.loads((project / "runs" / jid / "job.json").read_text(encoding="utf-8"))
    with pytest.raises(ProcessLookupError):
        os.kill(job["pid"], 0)
    assert not (project / "runs" / jid / "packing" / "summary.json").exists()


def test_a_packing_around_an_aggregate_grain_shows_its_itz(server, page, shots):
    from cempack.simulation.folder import read_packing_folder
    from cempack.simulation.packing.verify import verify_packing

    url, project, proc = server
    _a_mix(project)
    page.goto(f"{url}/packing")
    page.get_by_test_id("pack-box").fill("400")
    page.get_by_test_id("pack-dmin").fill("6")
    page.get_by_test_id("pack-aggregate").fill("200")
    # the default placement cannot pack around a grain, and the page says so
    _until(page, "error", r"cannot pack around inclusions")
    _choose(page, page, "pack-alg", "rsa")
    _until(page, "pack-estimate", r"particles")
    page.get_by_test_id("pack-run").click()
    page.wait_for_url(re.compile(r"job=pack-"))
    _job_done(page, timeout=240_000)
    text = page.get_by_test_id("itz-table").inner_text()
    assert "ITZ width, solid fraction" in text
    _shot(page, shots, "packing_itz")
    jid = page.url.split("job=")[1]
    f = read_packing_folder(project / "runs" / jid / "packing", allow_jammed=True)
    np.testing.assert_array_equal(f.inclusions, [[200.0, 200.0, 200.0, 100.0]])
    assert verify_packing(f.positions, f.radii, 400.0, inclusions=f.inclusions).ok
    # the first layer the page shows, counted from the particle file with numpy alone (the
    # grains within 2 um of the aggregate and clear of the walls' guard, a 50 um zone here)
    gap = np.linalg.norm(f.positions - 200.0, axis=1) - f.radii - 100.0
    area = 4 * np.pi * 100.0**2
    row = next(ln for ln in text.splitlines() if "grains per 1000" in ln)
    shown = float(row.split()[-1])
    clear = np.all((f.positions >= 50.0) & (f.positions <= 350.0), axis=1)
    assert shown == pytest.approx(1e3 * np.sum((gap < 2.0) & clear) / area, rel=1e-3)
    assert proc.poll() is None


def test_off_loopback_a_token_is_needed(tmp_path):
    _chromium()
    proc, port, lines = _start(tmp_path / "p", "--host", "0.0.0.0")
    try:
        token = re.search(r"\?token=(\S+)", lines[1]).group(1)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
        assert err.value.code == 403
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/?token=wrong{token}", timeout=10)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/?token={token}", timeout=10) as r:
            assert r.status == 200
            cookie = r.headers["set-cookie"]
        req = urllib.request.Request(
            f"http://127.0.0.1:{port}/import", headers={"Cookie": cookie.split(";")[0]}
        )
        with urllib.request.urlopen(req, timeout=10) as r:
            assert r.status == 200
    finally:
        _stop(proc)


def test_the_study_and_a_sweep_run_from_the_page(server, page, shots):
    url, project, proc = server
    page.goto(f"{url}/study")
    page.get_by_test_id("study-sim").click()  # the analytic part only: seconds
    page.get_by_test_id("study-run").click()
    page.wait_for_url(re.compile(r"job=study-"))
    _job_done(page, timeout=240_000)
    report = page.get_by_test_id("report")
    report.wait_for()
    jid = page.url.split("job=")[1]
    written = (project / "runs" / jid / "study" / "report.md").read_text(encoding="utf-8")
    first = next(ln for ln in written.splitlines() if ln.startswith("# "))
    assert first.lstrip("# ").strip() in report.inner_text()
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", written)
    imgs = report.locator("img")
    assert figures and imgs.count() == len(figures)
    page.wait_for_function(
        "[...document.querySelectorAll('[data-testid=report] img')]"
        ".every(i => i.complete && i.naturalWidth > 0)"
    )
    report.scroll_into_view_if_needed()
    _shot(page, shots, "report", full_page=False)  # the report is long: its first screen
    # a sweep of one paste and two seeds on a local Dask cluster of one worker
    page.goto(f"{url}/study")
    page.get_by_test_id("sweep-pastes").click()
    page.get_by_role("option", name="M_C26_0.60", exact=True).click()  # leaves M_C28_0.60
    page.keyboard.press("Escape")
    page.get_by_test_id("sweep-seeds").fill("2")
    page.get_by_test_id("sweep-box").fill("150")
    page.get_by_test_id("sweep-workers").fill("1")
    page.get_by_test_id("sweep-run").click()
    page.wait_for_url(re.compile(r"job=sweep-"))
    _job_done(page, timeout=300_000)
    table = page.get_by_test_id("sweep-table")
    table.wait_for()
    text = table.inner_text()
    assert text.count("M_C28_0.60") == 2 and "M_C26_0.60" not in text
    _shot(page, shots, "sweep")


def test_materials_are_edited_and_deleted_on_the_page(server, page):
    from cempack.interfaces.app.project import Project
    from cempack.io import material_document
    from cempack.psd.formats import read_instrument

    url, project, proc = server
    _a_mix(project)
    p = Project(project)
    spare = p.save_material(
        material_document(
            read_instrument(DATA / "beckman_ls13320.csv"), name="Spare filler", role="inert",
            density=2.6, beta=0.55,
        )
    ).stem  # fmt: skip
    used = next(s for s in (r["stem"] for r in p.materials()) if p.mixes_using(s))
    page.goto(f"{url}/materials")
    card = page.get_by_test_id(f"material-{spare}")
    card.get_by_test_id("edit").click()
    page.get_by_test_id("edit-density").fill("2.75")
    page.get_by_test_id("edit-save").click()
    card.get_by_text("2.75 g/cm3").wait_for()
    assert p.material_doc(spare)["material"]["density"] == 2.75
    # a bad edit is refused with its message and writes nothing
    card.get_by_test_id("edit").click()
    page.get_by_test_id("edit-density").fill("-1")
    page.get_by_test_id("edit-save").click()
    page.get_by_test_id("error").filter(has_text="density").first.wait_for()
    page.keyboard.press("Escape")
    assert p.material_doc(spare)["material"]["density"] == 2.75
    # a material a mix uses is not deleted; the spare one is
    page.goto(f"{url}/materials")
    page.get_by_test_id(f"material-{used}").get_by_test_id("delete").click()
    page.get_by_test_id("delete-yes").click()
    page.get_by_test_id("error").filter(has_text="used by the mix").first.wait_for()
    assert p.material_path(used).is_file()
    page.goto(f"{url}/materials")
    page.get_by_test_id(f"material-{spare}").get_by_test_id("delete").click()
    page.get_by_test_id("delete-yes").click()
    page.get_by_test_id(f"material-{spare}").wait_for(state="detached")
    assert not p.material_path(spare).exists()
    # a mix is deleted on the same page (issue 25, item 14: mixes could not be deleted)
    spare_mix = p.save_mix("Spare mix", [(used, 1.0)], K=9.0, classes_per_decade=10).stem
    page.goto(f"{url}/materials")
    page.get_by_test_id(f"mix-{spare_mix}").get_by_test_id("delete").click()
    page.get_by_test_id("delete-yes").click()
    page.get_by_test_id(f"mix-{spare_mix}").wait_for(state="detached")
    assert not p.mix_path(spare_mix).exists() and p.mixes()


def test_the_import_page_reads_every_example_and_its_column_roles_change_the_curve(
    server, page, tmp_path
):
    """Issue 26, item 6: each example file reads on the Import page with the d50 of
    `read_instrument`, its table's columns shown with the roles they have; a person who
    gives a column another role sees the curve read again (the d50 changes)."""
    from cempack.psd.formats import read_instrument, table_columns

    url, project, proc = server
    page.goto(f"{url}/import")
    files = sorted(DATA.iterdir())
    page.locator("input[type=file]").set_input_files([str(f) for f in files])
    for f in files:
        card = page.get_by_test_id(f"upload-{f.name}")
        card.get_by_test_id("d50").wait_for()
        psd = read_instrument(f)
        assert f"{psd.d50:.4g}" in card.get_by_test_id("d50").inner_text(), f.name
        cols = table_columns(f)
        if not cols:  # a layout read as a whole (pairs, a sieve sheet): no column picker
            assert card.get_by_test_id("columns").count() == 0
            continue

        def shown(i: int, card=card) -> str:  # the label and the value a select shows
            sel = card.get_by_test_id(f"role-{i}")
            text = sel.evaluate("e => (e.closest('label') || e).innerText")
            return text.replace("arrow_drop_down", "").strip()  # the select's icon

        size, curve = shown(psd.meta["size_index"]), shown(psd.meta["value_index"])
        assert size.splitlines()[-1].strip() == "size", (f.name, size)
        kind_words = {"passing": "cumulative passing", "retained": "cumulative retained",
                      "differential": "share per class"}  # fmt: skip
        assert kind_words.get(psd.meta["value_kind"], "q3") in curve, (f.name, curve)
    # two cumulative columns: the page says so in its own words and lets a role decide
    two = tmp_path / "two_curves.csv"
    two.write_text("size_um,passing_a,passing_b\n1,0,0\n10,50,20\n100,100,100\n")
    page.locator("input[type=file]").set_input_files(str(two))
    card = page.get_by_test_id("upload-two_curves.csv")
    card.get_by_test_id("error").filter(has_text="several columns").wait_for()
    assert "--passing-col" not in card.inner_text()  # no flag the page does not have
    assert card.get_by_test_id("d50").count() == 0
    _choose(page, card, "role-2", "cumulative passing")
    d50 = card.get_by_test_id("d50")
    d50.wait_for()  # 20 % at 10 um, 100 % at 100 um: log-linear
    assert f"{10 * 10 ** (30 / 80):.4g}" in d50.inner_text()
    _choose(page, card, "role-1", "cumulative passing")  # 50 % at 10 um: d50 = 10 exactly
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=upload-two_curves\\\\.csv] "
        "[data-testid=d50] td')].some(td => td.textContent.trim() === '10')"
    )
    assert proc.poll() is None


def test_a_concrete_from_lab_files_to_its_sheet_its_model_and_its_least_co2_mix(
    server, page, shots
):
    """Issue 27, item 8: a cement export and two sieve analyses imported as materials (the
    aggregates with their absorption and moisture, every material with its CO2 type); the
    Concrete page's batch sheet per m3 with the EN 206 check of XC4, the same as `cempack
    concrete` on the file the page saved; a Féret model fitted on uploaded results; the
    least-CO2 search as a queued job, its best the same as `cempack eco` finds."""
    url, project, proc = server
    examples = Path(__file__).resolve().parents[1] / "examples" / "concrete"
    lab = {  # file: (name, role, density, type, absorption, moisture)
        DATA / "horiba_la960.txt": ("CEM II lot 1", "cement", 3.05, "CEM II/A-LL", None, None),
        examples / "sand_0_4_en933.csv": ("sand 0/4 pit", "sand", 2.60, "sand", 0.8, 4.5),
        examples / "gravel_4_16_en933.csv": ("gravel 4/16 pit", "gravel", 2.62, "gravel", 0.6, 1.2),
    }
    page.goto(f"{url}/import")
    page.locator("input[type=file]").set_input_files([str(f) for f in lab])
    for f, (name, role, density, kind, wa, mc) in lab.items():
        card = page.get_by_test_id(f"upload-{f.name}")
        card.get_by_test_id("mat-name").wait_for()
        card.get_by_test_id("mat-name").fill(name)
        _choose(page, card, "mat-role", role)
        card.get_by_test_id("mat-density").fill(str(density))
        card.get_by_test_id("mat-beta").fill("0.6")
        _choose(page, card, "mat-type", kind)
        if wa is not None:
            card.get_by_test_id("mat-absorption").fill(str(wa))
            card.get_by_test_id("mat-moisture").fill(str(mc))
        card.get_by_test_id("mat-save").click()
        card.get_by_test_id("saved").wait_for()
    page.goto(f"{url}/concrete")
    _choose(page, page, "con-cement", "CEM II lot 1")
    _choose(page, page, "con-filler", "(none)")
    _choose(page, page, "con-sand", "sand 0/4 pit")
    _choose(page, page, "con-gravel", "gravel 4/16 pit")
    page.get_by_test_id("con-name").fill("C30 XC4 page")
    page.get_by_test_id("con-go").click()
    page.get_by_test_id("con-table").wait_for()
    checks = [page.get_by_test_id(f"en206-{i}").inner_text() for i in range(3)]
    assert all(c.startswith("EN 206 XC4") and c.endswith("pass") for c in checks), checks
    saved = project / "concretes" / "C30_XC4_page.toml"
    cli = _cli_json("concrete", str(saved))
    ratios = page.get_by_test_id("con-ratios").inner_text()
    for key in ("co2_kg", "fresh_density_kg_m3"):  # as the page rounds them
        assert f"{round(cli[key], 3):.6g}" in ratios, (key, cli[key], ratios)
    rows = page.get_by_test_id("con-table").inner_text()
    assert f"{round(cli['water_to_add_kg'], 1):.6g}" in rows  # the moisture-corrected water
    sand = next(r for r in cli["rows"] if r["role"] == "sand")
    assert sand["kg_as_batched"] == pytest.approx(sand["kg_dry"] * 1.045)  # 4.5 % moisture
    # a Féret model from uploaded results, then the strength on the sheet
    page.get_by_test_id("fit-upload").locator("input[type=file]").set_input_files(
        str(examples / "strength_results_28d.csv")
    )
    _until(page, "fit-result", r"feret: fc = K Rc s\^2")
    page.get_by_test_id("con-go").click()
    _until(page, "con-strength", "predicted by feret")
    _shot(page, shots, "concrete")
    # the least-CO2 mix for 37 MPa: a job of the queue, the same best as the CLI's
    for testid, value in (("eco-cement", "280:360:20"), ("eco-wc", "0.44:0.56:0.02"),
                          ("eco-filler", "0"), ("eco-sand", "0.35:0.45:0.05")):  # fmt: skip
        page.get_by_test_id(testid).fill(value)
    page.get_by_test_id("eco-go").click()
    _job_done(page, 120_000)
    _until(page, "eco-best", "least CO2")
    page.get_by_test_id("eco-plot").wait_for()
    model = project / "models" / "feret_28d.toml"
    best = _cli_json("eco", str(saved), "--model", str(model), "--target", "37",
                     "--cement-kg", "280:360:20", "--wc", "0.44:0.56:0.02", "--filler", "0",
                     "--sand", "0.35:0.45:0.05")["best"]  # fmt: skip
    text = page.get_by_test_id("eco-best").inner_text()
    assert f"{best['cement_kg']:.0f} kg/m3, w/c {best['wc']:.2f}" in text
    assert f"{best['co2_kg']:.1f} kg CO2-eq/m3" in text
    _shot(page, shots, "concrete_eco")
    assert proc.poll() is None


def test_a_restarted_server_loses_nothing(server, page):
    """Last in this file: the server is stopped and a new one started on the same folder."""
    from cempack.interfaces.app.project import Project

    url, project, proc = server
    _a_mix(project)
    _stop(proc)
    runs = sorted(d.name for d in (project / "runs").iterdir())
    proc2, port, _ = _start(project)
    try:
        url2 = f"http://127.0.0.1:{port}"
        page.goto(f"{url2}/materials")
        for row in Project(project).materials():
            page.get_by_text(row["name"], exact=True).first.wait_for()
        page.goto(f"{url2}/packing")
        for jid in (r for r in runs if r.startswith("pack-")):
            page.get_by_role("link", name=jid).wait_for()
        done = [
            r
            for r in runs
            if r.startswith("pack-")
            and '"done"' in (project / "runs" / r / "state.json").read_text()
        ]
        if done:  # a finished packing shows its result again
            page.goto(f"{url2}/packing?job={done[0]}")
            page.get_by_test_id("spacing-table").wait_for()
    finally:
        _stop(proc2)


ATTACKER_PAGE = """<!doctype html><title>elsewhere</title><script>
window.results = {};
async function probe(app) {
  const ws = new WebSocket(app.replace('http', 'ws')
    + '/_nicegui_ws/socket.io/?EIO=4&transport=websocket');
  window.results.socket = await new Promise(done => {
    ws.onopen = () => done('open'); ws.onerror = () => done('refused');
    ws.onclose = () => done('refused');
  });
  const form = new FormData();
  form.append('file', new Blob(['size,passing\\n1,0\\n10,100\\n']), 'x.csv');
  try {
    const r = await fetch(app + '/_nicegui/client/x/upload/y', {method: 'POST', body: form});
    window.results.upload = r.status;
  } catch (e) { window.results.upload = 'refused'; }
}
</script>"""


def test_a_foreign_host_name_mapped_to_loopback_reaches_nothing(browser, tmp_path):
    """DNS rebinding (issue 25, item 1): Chromium resolves evil.example to 127.0.0.1. The
    app's pages under that name, its websocket and its uploads from that origin are refused;
    the same page under the app's own address still loads."""
    import threading
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    project = tmp_path / "project"
    proc, app_port, _ = _start(project)  # a server of its own: the module's is restarted

    class Attacker(BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - the http.server protocol
            body = ATTACKER_PAGE.encode()
            self.send_response(200)
            self.send_header("content-type", "text/html")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    attacker = ThreadingHTTPServer(("127.0.0.1", 0), Attacker)
    threading.Thread(target=attacker.serve_forever, daemon=True).start()
    uploads = project / "uploads"
    before = set(uploads.iterdir()) if uploads.exists() else set()
    try:
        # a browser of its own, from the same Playwright, with the name mapped
        b = browser.browser_type.launch(
            executable_path=_chromium(),
            args=[*FLAGS, "--host-resolver-rules=MAP evil.example 127.0.0.1"],
        )
        pg = b.new_page()
        r = pg.goto(f"http://evil.example:{app_port}/packing")
        assert r.status == 403 and "own address" in pg.content()
        r = pg.goto(f"http://localhost:{app_port}/packing")
        assert r.status == 200
        pg.goto(f"http://evil.example:{attacker.server_port}/")
        pg.evaluate(f"probe('http://evil.example:{app_port}')")
        assert pg.evaluate("window.results.socket") == "refused"
        assert pg.evaluate("window.results.upload") in ("refused", 403)
        pg.evaluate(f"probe('http://127.0.0.1:{app_port}')")  # a cross-site request
        assert pg.evaluate("window.results.socket") == "refused"
        assert pg.evaluate("window.results.upload") in ("refused", 403)
        b.close()
    finally:
        attacker.shutdown()
        _stop(proc)
    after = set(uploads.iterdir()) if uploads.exists() else set()
    assert after == before  # nothing was stored
