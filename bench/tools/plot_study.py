#!/usr/bin/python3
"""Charts of the parameter study (bench_study's study.json), one command:

    bench/tools/plot_study.py RESULTS_DIR [--out CHART_DIR] [--scenes NAME,...]

--scenes limits the per-scene charts (a)-(c) to those scenes (e.g. pcp-flights-3m-1920x1080);
(d) and (e) always cover every scene.

(a) pareto-<scene>.png   frame time against SSIM to native and mean Delta E, every level, mode and
                         baseline, first frame and converged (paper Fig. 7/8 style);
(b) ssim-frames-<scene>.png  SSIM per frame after a refresh until convergence, per level, baselines
                         as horizontal lines (paper Fig. 10);
(c) frame-times-<scene>.png  frame time per frame: the a^2 period (paper Fig. 9);
(d) acceleration.png     acceleration alpha against level, per resolution (paper Fig. 6);
(e) convergence.png      convergence time and fps per level (paper Fig. 4).
The Delta E classification images (f) are written by bench_study itself (classes-*.png).
Needs matplotlib (Debian's python3-matplotlib)."""
import argparse
import collections
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

MODE_STYLE = {"isotropic": "o-", "horizontal": "s--", "vertical": "^:"}
BASE_STYLE = {"nearest": ("#7f7f7f", "x"), "bilinear": ("#2ca02c", "+"), "fsr": ("#9467bd", "D")}


def scene_key(c):
    return (c["renderer"], c["data"], c["width"], c["height"])


def scene_name(k):
    return f"{k[0]}-{k[1]}-{k[2]}x{k[3]}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--out", default=None)
    ap.add_argument("--scenes", default=None, help="per-scene charts for these scenes only (comma-separated)")
    args = ap.parse_args()
    only = set(args.scenes.split(",")) if args.scenes else None
    out = args.out or args.results
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(args.results, "study.json")) as f:
        doc = json.load(f)
    device = doc["device"]
    foot = f"{device} · commit {doc['commit']} · preset {doc['preset']}"
    scenes = collections.OrderedDict()
    for c in doc["configs"]:
        scenes.setdefault(scene_key(c), []).append(c)
    written = []

    def save(fig, name, bottom):
        # The footer (device, commit, preset), then the chart to OUT/name.
        fig.text(0.01, 0.01, foot, fontsize=7)
        fig.tight_layout(rect=(0, bottom, 1, 1))
        p = os.path.join(out, name)
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    for key, cs in scenes.items():
        name = scene_name(key)
        native = next(c for c in cs if c["method"] == "native")
        amort = [c for c in cs if c["method"] == "amortized"]
        bases = [c for c in cs if c["method"] in BASE_STYLE]
        if not amort or (only is not None and name not in only):
            continue

        # (a) Pareto: frame time against SSIM (first and converged) and mean Delta E.
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.6))
        for mode, style in MODE_STYLE.items():
            ms = sorted((c for c in amort if c["mode"] == mode), key=lambda c: c["level"])
            if not ms:
                continue
            t = [c["frame_ms_mean"] for c in ms]
            ax1.plot(t, [c["quality"][0]["ssim"] for c in ms], style, label=f"{mode}, first frame")
            ax1.plot(t, [c["quality"][-1]["ssim"] for c in ms], style, alpha=0.35, label=f"{mode}, converged")
            ax2.plot(t, [c["quality"][0]["de76"] for c in ms], style, label=f"{mode}, first frame")
            for c in ms:
                ax1.annotate(str(c["level"]), (c["frame_ms_mean"], c["quality"][0]["ssim"]), fontsize=7,
                             xytext=(3, 3), textcoords="offset points")
        for b, (color, marker) in BASE_STYLE.items():
            bs = [c for c in bases if c["method"] == b and c["mode"] == "isotropic"]
            if bs:
                ax1.scatter([c["frame_ms_median"] for c in bs], [c["quality"][0]["ssim"] for c in bs], color=color,
                            marker=marker, label=f"{b} (isotropic factors)")
                ax2.scatter([c["frame_ms_median"] for c in bs], [c["quality"][0]["de76"] for c in bs], color=color,
                            marker=marker, label=b)
        for ax in (ax1, ax2):
            ax.axvline(native["native_ms"], color="k", lw=0.8, ls="--")
            ax.text(native["native_ms"], ax.get_ylim()[0], " native", fontsize=8, va="bottom")
            ax.set_xscale("log")
            ax.set_xlabel("frame time (ms, log)")
            ax.grid(alpha=0.3)
        ax1.set_ylabel("SSIM to native")
        ax2.set_ylabel("mean ΔE*ab to native")
        ax1.legend(fontsize=6.5, loc="lower right")
        fig.suptitle(f"Speed against accuracy: {name}")
        save(fig, f"pareto-{name}.png", 0.03)

        # (b) SSIM per frame until convergence, isotropic levels; baselines as horizontal lines.
        iso = sorted((c for c in amort if c["mode"] == "isotropic"), key=lambda c: c["level"])
        if iso:
            fig, ax = plt.subplots(figsize=(8, 4.6))
            for c in iso:
                q = [x for x in c["quality"] if x["frame"] <= c["level"] ** 2]
                ax.plot([x["frame"] + 1 for x in q], [x["ssim"] for x in q], "o-", ms=3, label=f"a = {c['level']}")
            for b, (color, _) in BASE_STYLE.items():
                for c in bases:
                    if c["method"] == b and c["mode"] == "isotropic":
                        ax.axhline(c["quality"][0]["ssim"], color=color, lw=0.8, ls="--")
                        ax.text(1, c["quality"][0]["ssim"], f" {b} ×{c['level']}", color=color, fontsize=7, va="bottom")
            ax.set_xscale("log")
            ax.set_xlabel("frame after a refresh (log)")
            ax.set_ylabel("SSIM to native")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
            ax.set_title(f"Convergence after a refresh: {name}")
            save(fig, f"ssim-frames-{name}.png", 0.03)

            # (c) frame time per frame: the a^2 period.
            fig, ax = plt.subplots(figsize=(8, 4.2))
            for c in iso:
                ax.plot(range(len(c["frame_ms"])), c["frame_ms"], lw=0.9, label=f"a = {c['level']}")
            ax.axhline(native["native_ms"], color="k", lw=0.8, ls="--", label="native (median)")
            ax.set_yscale("log")
            ax.set_xlabel("frame")
            ax.set_ylabel("frame time (ms, log)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
            ax.set_title(f"Frame time per frame (4 cycles): {name}")
            save(fig, f"frame-times-{name}.png", 0.03)

    # (d) acceleration against level, per resolution (isotropic), one panel per renderer/data.
    groups = collections.OrderedDict()
    for c in doc["configs"]:
        if c["method"] == "amortized" and c["mode"] == "isotropic":
            groups.setdefault((c["renderer"], c["data"]), collections.OrderedDict()).setdefault(
                f"{c['width']}x{c['height']}", []).append(c)
    if groups:
        fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 3.8), squeeze=False)
        for ax, ((r, d), by_size) in zip(axes[0], groups.items()):
            for size, cs in by_size.items():
                cs = sorted(cs, key=lambda c: c["level"])
                ax.plot([c["level"] for c in cs], [c["alpha"] for c in cs], "o-", ms=3, label=size)
            lv = sorted({c["level"] for cs in by_size.values() for c in cs})
            ax.plot(lv, [a * a for a in lv], "k:", lw=0.8, label="a² (ideal)")
            ax.set_yscale("log")
            ax.set_xlabel("level a")
            ax.set_ylabel("acceleration α")
            ax.set_title(f"{r}, {d}", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        save(fig, "acceleration.png", 0.04)

        # (e) convergence time and fps per level (isotropic), per renderer/data at its largest size.
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
        for (r, d), by_size in groups.items():
            size = max(by_size, key=lambda s: int(s.split("x")[0]) * int(s.split("x")[1]))
            cs = sorted(by_size[size], key=lambda c: c["level"])
            lab = f"{r}, {d}, {size}"
            ax1.plot([c["level"] for c in cs], [c["converged_ms"] / 1000 if c["converged_ms"] >= 0 else float("nan")
                                                for c in cs], "o-", ms=3, label=lab)
            ax2.plot([c["level"] for c in cs], [1000 / c["frame_ms_mean"] for c in cs], "o-", ms=3, label=lab)
        ax1.set_ylabel("time to converge (s)")
        ax2.set_ylabel("frames per second")
        for ax in (ax1, ax2):
            ax.set_xlabel("level a")
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6.5)
        save(fig, "convergence.png", 0.04)

    for p in written:
        print(p)


if __name__ == "__main__":
    main()
