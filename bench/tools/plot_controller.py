#!/usr/bin/env python3
"""Chart of the adaptive-level runs (bench/controller_runs.sh): frame time and level per frame, one
column per target frame rate, both controllers in each. Also prints, per run, the frames until the
level last changed and the mean |frame time - target| over the run.
    plot_controller.py DIR OUT.png
"""
import csv
import glob
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [float(r["controller_ms"]) for r in rows], [int(r["level"]) for r in rows]


def main():
    d, out = sys.argv[1], sys.argv[2]
    runs = {}
    for p in glob.glob(os.path.join(d, "pcp-*-*fps.csv")):
        m = re.match(r"pcp-(\w+)-([\d.]+)fps\.csv", os.path.basename(p))
        runs.setdefault(float(m.group(2)), {})[m.group(1)] = load(p)
    targets = sorted(runs)
    fig, axes = plt.subplots(2, len(targets), figsize=(5 * len(targets), 6), squeeze=False, sharex=True)
    for c, fps in enumerate(targets):
        tgt = 1000.0 / fps
        for name, style in (("paper", "C0"), ("model", "C3")):
            if name not in runs[fps]:
                continue
            t, lv = runs[fps][name]
            axes[0][c].plot(t, color=style, label=name, lw=1)
            axes[1][c].step(range(len(lv)), lv, color=style, where="post", label=name)
            last = max([i for i in range(1, len(lv)) if lv[i] != lv[i - 1]], default=0)
            err = sum(abs(x - tgt) for x in t) / len(t)
            print(f"{fps:g} fps {name}: level last changed at frame {last}, final level {lv[-1]}, "
                  f"mean |t - target| {err:.0f} ms, median of last 20 frames {sorted(t[-20:])[10]:.0f} ms")
        axes[0][c].axhline(tgt, color="k", ls="--", lw=0.8, label="target")
        axes[0][c].set_yscale("log")
        axes[0][c].set_title(f"target {fps:g} fps ({tgt:.0f} ms)")
        axes[0][c].set_ylabel("frame time (ms)")
        axes[1][c].set_ylabel("level")
        axes[1][c].set_xlabel("frame")
        axes[0][c].legend(fontsize=8)
    fig.suptitle("flights-3m PCP 1920x1080, --amort auto: frame time and level per frame")
    fig.tight_layout()
    fig.savefig(out, dpi=90)


if __name__ == "__main__":
    main()
