#!/usr/bin/env python3
"""Where Amortile's PCP aggregate and Datashader's Canvas.line(axis=1) differ, and why.

    peers-venv/bin/python bench/tools/pcp_parity.py AMORTILE_PCP.npy [--data data/flights-3m.csv.gz] [--size 1920x1080]

AMORTILE_PCP.npy: Amortile's native PCP accumulation (bench/peers.py writes amortile-pcp.npy; row 0 =
top) of day, hour, delay, distance, no margins. Datashader needs one y range for all axes, so each
column is normalised to [0, 1] first (as bench/peers.py does); that double rounding can move a vertex
that lies on a cell edge into the next cell, where Amortile bins each raw float32 value by
Datashader's own point rule. This script counts those vertices, then draws Datashader's lines again
from the centres of Amortile's cells: what still differs then is the line rule itself.
"""
import argparse

import numpy as np
import pandas as pd
import datashader as ds

COLS = ["day", "hour", "delay", "distance"]


def f32_range(v):
    v = v[~np.isnan(v)]
    lo, hi = float(v.min()), float(v.max())
    return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)


def point_cell(v, lo, hi, n):
    # Datashader's point rule in double (Canvas.points): int(v * s + t), the last cell holds hi.
    s = n / (hi - lo)
    c = np.floor(np.maximum(v.astype(np.float64) * s - lo * s, 0))
    return np.where(np.isnan(v), np.nan, np.minimum(c, n - 1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ours")
    ap.add_argument("--data", default="data/flights-3m.csv.gz")
    ap.add_argument("--size", default="1920x1080")
    a = ap.parse_args()
    W, H = map(int, a.size.split("x"))
    df = pd.read_csv(a.data, usecols=COLS)
    for c in COLS:
        df[c] = df[c].astype(np.float32)
    R = {c: f32_range(df[c].values) for c in COLS}
    ours = np.load(a.ours).astype(np.float64)

    def lines(dfn):
        cvs = ds.Canvas(plot_width=W, plot_height=H, x_range=(0, len(COLS) - 1), y_range=(0, 1))
        agg = cvs.line(dfn, x=np.arange(len(COLS), dtype=np.float64), y=COLS, agg=ds.count(), axis=1)
        return agg.values[::-1].astype(np.float64)

    norm = {c: (df[c].values.astype(np.float64) - R[c][0]) / (R[c][1] - R[c][0]) for c in COLS}
    moved = sum(int(np.sum(np.floor(np.minimum(norm[c] * H, H - 1)) != point_cell(df[c].values, *R[c], H)))
                for c in COLS)
    normalised = lines(pd.DataFrame(norm))
    snapped = lines(pd.DataFrame({c: (point_cell(df[c].values, *R[c], H) + 0.5) / H for c in COLS}))
    print(f"{len(df)} rows, {W}x{H}; vertices whose cell the normalisation moves: {moved}")
    for name, d in (("normalised columns", normalised), ("vertices at the centres of Amortile's cells", snapped)):
        print(f"{name}: {int((ours != d).sum())} of {ours.size} pixels differ; sums {ours.sum():.0f} / {d.sum():.0f}")


if __name__ == "__main__":
    main()
