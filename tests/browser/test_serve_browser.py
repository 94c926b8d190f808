"""The page of `amortile serve` in a real browser (Debian's Chromium, headless, through Playwright).

Starts the real server on a free port, opens the page at a fixed 640x400 viewport and checks that
  * a frame arrives and the canvas shows an image (a screenshot goes to build/browser/ to look at);
  * a drag moves the page's camera and the server's by exactly the pixels dragged, and the still
    the view converges to equals `amortile render` of that camera, every pixel;
  * a wheel step zooms by 1.1 about the cursor, and the converged still equals `amortile render`.

    AMORTILE=build/amortile build/venv/bin/python -m pytest tests/browser -x -q

Needs: tests/browser/requirements.txt, /usr/bin/chromium (Debian's package; nothing downloads a
browser), and the data file data/flights-100k.csv. AMORTILE (default build/amortile) is the binary.
"""
import base64
import contextlib
import json
import os
import pathlib
import re
import subprocess
import threading
import time

import numpy as np
import pytest

playwright_sync = pytest.importorskip("playwright.sync_api")
Image = pytest.importorskip("PIL.Image")

ROOT = pathlib.Path(__file__).resolve().parents[2]
AMORTILE = os.environ.get("AMORTILE", "build/amortile")
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
OUT_DIR = ROOT / "build" / "browser"
DATA = "data/flights-100k.csv"
PLOT_ARGS = ["--data", DATA, "--plot", "scatter", "--x", "distance", "--y", "delay"]
VIEWPORT = {"width": 640, "height": 400}
START_TIMEOUT_S = 60
CONVERGE_TIMEOUT_MS = 60_000


def amortile_path():
    p = pathlib.Path(AMORTILE)
    return str(p if p.is_absolute() else ROOT / p)


# ---- fixtures ------------------------------------------------------------------------------------

@contextlib.contextmanager
def serving(plot_args, log_name="server-stderr.log", encoding="png"):
    """A real `amortile serve` of plot_args on a free port; yields its page's URL."""
    exe = amortile_path()
    if not os.path.exists(exe):
        pytest.fail(f"no amortile binary at {exe} (build it, or set AMORTILE)")
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    stderr_log = open(OUT_DIR / log_name, "w")
    cmd = [exe, "serve", *plot_args, "--port", "0", "--amort", "4", "--encoding", encoding]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=stderr_log, text=True,
                            bufsize=1)
    lines, found, port = [], threading.Event(), []

    def read_stdout():   # keeps draining stdout for the server's whole life
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"open http://127\.0\.0\.1:(\d+)/", line)
            if m and not found.is_set():
                port.append(int(m.group(1)))
                found.set()
        found.set()   # EOF: the server ended

    threading.Thread(target=read_stdout, daemon=True).start()
    try:
        if not found.wait(START_TIMEOUT_S) or not port:
            proc.kill()
            proc.wait(10)
            stderr_log.flush()
            err = (OUT_DIR / log_name).read_text()[-4000:]
            pytest.fail(f"server did not print 'open http://127.0.0.1:PORT/' within {START_TIMEOUT_S} s "
                        f"(exit {proc.poll()}); stdout: {''.join(lines)[-2000:]!r}; stderr: {err!r}")
        yield f"http://127.0.0.1:{port[0]}/"
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        stderr_log.close()


@pytest.fixture(scope="module")
def server():
    with serving(PLOT_ARGS) as url:
        yield url


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture
def page(server, browser):
    pg = browser.new_page(viewport=VIEWPORT)
    page_errors = []
    pg.on("pageerror", lambda e: page_errors.append(str(e)))
    pg.goto(server)
    pg.wait_for_function("() => window.amortile && window.amortile.frames > 0", timeout=CONVERGE_TIMEOUT_MS)
    yield pg
    try:
        state = pg.evaluate("() => ({errors: window.amortile.errors, local: window.amortile.localErrors,"
                            " resyncs: window.amortile.resyncs})")
    finally:
        pg.close()
    assert page_errors == [], f"uncaught errors in the page: {page_errors}"
    assert state["errors"] == [], f"the server sent errors: {state['errors']}"
    assert state["local"] == [], f"frames the page could not decode: {state['local']}"
    assert state["resyncs"] == 0, "the page's camera diverged from the server's"


# ---- helpers -------------------------------------------------------------------------------------

def wait_converged(pg, timeout_ms=CONVERGE_TIMEOUT_MS):
    """Waits for a converged frame that has every camera message the page sent and is the last one
    drawn; returns its header."""
    pg.wait_for_function(
        """() => { const a = window.amortile;
                   return a.lastConverged !== null && a.lastHeader !== null &&
                          a.lastConverged.seq === a.lastHeader.seq && a.lastHeader.lastId === a.lastId; }""",
        timeout=timeout_ms)
    return pg.evaluate("() => window.amortile.lastConverged")


def page_still(pg):
    """The last drawn frame's header, the page's camera and the frame's pixels (H, W, 4)."""
    got = pg.evaluate(
        """async () => {
             const a = window.amortile;
             const header = a.lastHeader;                 // lastRgba() takes the same frame, at once
             const px = await a.lastRgba();
             let s = '';
             for (let i = 0; i < px.length; i += 0x8000)
               s += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
             return {header, camera: {zoom: a.camera.zoom, offX: a.camera.offX, offY: a.camera.offY},
                     rgba: btoa(s)};
           }""")
    h = got["header"]
    px = np.frombuffer(base64.b64decode(got["rgba"]), dtype=np.uint8)
    assert px.size == h["width"] * h["height"] * 4
    return h, got["camera"], px.reshape(h["height"], h["width"], 4)


def render_reference(steps, width, height, tmp_path, name, plot_args=PLOT_ARGS):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(steps))
    out = tmp_path / f"{name}.png"
    cmd = [amortile_path(), "render", *plot_args, "--size", f"{width}x{height}", "--amort", "1",
           "--camera-path", str(path), "--out", str(out), "--quiet"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"{' '.join(cmd)} failed: {r.stderr}"
    return np.asarray(Image.open(out).convert("RGBA"))


def canvas_and_frame(pg, extra="null"):
    """After the page's own draw: the last drawn frame's header and pixels (H, W, 4), the page's
    camera, the canvas as shown (H, W, 4), and `extra` (a JavaScript expression, in the page)."""
    got = pg.evaluate(
        """async () => {
             await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r())));
             const a = window.amortile, h = a.lastHeader, c = document.getElementById('view');
             const px = await a.lastRgba();
             const shown = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
             const enc = v => { let s = ''; for (let i = 0; i < v.length; i += 0x8000)
                                  s += String.fromCharCode.apply(null, v.subarray(i, i + 0x8000));
                                return btoa(s); };
             return {h, cam: {zoom: a.camera.zoom, offX: a.camera.offX, offY: a.camera.offY},
                     w: c.width, hh: c.height, frame: enc(px), shown: enc(shown), extra: (EXTRA)};
           }""".replace("EXTRA", extra))
    h = got["h"]
    frame = np.frombuffer(base64.b64decode(got["frame"]), np.uint8).reshape(h["height"], h["width"], 4)
    shown = np.frombuffer(base64.b64decode(got["shown"]), np.uint8).reshape(got["hh"], got["w"], 4)
    return h, got["cam"], frame, shown, got["extra"]


def assert_canvas_shows_frame_moved(pg):
    """The on-screen canvas shows the last drawn frame moved by the pan the page has made since
    (zoom 1: a whole-pixel shift), checked on a window clear of the axis labels and the panels."""
    h, cam, frame, shown, _ = canvas_and_frame(pg)
    assert cam["zoom"] == h["zoom"] == 1.0
    tx, ty = cam["offX"] - h["offX"], cam["offY"] - h["offY"]
    assert tx == int(tx) and ty == int(ty)
    tx, ty = int(tx), int(ty)
    want = np.zeros_like(shown)
    H, W = shown.shape[:2]
    fh, fw = frame.shape[:2]
    x0, y0 = max(0, tx), max(0, ty)
    x1, y1 = min(W, tx + fw), min(H, ty + fh)
    if x1 > x0 and y1 > y0:
        want[y0:y1, x0:x1] = frame[y0 - ty:y1 - ty, x0 - tx:x1 - tx]
    win = (slice(40, 350), slice(60, 470))
    assert np.array_equal(shown[win], want[win]), (
        f"the canvas is not the frame (camera {h['offX']}, {h['offY']}) moved by ({tx}, {ty})")
    return tx, ty


def assert_same_pixels(got, want, name):
    assert got.shape == want.shape, f"{name}: page frame {got.shape}, render {want.shape}"
    diff = np.any(got != want, axis=2)
    if diff.any():
        OUT_DIR.mkdir(parents=True, exist_ok=True)
        Image.fromarray(got, "RGBA").save(OUT_DIR / f"{name}-page.png")
        Image.fromarray(want, "RGBA").save(OUT_DIR / f"{name}-render.png")
        Image.fromarray((diff * 255).astype(np.uint8), "L").save(OUT_DIR / f"{name}-diff.png")
        ys, xs = np.nonzero(diff)
        pytest.fail(f"{name}: {int(diff.sum())} of {diff.size} pixels differ from amortile render "
                    f"(first at x={xs[0]}, y={ys[0]}: page {got[ys[0], xs[0]].tolist()}, "
                    f"render {want[ys[0], xs[0]].tolist()}); images in {OUT_DIR}")


# ---- tests ---------------------------------------------------------------------------------------

def test_page_shows_a_frame(page):
    h = wait_converged(page)
    assert (h["width"], h["height"]) == (VIEWPORT["width"], VIEWPORT["height"])
    assert h["encoding"] == "png"
    assert h["converged"] is True
    assert (h["zoom"], h["offX"], h["offY"]) == (1.0, 0.0, 0.0)
    scene = page.evaluate("() => window.amortile.scene")
    assert scene is not None and scene["plot"] == "scatter"
    assert page.evaluate("() => document.getElementById('cmap').disabled") is False
    assert [a["dir"] for a in scene["axes"]] == ["x", "y"]
    assert [a["column"] for a in scene["axes"]] == ["distance", "delay"]
    # The frame carries the ticks the page draws (the server's, for the frame's camera).
    axes = h["axes"]
    assert [a["dir"] for a in axes] == ["x", "y"] and [a["name"] for a in axes] == ["distance", "delay"]
    assert all(len(a["ticks"]) >= 3 for a in axes)
    xs = [float(t[1]) for t in axes[0]["ticks"]]
    assert xs == sorted(xs) and all(0 <= t[0] <= VIEWPORT["width"] for t in axes[0]["ticks"])

    _, _, px = page_still(page)
    covered = int(np.count_nonzero(px[..., 3]))
    assert covered > 0.01 * px.shape[0] * px.shape[1], f"only {covered} pixels drawn"

    OUT_DIR.mkdir(parents=True, exist_ok=True)
    shot_path = OUT_DIR / "scatter.png"
    page.screenshot(path=str(shot_path))
    shot = np.asarray(Image.open(shot_path).convert("RGB"))
    assert shot.shape[:2] == (VIEWPORT["height"], VIEWPORT["width"])
    colours = np.unique(shot.reshape(-1, 3), axis=0)
    assert len(colours) > 20, f"the screenshot has {len(colours)} colours: blank?"


def test_drag_pans_by_the_pixels_dragged(page, tmp_path):
    wait_converged(page)
    dx, dy = 37, -23
    x0, y0 = 300, 200
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0 + dx, y0 + dy, steps=8)
    assert_canvas_shows_frame_moved(page)   # mid-drag: the last frame, moved at once
    page.mouse.up()
    cam = page.evaluate("() => ({...window.amortile.camera, lastId: window.amortile.lastId})")
    assert (cam["zoom"], cam["offX"], cam["offY"]) == (1.0, float(dx), float(dy))
    assert cam["lastId"] >= 2, "the drag should send several pan messages"

    h = wait_converged(page)
    assert h["lastId"] == cam["lastId"]
    assert (h["zoom"], h["offX"], h["offY"]) == (cam["zoom"], cam["offX"], cam["offY"])
    assert (h["zoom"], h["offX"], h["offY"]) == (1.0, 37.0, -23.0)

    header, camera, px = page_still(page)
    assert header["seq"] == h["seq"] and header["converged"]
    assert (camera["zoom"], camera["offX"], camera["offY"]) == (1.0, 37.0, -23.0)
    assert assert_canvas_shows_frame_moved(page) == (0, 0)
    page.screenshot(path=str(OUT_DIR / "scatter-pan.png"))
    want = render_reference([{"frames": 1, "pan_px": [dx, dy]}], header["width"], header["height"],
                            tmp_path, "pan")
    assert_same_pixels(px, want, "pan")


def test_wheel_zooms_about_the_cursor(page, tmp_path):
    wait_converged(page)
    x, y = 300, 200
    page.mouse.move(x, y)
    page.mouse.wheel(0, -100)
    page.wait_for_function("() => window.amortile.lastId >= 1", timeout=10_000)
    cam = page.evaluate("() => ({...window.amortile.camera, lastId: window.amortile.lastId})")
    assert cam["lastId"] == 1, "one wheel step is one zoom message (and no pan)"
    # The camera's operation (zoom *= f; off = f * (off - p) + p), in double as the page computes it.
    f = 1.1
    assert cam["zoom"] == 1.0 * f
    assert (cam["offX"], cam["offY"]) == (f * (0.0 - x) + x, f * (0.0 - y) + y)
    assert cam["offX"] == pytest.approx((1 - 1.1) * x, rel=1e-12)
    assert cam["offY"] == pytest.approx((1 - 1.1) * y, rel=1e-12)

    h = wait_converged(page)
    assert h["lastId"] == cam["lastId"]
    assert (h["zoom"], h["offX"], h["offY"]) == (cam["zoom"], cam["offX"], cam["offY"])

    header, camera, px = page_still(page)
    assert header["seq"] == h["seq"] and header["converged"]
    page.screenshot(path=str(OUT_DIR / "scatter-zoom.png"))
    want = render_reference([{"frames": 1, "zoom": 1.1, "about_px": [x, y]}], header["width"],
                            header["height"], tmp_path, "zoom")
    assert_same_pixels(px, want, "zoom")


IRIS_BY_SPECIES = ["--data", "data/iris.csv", "--x", "petal_length", "--y", "petal_width", "--point-size", "4",
                   "--color-by", "species"]


def test_color_by_shows_its_legend_and_the_native_colours(browser, tmp_path):
    """serve --color-by: the page lists each category with its colour, as `render` reports them, and
    the converged still is `render --color-by` of the same view. (Raw frames: a PNG read back through a
    canvas has its colours premultiplied by alpha, and category mixes have alpha below 1.)"""
    with serving(IRIS_BY_SPECIES, "server-color-by-stderr.log", "raw") as url:
        pg = browser.new_page(viewport=VIEWPORT)
        try:
            pg.goto(url)
            pg.wait_for_function("() => window.amortile && window.amortile.frames > 0", timeout=CONVERGE_TIMEOUT_MS)
            wait_converged(pg)
            legend = pg.evaluate(
                """() => { const l = document.getElementById('legend');
                           const r = l.getBoundingClientRect();
                           return {shown: getComputedStyle(l).display !== 'none' && r.width > 0 && r.height > 0,
                                   cmap_off: document.getElementById('cmap').disabled,
                                   title: l.querySelector('.title').textContent,
                                   entries: Array.from(l.querySelectorAll('.entry')).map(e => ({
                                     name: e.textContent,
                                     color: getComputedStyle(e.querySelector('.swatch')).backgroundColor}))}; }""")
            header, _, px = page_still(pg)
            pg.screenshot(path=str(OUT_DIR / "iris-color-by.png"))
        finally:
            pg.close()
    r = subprocess.run([amortile_path(), "render", *IRIS_BY_SPECIES, "--size", "64x64", "--out",
                        str(tmp_path / "s.png")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    said = dict(e.split(" ") for e in r.stderr.strip().split("species: ")[1].split(", "))
    rgb = lambda h: f"rgb({int(h[1:3], 16)}, {int(h[3:5], 16)}, {int(h[5:7], 16)})"
    assert legend["shown"] and legend["title"] == "species"
    assert legend["cmap_off"] is True   # the categories' colours, not a colormap
    assert legend["entries"] == [{"name": n, "color": rgb(c)} for n, c in said.items()]
    want = render_reference([{"frames": 1}], header["width"], header["height"], tmp_path, "iris", IRIS_BY_SPECIES)
    assert_same_pixels(px, want, "iris-color-by")


# ---- axis labels and the page's own boxes --------------------------------------------------------

COLUMNS_4 = ["day", "hour", "delay", "distance"]


def label_report(pg):
    """After the page's draw: the frame, the canvas as shown, the page's boxes over the canvas (the
    controls, the status line, the legend where shown) and the axis labels the page says it drew."""
    h, cam, frame, shown, extra = canvas_and_frame(pg, """{
        boxes: ['panel', 'stats', 'legend'].map(id => {
          const el = document.getElementById(id), r = el.getBoundingClientRect();
          return {id, shown: getComputedStyle(el).display !== 'none' && r.width > 0 && r.height > 0,
                  x0: r.left, y0: r.top, x1: r.right, y1: r.bottom}; }).filter(b => b.shown),
        labels: a.labels}""")
    assert (cam["zoom"], cam["offX"], cam["offY"]) == (h["zoom"], h["offX"], h["offY"])
    assert frame.shape == shown.shape
    return np.any(shown != frame, axis=2), extra["boxes"], extra["labels"]


def assert_labels_clear_of_boxes(pg, names, name):
    """Every axis name is drawn (the canvas differs from the frame inside its box), no label lies over
    another, and nothing the page draws over the frame (labels, ticks) lies under the controls, the
    status line or the legend."""
    drawn, boxes, labels = label_report(pg)
    H, W = drawn.shape
    assert {b["id"] for b in boxes} >= {"panel", "stats"}
    for b in boxes:
        ys = slice(max(0, int(np.floor(b["y0"]))), min(H, int(np.ceil(b["y1"]))))
        xs = slice(max(0, int(np.floor(b["x0"]))), min(W, int(np.ceil(b["x1"]))))
        under = int(drawn[ys, xs].sum())
        if under:
            OUT_DIR.mkdir(parents=True, exist_ok=True)
            pg.screenshot(path=str(OUT_DIR / f"{name}-labels.png"))
        assert under == 0, f"{name}: {under} pixels of axis labels or ticks under #{b['id']} ({OUT_DIR})"
    # No label over another (a SPLOM's row names ran over its y tick labels at 640x400).
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            assert not (a["x0"] < b["x1"] and b["x0"] < a["x1"] and a["y0"] < b["y1"] and b["y0"] < a["y1"]), \
                f"{name}: the labels {a['text']!r} and {b['text']!r} overlap: {a} {b}"
    for n in names:
        mine = [l for l in labels if l["text"] == n]
        assert mine, f"{name}: no label {n!r} among {[l['text'] for l in labels]}"
        l = mine[0]
        ys = slice(max(0, int(l["y0"])), min(H, int(np.ceil(l["y1"]))))
        xs = slice(max(0, int(l["x0"])), min(W, int(np.ceil(l["x1"]))))
        assert drawn[ys, xs].sum() > 0, f"{name}: the label {n!r} is not drawn where the page says"
    return labels


@pytest.mark.parametrize("plot", ["scatter", "splom", "pcp"])
def test_axis_labels_stay_clear_of_the_controls_and_the_status_line(browser, plot):
    """At 1280x800 the SPLOM's 'day' lay under the status line and the PCP's last axis name and
    maximum under the controls; labels now move past the page's boxes, and back when the controls close."""
    args = {"scatter": PLOT_ARGS,
            "splom": ["--data", DATA, "--plot", "splom", "--columns", ",".join(COLUMNS_4)],
            "pcp": ["--data", DATA, "--plot", "pcp", "--columns", ",".join(COLUMNS_4)]}[plot]
    names = ["distance", "delay"] if plot == "scatter" else COLUMNS_4
    with serving(args, f"server-labels-{plot}-stderr.log") as url:
        for size in [(1280, 800), (640, 400)]:
            pg = browser.new_page(viewport={"width": size[0], "height": size[1]})
            try:
                pg.goto(url)
                pg.wait_for_function("() => window.amortile && window.amortile.frames > 0", timeout=CONVERGE_TIMEOUT_MS)
                wait_converged(pg)
                tag = f"{plot}-{size[0]}"
                open_labels = assert_labels_clear_of_boxes(pg, names, tag)
                if plot == "pcp":
                    pg.click("#toggle")   # the controls close to their title: the labels under them rise
                    closed_labels = assert_labels_clear_of_boxes(pg, names, tag + "-closed")
                    y_open = {l["text"]: l["y0"] for l in open_labels}
                    y_closed = {l["text"]: l["y0"] for l in closed_labels}
                    assert y_closed["distance"] < y_open["distance"]
                    assert y_closed["day"] == y_open["day"]
            finally:
                pg.close()
