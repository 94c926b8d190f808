"""`amortile serve` without a browser: a real server process and real WebSocket clients on 127.0.0.1.

Frames must arrive in order, never show a camera older than one already shown, merge camera
messages that arrive while a frame renders, keep clients apart, and not let a client that stops
reading slow another. Bad input gets its error and the server serves on. The converged still is the
native render of the same view, every pixel (against `amortile render` of a camera path).
"""
import asyncio
import ctypes
import errno
import json
import os
import socket
import struct
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import websockets
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
AMORTILE = os.environ.get("AMORTILE", str(ROOT / "build" / "amortile"))
DATA = str(ROOT / "data" / "flights-100k.csv")
SCATTER = ["--data", DATA, "--plot", "scatter", "--x", "distance", "--y", "delay"]
HANG = 120  # seconds: a guard against hangs, not a measure of speed


class Server:
    def __init__(self, args):
        self.proc = subprocess.Popen([AMORTILE, "serve", *args, "--port", "0", "--quiet"], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line.startswith("open http://"):
            self.proc.kill()
            raise RuntimeError("server did not start: " + line + self.proc.stderr.read())
        self.url = line.split()[1]
        self.port = int(self.url.rstrip("/").rsplit(":", 1)[1])
        self.ws = f"ws://127.0.0.1:{self.port}/ws"

    def rss_kib(self):
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise RuntimeError("no VmRSS")

    def alive(self):
        return self.proc.poll() is None

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture(scope="module")
def server():
    s = Server([*SCATTER, "--amort", "4", "--encoding", "raw"])
    yield s
    s.stop()


def header(m):
    magic, seq, w, h, level, flags = struct.unpack_from("<6I", m, 0)
    zoom, ox, oy = struct.unpack_from("<3d", m, 24)
    last_id, axes_bytes = struct.unpack_from("<2I", m, 56)
    assert magic == 0x31544D41
    axes = json.loads(m[64:64 + axes_bytes])["axes"]
    return dict(seq=seq, w=w, h=h, level=level, converged=bool(flags & 1), encoding=flags >> 8 & 0xFF,
                zoom=zoom, ox=ox, oy=oy, last_id=last_id, axes=axes, body=64 + axes_bytes)


def rgba(m, h):
    if h["encoding"] == 0:
        return np.frombuffer(m, np.uint8, offset=h["body"]).reshape(h["h"], h["w"], 4)
    import io
    return np.asarray(Image.open(io.BytesIO(m[h["body"]:])).convert("RGBA"))


class View:
    """One client: sends, receives frames (acknowledging them unless told not to), keeps errors."""

    def __init__(self, ws, ack=True):
        self.ws, self.ack, self.frames, self.errors, self.scenes = ws, ack, [], [], []

    async def send(self, **m):
        await self.ws.send(json.dumps(m))

    async def next(self, timeout=HANG):
        while True:
            m = await asyncio.wait_for(self.ws.recv(), timeout)
            if isinstance(m, str):
                j = json.loads(m)
                (self.errors if j["t"] == "error" else self.scenes).append(j)
                if j["t"] == "error":
                    return j
                continue
            h = header(m)
            self.frames.append((h, m))
            if self.ack:
                try:
                    await self.send(t="ack", seq=h["seq"])
                except websockets.ConnectionClosed:
                    pass   # the server closed after what is still queued here (an error it sent): read on
            return h

    async def error(self, containing=""):
        while True:
            h = await self.next()
            if h.get("t") == "error" and containing in h["message"]:
                return h["message"]

    async def converged(self, last_id=None):
        while True:
            h = await self.next()
            if isinstance(h, dict) and h.get("t") == "error":
                continue
            if h["converged"] and (last_id is None or h["last_id"] == last_id):
                return h


async def opened(ws, w, h):
    """A view of w x h on the connection, its first frame received."""
    v = View(ws)
    await v.send(t="hello", w=w, h=h)
    await v.next()
    return v


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, HANG * 2))


def native(tmp_path, w, h, path):
    """`amortile render` of the same view: the camera path's last frame at level 1."""
    cam = tmp_path / "path.json"
    cam.write_text(json.dumps(path))
    out = tmp_path / "native.png"
    r = subprocess.run([AMORTILE, "render", *SCATTER, "--size", f"{w}x{h}", "--amort", "1", "--camera-path", str(cam),
                        "--out", str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return np.asarray(Image.open(out).convert("RGBA"))


def test_page_and_only_the_page_is_served(server):
    page = urllib.request.urlopen(server.url).read().decode()
    assert "<canvas" in page and "/ws" in page
    for path in ["etc/passwd", "../../etc/passwd", "index.html", "data/flights-100k.csv", "ws"]:
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(server.url + path)
        assert e.value.code == 404, path


def server_tcp_nodelay(pid):
    """TCP_NODELAY of each of the server's connected TCP sockets, by peer address: the server's own
    descriptors, duplicated into this process with pidfd_getfd (Linux >= 5.6, same user)."""
    libc = ctypes.CDLL(None, use_errno=True)
    pidfd_getfd = 438  # the syscall's number on every Linux architecture
    pidfd = os.pidfd_open(pid)
    found = {}
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                if not os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:"):
                    continue
            except OSError:
                continue  # closed meanwhile
            local = libc.syscall(pidfd_getfd, pidfd, int(fd), 0)
            if local < 0:
                err = ctypes.get_errno()
                if err == errno.EBADF:
                    continue
                raise OSError(err, "pidfd_getfd: " + os.strerror(err))
            s = socket.socket(fileno=local)
            try:
                if s.family == socket.AF_INET and s.type == socket.SOCK_STREAM:
                    try:
                        found[s.getpeername()] = s.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
                    except OSError:
                        pass  # the listener: no peer
            finally:
                s.close()
    finally:
        os.close(pidfd)
    return found


def test_frames_are_not_held_back_by_nagles_algorithm(server):
    # With Nagle's algorithm a small frame waits for the client's delayed ACK of the one before
    # (measured: pans of a 2-row table 56 ms a frame, 12-18 ms without it). The server's socket of this
    # connection, read from the server process itself, has TCP_NODELAY set.
    async def go():
        async with websockets.connect(server.ws, max_size=None) as ws:
            await opened(ws, 64, 48)
            return server_tcp_nodelay(server.proc.pid), ws.local_address[:2]
    found, me = run(go())
    assert me in found, (me, found)
    assert found[me] != 0


def test_pans_merge_frames_in_order_and_the_still_is_the_native_render(server, tmp_path):
    async def go():
        async with websockets.connect(server.ws, max_size=None) as ws:
            v = await opened(ws, 240, 150)
            # 60 camera messages at once: merged into far fewer frames; the cameras shown never go back.
            for i in range(1, 61):
                await v.send(t="pan", dx=1, dy=-1 if i % 2 else 0, id=i)
            last = await v.converged(last_id=60)
            return v, last
    v, last = run(go())
    seqs = [h["seq"] for h, _ in v.frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    ids = [h["last_id"] for h, _ in v.frames]
    assert ids == sorted(ids)
    assert (last["ox"], last["oy"]) == (60.0, -30.0)
    moving = [h for h, _ in v.frames if 0 < h["last_id"] < 60]
    assert len(moving) < 59  # messages that arrived while a frame rendered were merged
    got = rgba(v.frames[-1][1], last)
    want = native(tmp_path, 240, 150, [{"frames": 1, "pan_px": [60, -30]}])
    assert got.shape == want.shape
    assert int((got != want).any(axis=2).sum()) == 0


def test_auto_encoding_sends_the_lossless_still_only_once_the_camera_rests(tmp_path):
    """At level 1 every frame is exact, sent as JPEG while the camera moves; the PNG still waits until
    the camera has rested 120 ms (it used to follow every moving frame at once, and its encoding held
    up the next step of a drag). A still that arrives sooner than that after the client's last camera
    message is a failure; the one after the drag is the native render, every pixel."""
    s = Server([*SCATTER, "--amort", "1", "--encoding", "auto"])
    try:
        async def go():
            async with websockets.connect(s.ws, max_size=None) as ws:
                v = await opened(ws, 240, 150)
                early = []
                for i in range(1, 13):   # a drag: each pan as soon as the last one is shown
                    await v.send(t="pan", dx=2, dy=1, id=i)
                    sent = time.monotonic()
                    while True:
                        h = await v.next()
                        if h["converged"] and time.monotonic() - sent < 0.12:
                            early.append((i, h["last_id"], time.monotonic() - sent))
                        if h["last_id"] == i and h["encoding"] == 2:
                            break
                assert not h["converged"]   # exact, but lossy: not flagged converged
                still = await v.converged(last_id=12)
                waited = time.monotonic() - sent
                return v, early, still, waited
        v, early, still, waited = run(go())
        assert early == []
        assert waited >= 0.12
        assert still["encoding"] == 1 and (still["ox"], still["oy"]) == (24.0, 12.0)
        want = native(tmp_path, 240, 150, [{"frames": 1, "pan_px": [24, 12]}])
        assert int((rgba(v.frames[-1][1], still) != want).any(axis=2).sum()) == 0
    finally:
        s.stop()


def test_zoom_about_a_pixel_converges_to_the_native_render(server, tmp_path):
    async def go():
        async with websockets.connect(server.ws, max_size=None) as ws:
            v = await opened(ws, 200, 120)
            await v.send(t="zoom", f=1.25, x=50, y=30, id=1)
            await v.send(t="zoom", f=1.25, x=50, y=30, id=2)
            return v, await v.converged(last_id=2)
    v, last = run(go())
    assert last["zoom"] == pytest.approx(1.5625, abs=0)
    assert (last["ox"], last["oy"]) == pytest.approx(((1 - 1.5625) * 50, (1 - 1.5625) * 30), abs=1e-12)
    want = native(tmp_path, 200, 120, [{"frames": 2, "zoom": 1.25, "about_px": [50, 30]}])
    assert int((rgba(v.frames[-1][1], last) != want).any(axis=2).sum()) == 0


def test_every_frame_carries_its_cameras_ticks(server):
    """The ticks of a frame lie where the protocol's mapping puts their values for that frame's camera."""
    async def go():
        async with websockets.connect(server.ws, max_size=None) as ws:
            v = await opened(ws, 300, 200)
            await v.send(t="pan", dx=37, dy=-11, id=1)
            await v.send(t="zoom", f=3.0, x=120, y=80, id=2)
            return v, await v.converged(last_id=2)
    v, last = run(go())
    rest = {a["dir"]: a for a in v.scenes[0]["axes"]}
    assert (last["zoom"], last["ox"], last["oy"]) == (3.0, 3 * (37 - 120) + 120, 3 * (-11 - 80) + 80)
    checked = 0
    for h, _ in v.frames:
        assert [a["dir"] for a in h["axes"]] == ["x", "y"]
        for a in h["axes"]:
            r = rest[a["dir"]]
            assert a["name"] == r["column"]
            z, off = h["zoom"], h["ox"] if a["dir"] == "x" else h["oy"]
            assert len(a["ticks"]) >= 2
            for pos, text in a["ticks"]:
                value = float(text)
                frac = (value - r["lo"]) / (r["hi"] - r["lo"]) if a["dir"] == "x" else (r["hi"] - value) / (r["hi"] - r["lo"])
                # Cells are re-laid at whole pixels under zoom: within a pixel of the continuous map.
                assert abs(pos - (z * (r["pix0"] + frac * r["n"]) + off)) <= 1.0 + 1e-9, (a["dir"], text, pos)
                assert -0.5 <= pos <= (300 if a["dir"] == "x" else 200) + 0.5
                checked += 1
    assert checked > 10
    # The zoomed frame's ticks are finer than the resting frame's.
    steps = lambda h: abs(float(h["axes"][0]["ticks"][1][1]) - float(h["axes"][0]["ticks"][0][1]))
    assert steps(last) < steps(v.frames[0][0])


def test_two_clients_cameras_never_mix(server):
    async def go():
        async with websockets.connect(server.ws, max_size=None) as a, websockets.connect(server.ws, max_size=None) as b:
            va, vb = View(a), View(b)
            await va.send(t="hello", w=160, h=100)
            await vb.send(t="hello", w=180, h=90)
            await va.next(), await vb.next()
            for i in range(1, 21):
                await va.send(t="pan", dx=3, dy=0, id=i)
                await vb.send(t="pan", dx=0, dy=2, id=i)
            return va, vb, await va.converged(20), await vb.converged(20)
    va, vb, la, lb = run(go())
    assert all(h["oy"] == 0 and h["w"] == 160 for h, _ in va.frames)
    assert all(h["ox"] == 0 and h["w"] == 180 for h, _ in vb.frames)
    assert (la["ox"], lb["oy"]) == (60.0, 40.0)


def test_a_client_that_stops_reading_does_not_stop_another(server):
    async def go():
        async with websockets.connect(server.ws, max_size=None) as slow, websockets.connect(server.ws, max_size=None) as fast:
            vs, vf = View(slow, ack=False), View(fast)
            await vs.send(t="hello", w=400, h=300)
            await vs.send(t="pan", dx=1, dy=1, id=1)   # it wants frames but never acknowledges them
            await vf.send(t="hello", w=160, h=100)
            await vf.next()
            for k in range(1, 6):   # five pans, each to its exact still, while the slow one waits
                await vf.send(t="pan", dx=2, dy=1, id=k)
                await vf.converged(k)
            received = 0
            try:
                while True:
                    m = await asyncio.wait_for(slow.recv(), 2)
                    received += isinstance(m, bytes)
            except asyncio.TimeoutError:
                pass
            return vf, received
    vf, slow_frames = run(go())
    assert sum(h["converged"] for h, _ in vf.frames) >= 5
    assert 1 <= slow_frames <= 2   # at most two frames in flight without acknowledgement


def test_bad_input_gets_its_error_and_the_server_serves_on(server):
    async def go():
        said = {}
        async with websockets.connect(server.ws, max_size=None) as ws:
            v = View(ws)
            await v.send(t="hello", w=100000, h=100000)
            said["huge"] = await v.error()
            await v.send(t="hello", w=120, h=80)
            await v.next()
            await v.send(t="zoom", f=0, x=1, y=1, id=1)
            said["zoom0"] = await v.error()
            await ws.send('{"t": "pan", "dx": "NaN", "dy": 0}')
            said["nan"] = await v.error()
            await v.send(t="teleport")
            said["unknown"] = await v.error()
            for i in range(2, 5):   # each step valid, the third past a zoom of 1e6
                await v.send(t="zoom", f=1e3, x=0, y=0, id=i)
            said["far"] = await v.error()
            await ws.send("{not json")
            said["malformed"] = await v.error("malformed")
            with pytest.raises(websockets.ConnectionClosed):
                while True:   # frames already on their way, then the close
                    await v.next(10)
        async with websockets.connect(server.ws, max_size=None) as ws:
            with pytest.raises(websockets.ConnectionClosed) as e:   # closed while it is still being sent, or after
                await ws.send("x" * (100 * 1024 * 1024))   # 100 MB
                await asyncio.wait_for(ws.recv(), HANG)
            said["big"] = e.value.rcvd.code if e.value.rcvd else None
        # A client that vanishes mid-frame: a large view, no goodbye.
        ws = await websockets.connect(server.ws, max_size=None)
        await ws.send(json.dumps({"t": "hello", "w": 1600, "h": 1000}))
        ws.transport.abort()
        async with websockets.connect(server.ws, max_size=None) as ws:
            v = View(ws)
            await v.send(t="hello", w=90, h=60)
            said["after"] = await v.converged()
        return said
    said = run(go())
    assert "100000x100000" in said["huge"] and "1..4096" in said["huge"]
    assert "zoom" in said["zoom0"] and "not 0" in said["zoom0"]
    assert "dx" in said["nan"]
    assert "unknown message type" in said["unknown"]
    assert "camera refused" in said["far"]
    assert "malformed" in said["malformed"]
    assert said["big"] == 1009   # message too big
    assert said["after"]["converged"]
    assert server.alive()


def test_color_by_is_served_with_its_legend_and_converges_to_the_native_render(tmp_path):
    """--color-by: the scene names each category's colour, as `render --color-by` reports it, and a
    panned and zoomed view converges to `render --color-by` of that camera, every pixel."""
    iris = ["--data", str(ROOT / "data" / "iris.csv"), "--plot", "splom", "--columns",
            "sepal_length,petal_length,petal_width", "--point-size", "3", "--color-by", "species"]
    s = Server([*iris, "--amort", "3", "--encoding", "raw"])
    try:
        async def go():
            async with websockets.connect(s.ws, max_size=None) as ws:
                v = await opened(ws, 180, 120)
                await v.send(t="pan", dx=7, dy=-4, id=1)
                await v.send(t="zoom", f=1.5, x=40, y=50, id=2)
                return v, await v.converged(last_id=2)
        v, last = run(go())
    finally:
        s.stop()
    scene = v.scenes[0]
    assert scene["color_by"] == "species"
    summary = subprocess.run([AMORTILE, "render", *iris, "--size", "180x120", "--out", str(tmp_path / "n.png")],
                             cwd=ROOT, capture_output=True, text=True)
    assert summary.returncode == 0, summary.stderr
    said = {n: c for n, c in (e.split(" ") for e in summary.stderr.strip().split("species: ")[1].split(", "))}
    assert {e["name"]: e["color"] for e in scene["legend"]} == said
    assert [e["name"] for e in scene["legend"]] == ["setosa", "versicolor", "virginica"]
    cam = tmp_path / "path.json"
    cam.write_text(json.dumps([{"frames": 1, "pan_px": [7, -4]}, {"frames": 1, "zoom": 1.5, "about_px": [40, 50]}]))
    out = tmp_path / "native.png"
    r = subprocess.run([AMORTILE, "render", *iris, "--size", "180x120", "--amort", "1", "--camera-path", str(cam),
                        "--out", str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    want = np.asarray(Image.open(out).convert("RGBA"))
    got = rgba(v.frames[-1][1], last)
    assert int((want[..., 3] > 0).sum()) > 100
    # each category's colour is where that category alone lands
    seen = {"#%02x%02x%02x" % tuple(p) for p in want.reshape(-1, 4)[want.reshape(-1, 4)[:, 3] > 0][:, :3].tolist()}
    assert set(said.values()) <= seen
    assert int((got != want).any(axis=2).sum()) == 0


def test_port_in_use_and_help():
    s = Server([*SCATTER, "--amort", "2"])
    try:
        r = subprocess.run([AMORTILE, "serve", *SCATTER, "--port", str(s.port)], cwd=ROOT, capture_output=True,
                           text=True, timeout=HANG)
        assert r.returncode == 1
        assert f"port {s.port} on 127.0.0.1 is in use" in r.stderr and "--port 0" in r.stderr
    finally:
        s.stop()
    h = subprocess.run([AMORTILE, "serve", "--help"], capture_output=True, text=True)
    assert h.returncode == 0 and "--port" in h.stdout and "--bind" in h.stdout
    bad = subprocess.run([AMORTILE, "serve", *SCATTER, "--bind", "localhost:80"], capture_output=True, text=True)
    assert bad.returncode == 1 and "--bind 'localhost:80' is not an IP address" in bad.stderr


def test_eight_clients_pan_and_zoom_then_leave_and_memory_returns():
    """The load test: 8 clients panning and zooming on loopback (AMORTILE_LOAD_SECONDS, default 60),
    then leaving; every client's frames in order, no crash, resident memory back within 5% of idle
    (after a first 3 s of the same load)."""
    seconds = float(os.environ.get("AMORTILE_LOAD_SECONDS", "60"))
    s = Server([*SCATTER, "--amort", "auto", "--target-fps", "20", "--encoding", "auto"])
    try:
        async def client(k, seconds):
            async with websockets.connect(s.ws, max_size=None) as ws:
                v = View(ws)
                await v.send(t="hello", w=320 + 16 * k, h=200)
                await v.next()
                end, i = time.monotonic() + seconds, 0
                while time.monotonic() < end:
                    i += 1
                    if i % 5 == 0:
                        await v.send(t="zoom", f=1.05 if i % 10 else 1 / 1.05, x=100, y=80, id=i)
                    else:
                        await v.send(t="pan", dx=(k % 3) - 1 or 1, dy=1 if i % 2 else -1, id=i)
                    await v.next()
                return v

        async def all_clients(seconds):
            return await asyncio.gather(*(client(k, seconds) for k in range(8)))
        # The same load for 3 s first: what the server keeps once it has served 8 views (the pass's
        # buffers grown to the largest, the allocator's arenas of its threads; 1-17 MB of RSS here,
        # which varied from run to run) is idle. A leak per frame or per view grows past it again.
        run(all_clients(3.0))
        time.sleep(1.0)
        idle = s.rss_kib()
        views = run(all_clients(seconds))
        for v in views:
            seqs = [h["seq"] for h, _ in v.frames]
            assert seqs == sorted(seqs) and len(seqs) > 10
            assert not v.errors
        time.sleep(2.0)
        assert s.alive()
        after = s.rss_kib()
        print(f"resident memory: idle {idle} KiB, after 8 clients {after} KiB ({100.0 * (after - idle) / idle:+.2f}%)")
        assert after <= idle * 1.05
    finally:
        s.stop()
