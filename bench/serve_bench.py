#!/usr/bin/env python3
"""`amortile serve` end to end on loopback: a scripted exploration per configuration (plot, size,
level, encoding, clients), closed loop as a page drives it: each client sends a pan or a zoom, waits
for the first frame that shows it and acknowledges every frame; then the camera rests until the exact
still arrives. Reported per configuration: frames per second delivered while moving, the time from a
camera message to the first frame that shows it (median and 95th percentile), the time from the last
input to the exact still, and bytes per frame (moving, and the still). As an anchor, the same views
re-rendered from scratch the way the usual Python stack does after each zoom: Datashader's aggregation
plus eq_hist shading of each view, timed in the same run (when datashader is importable).

    python bench/serve_bench.py [--amortile build/amortile] [--data data/flights-3m.csv.gz]
        [--plots pcp,splom] [--sizes 1280x720,1920x1080] [--levels 1,4,auto] [--clients 1,4]
        [--encodings auto] [--steps 16] [--out bench/results/serve]
"""
import argparse
import asyncio
import json
import os
import platform
import statistics
import struct
import subprocess
import time
from pathlib import Path

import websockets

COLUMNS = ["day", "hour", "delay", "distance"]
ROOT = Path(__file__).resolve().parents[1]


def start(amortile, data, plot, level, encoding):
    cols = ["--x", "distance", "--y", "delay"] if plot == "scatter" else ["--columns", ",".join(COLUMNS)]
    args = [amortile, "serve", "--data", data, "--plot", plot, *cols, "--margin", "0",
            "--port", "0", "--encoding", encoding, "--quiet"]
    args += ["--amort", "auto", "--target-fps", "10"] if level == "auto" else ["--amort", str(level)]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if not line.startswith("open http://"):
        raise RuntimeError(line + proc.stderr.read())
    port = int(line.split()[1].rstrip("/").rsplit(":", 1)[1])
    return proc, f"ws://127.0.0.1:{port}/ws"


def parse(m):
    seq, w, h, level, flags = struct.unpack_from("<5I", m, 4)
    (last_id,) = struct.unpack_from("<I", m, 56)
    return seq, level, bool(flags & 1), last_id


def camera(m):
    return struct.unpack_from("<3d", m, 24)


async def shown(ws, i):
    """Receives (acknowledging each frame) until a frame shows camera message i; returns its bytes."""
    while True:
        m = await ws.recv()
        if isinstance(m, bytes):
            seq, level, conv, last_id = parse(m)
            await ws.send(json.dumps({"t": "ack", "seq": seq}))
            if last_id >= i:
                return len(m)


async def explore(url, w, h, steps, k):
    """One client's exploration: steps camera messages (pans, every fourth a zoom), each waited for."""
    # repeats: frames while moving that show the camera of the frame before (a lossless still of a
    # camera the client has already left: the server sent them at once until December 25).
    out = dict(latency=[], moving_bytes=[], moving_frames=0, repeats=0, still_ms=None, still_bytes=None, levels=[])
    shown = [None]
    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"t": "hello", "w": w, "h": h}))

        async def frame():
            while True:
                m = await asyncio.wait_for(ws.recv(), 600)
                if isinstance(m, bytes):
                    seq, level, conv, last_id = parse(m)
                    await ws.send(json.dumps({"t": "ack", "seq": seq}))
                    repeat = camera(m) == shown[0]
                    shown[0] = camera(m)
                    return len(m), level, conv, last_id, repeat

        await frame()
        t_move = time.perf_counter()
        conv = False
        for i in range(1, steps + 1):
            if i % 4 == 0:
                msg = {"t": "zoom", "f": 1.1 if (i // 4) % 2 else 1 / 1.1, "x": w / 2 + 10 * k, "y": h / 2, "id": i}
            else:
                msg = {"t": "pan", "dx": 7 if k % 2 == 0 else -7, "dy": 3, "id": i}
            t0 = time.perf_counter()
            await ws.send(json.dumps(msg))
            while True:
                size, level, conv, last_id, repeat = await frame()
                out["moving_frames"] += 1
                out["repeats"] += repeat
                out["moving_bytes"].append(size)
                out["levels"].append(level)
                if last_id >= i:
                    out["latency"].append((time.perf_counter() - t0) * 1e3)
                    break
        out["moving_s"] = time.perf_counter() - t_move
        # From the last input (t0) to the exact still: the frame that showed it may be exact already
        # (native frames are), else the camera rests until one is.
        while not conv:
            size, level, conv, last_id, _ = await frame()
        out["still_ms"] = (time.perf_counter() - t0) * 1e3
        out["still_bytes"] = size
    return out


def p95(v):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(0.95 * (len(v) - 1))))]


def datashader_anchor(data, plot, w, h, views):
    """Datashader's aggregation + eq_hist shade of each view from scratch, medians (ms)."""
    try:
        import datashader as ds
        import datashader.transfer_functions as tf
        import numpy as np
        import pandas as pd
    except ImportError:
        return None
    df = pd.read_csv(ROOT / data, usecols=COLUMNS).astype("float32")
    times = []
    lo = {c: float(df[c].min()) for c in COLUMNS}
    hi = {c: float(df[c].max()) for c in COLUMNS}
    if not views:
        return None
    for zoom in views:
        t0 = time.perf_counter()
        if plot == "splom":
            for i in range(len(COLUMNS)):
                for j in range(i + 1, len(COLUMNS)):
                    a, b = COLUMNS[i], COLUMNS[j]
                    xr = (lo[a], lo[a] + (hi[a] - lo[a]) / zoom)
                    yr = (lo[b], lo[b] + (hi[b] - lo[b]) / zoom)
                    cv = ds.Canvas(plot_width=w // 3, plot_height=h // 3, x_range=xr, y_range=yr)
                    tf.shade(cv.points(df, a, b), how="eq_hist")
        elif plot == "scatter":
            a, b = "distance", "delay"
            cv = ds.Canvas(plot_width=w, plot_height=h, x_range=(lo[a], lo[a] + (hi[a] - lo[a]) / zoom),
                           y_range=(lo[b], lo[b] + (hi[b] - lo[b]) / zoom))
            tf.shade(cv.points(df, a, b), how="eq_hist")
        else:
            norm = pd.DataFrame({c: (df[c] - lo[c]) / (hi[c] - lo[c]) for c in COLUMNS})
            cv = ds.Canvas(plot_width=w, plot_height=h, x_range=(0, (len(COLUMNS) - 1) / zoom), y_range=(0, 1 / zoom))
            tf.shade(cv.line(norm, x=np.arange(len(COLUMNS), dtype=np.float64), y=COLUMNS, axis=1, agg=ds.count()), how="eq_hist")
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--amortile", default=str(ROOT / "build" / "amortile"))
    ap.add_argument("--data", default="data/flights-3m.csv.gz")
    ap.add_argument("--plots", default="pcp,splom")
    ap.add_argument("--sizes", default="1280x720,1920x1080")
    ap.add_argument("--levels", default="1,4,auto")
    ap.add_argument("--clients", default="1,4")
    ap.add_argument("--encodings", default="auto")
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--anchor-views", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "serve"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    device = subprocess.run([a.amortile, "devices"], capture_output=True, text=True).stdout.strip()
    results, anchors = [], []

    def save():   # after every configuration, so that a long run keeps what it measured
        with open(os.path.join(a.out, "serve_bench.json"), "w") as f:
            json.dump(dict(device=device, machine=platform.processor() or platform.machine(), data=a.data,
                           steps=a.steps, results=results, datashader=anchors), f, indent=2)
    for plot in a.plots.split(","):
        for level in a.levels.split(","):
            for enc in a.encodings.split(","):
                proc, url = start(a.amortile, a.data, plot, level, enc)
                try:
                    for size in a.sizes.split(","):
                        w, h = map(int, size.split("x"))
                        for n in map(int, a.clients.split(",")):
                            async def run():
                                return await asyncio.gather(*(explore(url, w, h, a.steps, k) for k in range(n)))
                            per = asyncio.run(run())
                            lat = [x for c in per for x in c["latency"]]
                            r = dict(plot=plot, size=size, level=level, encoding=enc, clients=n,
                                     fps_per_client=statistics.mean(c["moving_frames"] / c["moving_s"] for c in per),
                                     new_camera_fps_per_client=statistics.mean(
                                         (c["moving_frames"] - c["repeats"]) / c["moving_s"] for c in per),
                                     latency_median_ms=statistics.median(lat), latency_p95_ms=p95(lat),
                                     still_after_rest_ms=statistics.median(c["still_ms"] for c in per),
                                     moving_bytes_per_frame=statistics.mean(x for c in per for x in c["moving_bytes"]),
                                     still_bytes=statistics.mean(c["still_bytes"] for c in per),
                                     levels_seen=sorted(set(x for c in per for x in c["levels"])))
                            results.append(r)
                            save()
                            print(f"{plot:5} {size:9} level {level:4} {enc:4} clients {n}: "
                                  f"{r['fps_per_client']:5.1f} fps/client ({r['new_camera_fps_per_client']:5.1f} of new cameras), latency {r['latency_median_ms']:7.1f} ms "
                                  f"(p95 {r['latency_p95_ms']:7.1f}), exact still {r['still_after_rest_ms']:7.1f} ms "
                                  f"after rest, {r['moving_bytes_per_frame'] / 1024:7.1f} KiB/frame moving, "
                                  f"still {r['still_bytes'] / 1024:7.1f} KiB, levels {r['levels_seen']}", flush=True)
                finally:
                    proc.terminate()
                    proc.wait()
    for plot in a.plots.split(","):
        for size in a.sizes.split(","):
            w, h = map(int, size.split("x"))
            ms = datashader_anchor(a.data, plot, w, h, [1.1 ** k for k in range(a.anchor_views)])
            if ms is not None:
                anchors.append(dict(plot=plot, size=size, datashader_view_ms=ms))
                save()
                print(f"{plot:5} {size:9} Datashader aggregation + eq_hist shade per view: {ms:7.1f} ms", flush=True)
    save()


if __name__ == "__main__":
    main()
