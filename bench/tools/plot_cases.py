#!/usr/bin/python3
"""Charts and a summary table of bench_cases (its cases.csv), one command:

    bench/tools/plot_cases.py RESULTS_DIR [--out CHART_DIR] [--markdown]

cases-<renderer>.png (and -2.png, ... past every PER_CHART cases): per case, SSIM against the native render of the same frame, frame by frame,
for the paper's rule, the robust rule, and the bilinear and FSR upscales of the frame's
low-resolution render; below it the mean Delta E (CIE76) and the amortized frame time.
--markdown prints the README's table: per case and renderer, the mean SSIM of each method and the
frames on which each rule falls below bilinear (by more than 0.005).
Needs matplotlib (Debian's python3-matplotlib)."""
import argparse
import collections
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {"paper": ("#d62728", "-"), "robust": ("#1f77b4", "-"), "bilinear": ("#2ca02c", "--"), "fsr": ("#9467bd", ":")}
MARGIN = 0.005   # "below bilinear": by more than this
PER_CHART = 11   # cases side by side in one chart


def load(path):
    """{(renderer, case): {method: [(frame, ssim, de, ms), ...]}} in the file's order."""
    out = collections.defaultdict(lambda: collections.defaultdict(list))
    cases = []
    with open(path) as f:
        for r in csv.DictReader(f):
            key = (r["renderer"], r["case"])
            if key not in out:
                cases.append(key)
            out[key][r["method"]].append((int(r["frame"]), float(r["ssim"]), float(r["de76"]), float(r["frame_ms"])))
    return out, cases


def chart(data, names, renderer, path):
    if not names:
        return
    fig, axes = plt.subplots(3, len(names), figsize=(2.6 * len(names), 6.4), squeeze=False, sharey="row")
    for col, case in enumerate(names):
        d = data[(renderer, case)]
        for method, (colour, line) in STYLE.items():
            if method not in d:
                continue
            f = [v[0] for v in d[method]]
            axes[0][col].plot(f, [v[1] for v in d[method]], line, color=colour, lw=1.2, label=method)
            axes[1][col].plot(f, [v[2] for v in d[method]], line, color=colour, lw=1.2)
            if method in ("paper", "robust"):
                axes[2][col].plot(f, [v[3] for v in d[method]], line, color=colour, lw=1.0)
        axes[0][col].set_title(case, fontsize=8)
        axes[2][col].set_xlabel("frame", fontsize=8)
        for r in range(3):
            axes[r][col].tick_params(labelsize=7)
            axes[r][col].grid(alpha=0.3)
        axes[2][col].set_yscale("log")
    axes[0][0].set_ylabel("SSIM to native", fontsize=8)
    axes[1][0].set_ylabel("mean ΔE76", fontsize=8)
    axes[2][0].set_ylabel("frame ms", fontsize=8)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{renderer}: every frame of each hard case against the native render of that frame", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def markdown(data, cases):
    print("| renderer | case | frames | mean SSIM paper | robust | bilinear | FSR | frames below bilinear: paper | robust |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for key in cases:
        d = data[key]
        n = len(d["robust"])
        mean = {m: sum(v[1] for v in d[m]) / len(d[m]) for m in STYLE if m in d}
        below = {m: sum(a[1] < b[1] - MARGIN for a, b in zip(d[m], d["bilinear"])) for m in ("paper", "robust")}
        print(f"| {key[0]} | {key[1]} | {n} | {mean['paper']:.4f} | **{mean['robust']:.4f}** | {mean['bilinear']:.4f} | "
              f"{mean['fsr']:.4f} | {below['paper']} | {below['robust']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--out", default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    data, cases = load(os.path.join(args.results, "cases.csv"))
    out = args.out or args.results
    os.makedirs(out, exist_ok=True)
    for renderer in sorted({rn for rn, _ in cases}):
        names = [c for (rn, c) in cases if rn == renderer]
        for k in range(0, len(names), PER_CHART):
            part = "" if k == 0 else f"-{k // PER_CHART + 1}"
            chart(data, names[k:k + PER_CHART], renderer, os.path.join(out, f"cases-{renderer}{part}.png"))
    if args.markdown:
        markdown(data, cases)


if __name__ == "__main__":
    main()
