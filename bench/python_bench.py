"""From Python, warm, in one run: amortile against Datashader on the same DataFrame (flights-3m) for
the scatter (distance x delay), the SPLOM of day, hour, delay, distance (Datashader: one canvas per
panel, the panels' sizes) and the PCP of the same columns (Datashader: Canvas.line(axis=1) on one y
range), at --size; aggregation alone, and aggregation plus shading (each library's own eq_hist).
Variants interleaved per round; medians; the first call of each (amortile: the kernels' build) apart.

    PYTHONPATH=build/python .venv/bin/python bench/python_bench.py [--size 1920x1080] [--rounds 5]
        [--scenes scatter,splom,pcp]
"""
import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import amortile
import datashader as ds
import datashader.transfer_functions as tf

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(ROOT / "data" / "flights-3m.csv.gz"))
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--scenes", default="scatter,splom,pcp", help="of scatter, splom, pcp")
    ap.add_argument("--out", default=None, help="a JSON file for the results")
    a = ap.parse_args()
    scenes = a.scenes.split(",")
    if not scenes or any(s not in ("scatter", "splom", "pcp") for s in scenes):
        ap.error(f"--scenes {a.scenes}: not a list of scatter, splom, pcp")
    W, H = map(int, a.size.split("x"))
    cols = ["day", "hour", "delay", "distance"]
    df = pd.read_csv(a.data)
    df[cols] = df[cols].astype("float64")   # Datashader's line wants one dtype
    lo, hi = float(df[cols].min().min()), float(df[cols].max().max())
    g = len(cols) - 1
    pw, ph = W // g - 16, H // g - 16        # a SPLOM panel: its grid cell less amortile's margins

    def at_scatter():
        return amortile.Canvas(plot_width=W, plot_height=H).points(df, "distance", "delay")

    def ds_scatter():
        return ds.Canvas(plot_width=W, plot_height=H).points(df, "distance", "delay", agg=ds.count())

    def at_splom():
        return amortile.Canvas(plot_width=W, plot_height=H).splom(df, cols)

    def ds_splom():
        return [ds.Canvas(plot_width=pw, plot_height=ph).points(df, cols[i], cols[j], agg=ds.count())
                for i in range(len(cols)) for j in range(i + 1, len(cols))]

    def at_pcp():
        return amortile.Canvas(plot_width=W, plot_height=H, y_range=(lo, hi)).line(df, x=np.arange(4), y=cols, axis=1)

    def ds_pcp():
        return ds.Canvas(plot_width=W, plot_height=H, y_range=(lo, hi)).line(df, x=np.arange(4), y=cols, axis=1,
                                                                           agg=ds.count())

    def at_shade(agg):
        return amortile.shade(agg, how="eq_hist")

    def ds_shade(agg):
        return [tf.shade(x, how="eq_hist") for x in agg] if isinstance(agg, list) else tf.shade(agg, how="eq_hist")

    variants = {}
    for scene, (fa, fd) in {"scatter": (at_scatter, ds_scatter), "splom": (at_splom, ds_splom),
                            "pcp": (at_pcp, ds_pcp)}.items():
        if scene not in scenes:
            continue
        variants[f"amortile {scene}"] = (fa, at_shade)
        variants[f"datashader {scene}"] = (fd, ds_shade)
    first, agg_ms, total_ms = {}, {k: [] for k in variants}, {k: [] for k in variants}
    for name, (f, _) in variants.items():   # first calls: amortile builds its kernels, Datashader compiles (numba)
        t = time.perf_counter()
        f()
        first[name] = (time.perf_counter() - t) * 1e3
    for r in range(a.rounds):
        for name, (f, shade) in variants.items():
            t0 = time.perf_counter()
            agg = f()
            t1 = time.perf_counter()
            shade(agg)
            t2 = time.perf_counter()
            agg_ms[name].append((t1 - t0) * 1e3)
            total_ms[name].append((t2 - t0) * 1e3)
    dev = amortile.Device().name
    print(f"device: {dev}; Datashader {ds.__version__}; flights-3m {a.size}; medians of {a.rounds} rounds")
    print(f"{'variant':22} {'first ms':>10} {'agg ms':>10} {'agg+shade ms':>13}")
    res = {"device": dev, "datashader": ds.__version__, "size": a.size, "rounds": a.rounds, "variants": {}}
    for name in variants:
        m_agg, m_tot = statistics.median(agg_ms[name]), statistics.median(total_ms[name])
        res["variants"][name] = {"first_ms": first[name], "agg_ms": m_agg, "total_ms": m_tot}
        print(f"{name:22} {first[name]:10.1f} {m_agg:10.1f} {m_tot:13.1f}")
    for scene in scenes:
        at, d = res["variants"][f"amortile {scene}"], res["variants"][f"datashader {scene}"]
        print(f"{scene}: amortile is {d['agg_ms'] / at['agg_ms']:.2f}x Datashader's speed (aggregation), "
              f"{d['total_ms'] / at['total_ms']:.2f}x (with shading)")
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    sys.exit(main())
