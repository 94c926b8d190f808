#!/usr/bin/env python3
"""Amortile, Datashader and matplotlib side by side: the same data, view and size, interleaved in one
run. Per round and scene: one Datashader image (aggregate + eq_hist shade) from pandas (one core) and
from a Dask DataFrame of 2 partitions on the threaded scheduler (both cores, as Amortile uses them),
aggregation and shading timed apart, one Amortile native image
and one amortized cycle (a = 4, per-frame mean, the amortizer warmed up first) through bench_serve,
and (every --mpl-every rounds) one matplotlib Agg image. Medians and ratios; the aggregates compared with ours.

    python bench/peers.py --serve build/bench_serve [--data data/flights-3m.csv.gz] [--size 1920x1080]
                          [--rounds 3] [--scenes scatter,splom,pcp] [--out bench/results/peers]

Run it with a Python that has datashader 0.19 and matplotlib, e.g. a virtual environment:
    python3 -m venv peers-venv && peers-venv/bin/pip install 'datashader==0.19.*' matplotlib
Scenes (Amortile's bench layout, no margins): scatter distance x delay; SPLOM of day, hour, delay,
distance (pairs i < j in a 3 x 3 grid, each panel W/3 x H/3); PCP of the same four columns;
pcp-aa: the PCP with anti-aliased lines of width 1 (Datashader's line_width=1); scatter-disc: the
scatter with discs of diameter 3 (Datashader has no disc glyph: its nearest is the points' aggregate
spread by one pixel with a circle, tf.spread(px=1, shape="circle"), a different footprint, so that
scene's parity numbers compare unlike images).
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np
import pandas as pd

import dask
import dask.dataframe as dd
import datashader as ds
import datashader.transfer_functions as tf
import colorcet

try:   # matplotlib is optional (--no-mpl)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: E402
    from matplotlib.collections import LineCollection  # noqa: E402
except ImportError:
    matplotlib = None

COLUMNS = ["day", "hour", "delay", "distance"]


def f32_range(v):
    v = v[~np.isnan(v)]
    lo, hi = float(v.min()), float(v.max())
    return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)


class Serve:
    def __init__(self, exe, data, size):
        self.p = subprocess.Popen([exe, "--data", data, "--size", size], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, text=True)
        line = self.p.stdout.readline().strip()
        if not line.startswith("ready"):
            raise SystemExit("bench_serve: " + line)
        self.device = line.split("device=")[1].rsplit(" rows=", 1)[0]

    def run(self, plot, level, agg=""):
        self.p.stdin.write(f"{plot} {level} {agg}\n")
        self.p.stdin.flush()
        reply = self.p.stdout.readline().strip()
        if not reply.startswith("ms="):
            raise SystemExit("bench_serve: " + reply)
        kv = dict(x.split("=") for x in reply.split())
        return float(kv["ms"]), float(kv["raster_ms"])

    def close(self):
        self.p.stdin.write("quit\n")
        self.p.stdin.flush()
        self.p.wait()


# Amortile's plot string for bench_serve (PLOT[:size]) per scene.
SERVE_PLOT = {"scatter": "scatter", "splom": "splom", "pcp": "pcp", "pcp-aa": "pcp:1", "scatter-disc": "scatter:3"}


def ds_scatter(df, ranges, W, H, xc, yc):
    cvs = ds.Canvas(plot_width=W, plot_height=H, x_range=ranges[xc], y_range=ranges[yc])
    return np.asarray(cvs.points(df, xc, yc, agg=ds.count()).values[::-1])   # row 0 = top, as ours


def ds_splom(df, ranges, W, H):
    d = len(COLUMNS)
    g = d - 1
    cw, ch = W // g, H // g
    out = np.zeros((H, W), dtype=np.uint32)
    for i in range(d):
        for j in range(i + 1, d):
            a = ds_scatter(df, ranges, cw, ch, COLUMNS[i], COLUMNS[j])
            out[(j - 1) * ch:j * ch, i * cw:(i + 1) * cw] += a.astype(np.uint32)
    return out


def ds_pcp(dfn, W, H, line_width=0):
    cvs = ds.Canvas(plot_width=W, plot_height=H, x_range=(0, len(COLUMNS) - 1), y_range=(0, 1))
    kw = {"line_width": line_width} if line_width else {}
    agg = cvs.line(dfn, x=np.arange(len(COLUMNS), dtype=np.float64), y=COLUMNS, agg=ds.count(), axis=1, **kw)
    return np.asarray(agg.values[::-1])


def ds_aggregate(s, df, ranges, dfn, W, H):
    """Datashader's aggregate of scene s (row 0 = top). Its own spread for scatter-disc comes later."""
    if s in ("scatter", "scatter-disc"):
        return ds_scatter(df, ranges, W, H, "distance", "delay")
    if s == "splom":
        return ds_splom(df, ranges, W, H)
    return ds_pcp(dfn, W, H, 1 if s == "pcp-aa" else 0)


def ds_image(s, agg):
    import xarray as xr
    a = xr.DataArray(agg)
    if s == "scatter-disc":
        a = tf.spread(a, px=1, shape="circle", how="add")
    return tf.shade(a, cmap=colorcet.fire, how="eq_hist")


def mpl_image(kind, df, ranges, dfn, W, H):
    dpi = 100
    fig = plt.figure(figsize=(W / dpi, H / dpi), dpi=dpi)
    if kind in ("scatter", "scatter-disc"):
        ax = fig.add_axes([0, 0, 1, 1])
        # s is the marker's area in points^2 at 100 dpi (0.72 pt per pixel): a disc of 3 px is s = 4.7.
        ax.scatter(df["distance"].values, df["delay"].values, s=0.5 if kind == "scatter" else (3 * 0.72) ** 2,
                   alpha=0.05, linewidths=0, c="k")
        ax.set_xlim(*ranges["distance"])
        ax.set_ylim(*ranges["delay"])
    elif kind == "splom":
        d = len(COLUMNS)
        g = d - 1
        for i in range(d):
            for j in range(i + 1, d):
                ax = fig.add_axes([i / g, 1 - j / g, 1 / g, 1 / g])
                ax.scatter(df[COLUMNS[i]].values, df[COLUMNS[j]].values, s=0.5, alpha=0.05, linewidths=0, c="k")
                ax.set_xlim(*ranges[COLUMNS[i]])
                ax.set_ylim(*ranges[COLUMNS[j]])
                ax.set_axis_off()
    else:
        ax = fig.add_axes([0, 0, 1, 1])
        ys = dfn[COLUMNS].values
        xs = np.broadcast_to(np.arange(len(COLUMNS), dtype=np.float64), ys.shape)
        segs = np.stack([xs, ys], axis=-1)
        ax.add_collection(LineCollection(segs, linewidths=0.5 if kind == "pcp" else 0.72, alpha=0.02, colors="k",
                                         antialiased=kind == "pcp-aa"))
        ax.set_xlim(0, len(COLUMNS) - 1)
        ax.set_ylim(0, 1)
    for a in fig.axes:
        a.set_axis_off()
    fig.canvas.draw()
    buf = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    return buf


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--serve", required=True)
    ap.add_argument("--data", default="data/flights-3m.csv.gz")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenes", default="scatter,splom,pcp,pcp-aa,scatter-disc")
    ap.add_argument("--level", type=int, default=4)
    ap.add_argument("--mpl-every", type=int, default=1, help="matplotlib every N rounds (it is slow)")
    ap.add_argument("--no-mpl", action="store_true")
    ap.add_argument("--mpl-scenes", default=None, help="scenes drawn by matplotlib (default all)")
    ap.add_argument("--out", default="bench/results/peers")
    args = ap.parse_args()
    if matplotlib is None and not args.no_mpl:
        raise SystemExit("peers.py: matplotlib is not installed in this Python; install it or pass --no-mpl")
    os.makedirs(args.out, exist_ok=True)
    W, H = map(int, args.size.split("x"))

    t0 = time.time()
    df = pd.read_csv(args.data, usecols=COLUMNS)
    for c in COLUMNS:   # float32, as Amortile reads them
        df[c] = df[c].astype(np.float32)
    load_s = time.time() - t0
    ranges = {c: f32_range(df[c].values) for c in COLUMNS}
    # PCP: each axis normalised to its own range (Amortile maps each axis's range to the height).
    dfn = pd.DataFrame({c: (df[c].values.astype(np.float64) - ranges[c][0]) / (ranges[c][1] - ranges[c][0])
                        for c in COLUMNS})
    ddf = dd.from_pandas(df, npartitions=2)
    ddfn = dd.from_pandas(dfn, npartitions=2)
    serve = Serve(args.serve, args.data, args.size)
    print(f"{len(df)} rows; Amortile on {serve.device}; pandas load {load_s:.1f} s", file=sys.stderr)

    scenes = args.scenes.split(",")
    times = {s: {"datashader": [], "datashader_agg": [], "datashader_dask2": [], "datashader_dask2_agg": [],
                 "amortile": [], "amortile_raster": [], "amortile_amortized": [], "matplotlib": []} for s in scenes}
    def datashader(s, frame, nframe, key):
        t = time.perf_counter()
        agg = ds_aggregate(s, frame, ranges, nframe, W, H)
        t_agg = time.perf_counter() - t
        ds_image(s, agg)
        times[s][key].append((time.perf_counter() - t) * 1000)
        times[s][key + "_agg"].append(t_agg * 1000)
        return agg

    with dask.config.set(scheduler="threads", num_workers=2):
        # Warm-up: numba compiles Datashader's kernels on first use; Amortile builds its kernels, and
        # its amortizers their point buckets and history (kept, as in an interactive session).
        for s in scenes:
            serve.run(SERVE_PLOT[s], 1)
            serve.run(SERVE_PLOT[s], args.level)
            ds_aggregate(s, df, ranges, dfn, W, H)
            ds_aggregate(s, ddf, ranges, ddfn, W, H)
        aggs = {}
        for r in range(args.rounds):
            for s in scenes:
                aggs[s] = datashader(s, df, dfn, "datashader")
                agg2 = datashader(s, ddf, ddfn, "datashader_dask2")
                if not np.array_equal(agg2, aggs[s]):
                    print(f"{s}: Datashader's Dask aggregate differs from its pandas one in "
                          f"{int((agg2 != aggs[s]).sum())} pixels", file=sys.stderr)
                npy = os.path.join(args.out, f"amortile-{s}.npy")
                ms, raster_ms = serve.run(SERVE_PLOT[s], 1, npy if r == 0 else "")
                times[s]["amortile"].append(ms)
                times[s]["amortile_raster"].append(raster_ms)
                ms, _ = serve.run(SERVE_PLOT[s], args.level)
                times[s]["amortile_amortized"].append(ms)
                mpl_scenes = args.mpl_scenes.split(",") if args.mpl_scenes else scenes
                if not args.no_mpl and s in mpl_scenes and r % args.mpl_every == 0:
                    t = time.perf_counter()
                    mpl_image(s, df, ranges, dfn, W, H)
                    times[s]["matplotlib"].append((time.perf_counter() - t) * 1000)
                print(f"round {r}: {s}: " + ", ".join(f"{k} {v[-1]:.0f} ms" for k, v in times[s].items() if v),
                      file=sys.stderr)
    serve.close()

    result = {"device": serve.device, "host": platform.processor() or platform.machine(), "rows": len(df),
              "size": args.size, "rounds": args.rounds, "level": args.level,
              "versions": {"datashader": ds.__version__, "dask": dask.__version__, "matplotlib": matplotlib.__version__ if matplotlib else None,
                           "numpy": np.__version__, "pandas": pd.__version__}, "scenes": {}}
    for s in scenes:
        med = {k: statistics.median(v) for k, v in times[s].items() if v}
        ours = np.load(os.path.join(args.out, f"amortile-{s}.npy")).astype(np.float64)
        theirs = np.nan_to_num(aggs[s].astype(np.float64))   # line_width > 0 aggregates hold NaN where empty
        diff = np.abs(ours - theirs)
        parity = {"pixels_differing": int((diff > 0).sum()), "pixels": int(diff.size),
                  "sum_ours": float(ours.sum()), "sum_datashader": float(theirs.sum()),
                  "abs_diff_sum": float(diff.sum()),
                  "correlation": float(np.corrcoef(ours.ravel(), theirs.ravel())[0, 1])}
        # The aims are judged against the faster of Datashader's two runs (pandas, Dask on 2 cores).
        ds_best = min(med["datashader"], med["datashader_dask2"])
        ds_best_agg = min(med["datashader_agg"], med["datashader_dask2_agg"])
        result["scenes"][s] = {"median_ms": med, "all_ms": times[s], "parity": parity,
                               "datashader_best_ms": ds_best, "datashader_best_agg_ms": ds_best_agg,
                               "ratio_datashader_to_native": ds_best / med["amortile"],
                               "ratio_datashader_agg_to_native_raster": ds_best_agg / med["amortile_raster"],
                               "ratio_datashader_to_amortized": ds_best / med["amortile_amortized"],
                               "ratio_matplotlib_to_native": (med["matplotlib"] / med["amortile"]) if "matplotlib" in med else None}
        print(f"{s}: " + ", ".join(f"{k} {v:.0f} ms" for k, v in med.items()) +
              f"; Datashader/Amortile {result['scenes'][s]['ratio_datashader_to_native']:.2f}x native, "
              f"{result['scenes'][s]['ratio_datashader_to_amortized']:.2f}x amortized a={args.level}; "
              f"aggregate: {parity['pixels_differing']} of {parity['pixels']} pixels differ")
    with open(os.path.join(args.out, "peers.json"), "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
