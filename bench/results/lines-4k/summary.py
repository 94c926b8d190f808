# Medians of run.sh's logs (frames after the first two), old and new build side by side.
import glob, re, sys, json, filecmp
import pandas as pd
out = sys.argv[1]
rows = {}
for f in glob.glob(f"{out}/*.csv"):
    b, size, a, mode, r = re.match(r".*/(old|new)-(\d+x\d+)-(\d+)-(\w+)-(\d+)\.csv", f).groups()
    rows.setdefault((size, int(a), mode), {}).setdefault(b, []).append(pd.read_csv(f).iloc[2:])
res = []
for (size, a, mode), v in sorted(rows.items()):
    o, n = pd.concat(v["old"]), pd.concat(v["new"])
    same = filecmp.cmp(f"{out}/old-{size}-{a}-{mode}.png", f"{out}/new-{size}-{a}-{mode}.png", shallow=False)
    r = {"size": size, "level": a, "mode": mode, "old_render_ms": o.render_ms.median(), "new_render_ms": n.render_ms.median(),
         "old_total_ms": o.total_ms.median(), "new_total_ms": n.total_ms.median(), "same_png": same,
         "frames_per_build": len(o)}
    res.append(r)
    print(f"{size} a={a} {mode:10s} render {r['old_render_ms']:7.1f} -> {r['new_render_ms']:7.1f} ms   total {r['old_total_ms']:7.1f} -> {r['new_total_ms']:7.1f} ms  {'same PNG' if same else 'PNG DIFFERS'}")
json.dump(res, open(sys.argv[2] if len(sys.argv) > 2 else "summary.json", "w"), indent=1)
