"""One Python call of the flights-3m scatter at 1920x1080, in one process: the module's aggregate
with the ranges from the data (found in C++) and with them given, medians of 30 interleaved.
    PYTHONPATH=build/python .venv/bin/python bench/results/counts-dec24/python_calls.py float64|float32
"""
import time, numpy as np, pandas as pd, amortile, statistics as st, sys
df = pd.read_csv(sys.argv[2] if len(sys.argv) > 2 else "../shared/data/flights-3m.csv.gz")
cols = ["day", "hour", "delay", "distance"]
df[cols] = df[cols].astype(sys.argv[1])
c = amortile.Canvas(plot_width=1920, plot_height=1080)
kind, column, cs, cats, options = c._scatter(df, "distance", "delay", None, 1)
o2 = dict(options)
o2["x-range"] = "%r,%r" % (float(cs["distance"].min()), float(cs["distance"].max()))
o2["y-range"] = "%r,%r" % (float(np.nanmin(cs["delay"])), float(np.nanmax(cs["delay"])))
for i in range(3): c.device._ctx.aggregate(options, cs, cats, stacked=False)
A, B = [], []
for i in range(30):
    t=time.perf_counter(); c.device._ctx.aggregate(options, cs, cats, stacked=False); A.append((time.perf_counter()-t)*1000)
    t=time.perf_counter(); c.device._ctx.aggregate(o2, cs, cats, stacked=False); B.append((time.perf_counter()-t)*1000)
pts = []
for i in range(30):
    t=time.perf_counter(); c.points(df, "distance", "delay"); pts.append((time.perf_counter()-t)*1000)
print(sys.argv[1], "aggregate, ranges from the data %.1f ms, given %.1f ms; Canvas.points %.1f ms" % (st.median(A), st.median(B), st.median(pts)))
a1 = c.device._ctx.aggregate(options, cs, cats, stacked=False); a2 = c.device._ctx.aggregate(o2, cs, cats, stacked=False)
print("same:", np.array_equal(a1[0], a2[0]), a1[2], a2[2])
