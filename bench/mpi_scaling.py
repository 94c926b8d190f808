#!/usr/bin/env python3
"""MPI scaling of `mpirun -n N amortile render` and a model of N machines.

Measures, interleaved (every configuration once per round, `--repeats` rounds, medians reported):
- strong scaling: flights-3m (3,000,000 rows, decompressed once into --work) on 1, 2 and 4 ranks;
- weak scaling: --rows-per-rank rows per rank (the first N x that many rows of flights-3m);
- amortized frames: a lattice frame per rank at level --level, its sum on rank 0;
for a scatterplot and parallel coordinates at --size. The times come from the program itself
(AMORTILE_MPI_TIMES, frontends/mpi.cpp: each step on rank 0, ending when the slowest rank has
reported; each sum of aggregates, MPI_Reduce after a barrier, and the same reduction again,
timed apart) and, for lattice frames, from --log (each frame's render_ms on rank 0).

Then the model of N machines like this one, each holding 1/N of the table: a frame costs
render(N) = render(1) / N (measured on 1 rank; ideal division assumed) plus a reduction of
B bytes to rank 0 through a binomial tree, ceil(log2 N) * (latency + B / bandwidth), where B = W x H x 8
(native, 64-bit counts) or lowW x lowH x 8 (a lattice frame at level a: a^2 fewer). Networks:
loopback, the time of one level measured here (the same frame's sum on 2 ranks), and 10 Gb/s with
20 us, 100 Gb/s with 2 us of latency per message (assumptions, not measured). Reported: the
smallest N at which the reduction costs more than the rendering.

More ranks than cores are oversubscribed (this machine has os.cpu_count() cores); such rows are
marked. Writes --out/{runs.csv, scaling.csv, model.csv, results.json, model.png}. No timing is
asserted anywhere.

  /usr/bin/python3 bench/mpi_scaling.py [--repeats 3] [--out bench/results/mpi]
"""
import argparse
import csv
import gzip
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLOTS = {
    "scatter": ["--x", "distance", "--y", "delay"],
    "pcp": ["--plot", "pcp", "--columns", "day,hour,delay,distance"],
}
# Stated networks (assumptions, not measured): bandwidth in Gb/s, latency of one message in seconds.
ASSUMED = ((10, 20e-6), (100, 2e-6))


def run(args, amortile, mpirun, n, data, plot, size, work, level=None):
    times = os.path.join(work, "times.json")
    log = os.path.join(work, "frames.csv")
    for p in (times, log):
        if os.path.exists(p):
            os.remove(p)
    cmd = [mpirun, "--oversubscribe", "--allow-run-as-root", "-n", str(n), amortile, "render", "--data", data,
           *PLOTS[plot], "--size", size, "--margin", "0", "--quiet", "--out", os.path.join(work, "out.png")]
    if level:
        cmd += ["--amort", str(level), "--log", log]
    env = dict(os.environ, AMORTILE_MPI_TIMES=times, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               POCL_CACHE_DIR=os.path.join(work, "pocl-cache"))
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    t = json.load(open(times))
    row = {"ranks": n, "plot": plot, "wall_s": wall, "read_s": t["steps_s"].get("read", 0.0),
           "render_s": t["steps_s"]["render"], "rank_render_s": [o.get("render", 0.0) for o in t["own_s"]]}
    c = t["sums"]["summing the row counts"]   # 48 bytes: the latency of a reduction
    row["latency_s"] = c["seconds"] / c["count"]
    s = t["sums"].get("summing the frames" if level else "summing the aggregates")
    row.update(sum_count=s["count"], sum_bytes=s["bytes"] // s["count"], sum_s=s["seconds"] / s["count"],
               sum_again_s=s["again_s"] / s["count"], sum_wait_s=s["barrier_s"] / s["count"])
    if level:
        frames = list(csv.DictReader(open(log)))
        row["frame_render_ms"] = statistics.median(float(f["render_ms"]) for f in frames)
        row["frames"] = len(frames)
    return row


def first_rows(src, dst, rows):
    with open(src, "rb") as f, open(dst, "wb") as o:
        o.write(f.readline())
        for _ in range(rows):
            o.write(f.readline())


def make_model(summary, level):
    """Per plot and frame (native; amortized: one lattice frame) and network: the reduction's time per
    tree level and the smallest N at which ceil(log2 N) levels cost more than render(1) / N. The
    loopback's time per level is the one measured for that frame on 2 ranks (one level); the stated
    networks' is latency + B / bandwidth."""
    model = []
    for plot in PLOTS:
        for frame, kind in (("native", "strong"), (f"amortized a={level}", "amortized")):
            one = next(s for s in summary if (s["kind"], s["plot"], s["ranks"]) == (kind, plot, 1))
            two = next((s for s in summary if (s["kind"], s["plot"], s["ranks"]) == (kind, plot, 2)), None)
            t1 = one["render_s"] if kind == "strong" else one["frame_render_ms"] / 1e3
            B = one["sum_bytes"]
            nets = [(f"{g} Gb/s; {lat * 1e6:g} us (assumed)", lat + B * 8 / (g * 1e9), g, lat) for g, lat in ASSUMED]
            if two:
                nets.insert(0, ("loopback (measured on 2 ranks)", two["sum_s"], B * 8 / two["sum_s"] / 1e9, None))
            for name, per_level, gbit, latency in nets:
                n = 2
                while math.ceil(math.log2(n)) * per_level <= t1 / n and n < 1 << 20:
                    n += 1
                model.append({"plot": plot, "frame": frame, "render_1_s": t1, "bytes_per_frame": B,
                              "network": name, "gbit_s": gbit, "latency_s": latency,
                              "reduce_per_tree_level_s": per_level, "n_reduction_exceeds_render": n})
    return model


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        w.writeheader()
        w.writerows(rows)


def device_short(dev):
    """'0: Portable Computing Language: pthread-haswell-AMD EPYC (CPU, ...)' -> 'PoCL pthread-haswell-AMD EPYC'."""
    parts = dev.splitlines()[0].split(": ") if dev else ["?"]
    name = (parts[2] if len(parts) > 2 else parts[-1]).split(" (")[0]
    return ("PoCL " if "Portable Computing Language" in dev else "") + name


def device_name(amortile):
    r = subprocess.run([amortile, "devices"], capture_output=True, text=True, env=dict(os.environ))
    return r.stdout.strip()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--amortile", default=os.path.join(ROOT, "build/amortile"))
    ap.add_argument("--mpirun", default=shutil.which("mpirun"))
    ap.add_argument("--data", default=os.path.join(ROOT, "data/flights-3m.csv.gz"))
    ap.add_argument("--work", default=os.path.join(ROOT, "build/bench-mpi"))
    ap.add_argument("--out", default=os.path.join(ROOT, "bench/results/mpi"))
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--level", type=int, default=4)
    ap.add_argument("--ranks", default="1,2,4")
    ap.add_argument("--rows-per-rank", type=int, default=750000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--replot", action="store_true", help="only draw --out/model.png again from --out/results.json")
    a = ap.parse_args()
    if a.replot:
        path = os.path.join(a.out, "results.json")
        r = json.load(open(path))
        a.size, a.level, a.data = r["size"], r["level"], r["data"]
        r["model"] = make_model(r["scaling"], a.level)
        json.dump(r, open(path, "w"), indent=1)
        write_csv(os.path.join(a.out, "model.csv"), r["model"])
        plot_model(r["model"], a, os.path.join(a.out, "model.png"), r["device"])
        return
    os.makedirs(a.work, exist_ok=True)
    os.makedirs(a.out, exist_ok=True)
    ranks = [int(r) for r in a.ranks.split(",")]
    cores = os.cpu_count()
    full = os.path.join(a.work, "table.csv")
    if not os.path.exists(full):
        with (gzip.open if a.data.endswith(".gz") else open)(a.data, "rb") as f, open(full, "wb") as o:
            shutil.copyfileobj(f, o)
    with open(full, "rb") as f:
        total_rows = sum(1 for _ in f) - 1
    weak = {}
    for n in ranks:
        weak[n] = os.path.join(a.work, f"flights-{n}x{a.rows_per_rank}.csv")
        if not os.path.exists(weak[n]):
            first_rows(full, weak[n], n * a.rows_per_rank)
    configs = []
    for plot in PLOTS:
        for n in ranks:
            configs.append(("strong", plot, n, full, None))
            configs.append(("weak", plot, n, weak[n], None))
            configs.append(("amortized", plot, n, full, a.level))
    # A first run of each plot fills PoCL's kernel cache; not counted.
    for plot in PLOTS:
        run(a, a.amortile, a.mpirun, 1, weak[ranks[0]], plot, a.size, a.work)
        run(a, a.amortile, a.mpirun, 1, weak[ranks[0]], plot, a.size, a.work, level=a.level)
    runs = []
    for rep in range(a.repeats):
        for kind, plot, n, data, level in configs:
            row = run(a, a.amortile, a.mpirun, n, data, plot, a.size, a.work, level)
            row.update(kind=kind, repeat=rep, oversubscribed=n > cores)
            runs.append(row)
            print(f"{kind:9} {plot:7} {n} ranks: render {row['render_s']:.3f} s, sum {row['sum_s'] * 1e3:.2f} ms"
                  f" ({row['sum_bytes']} B)", file=sys.stderr)

    keys = ["wall_s", "read_s", "render_s", "sum_s", "sum_again_s", "sum_wait_s", "frame_render_ms"]
    summary = []
    for kind, plot, n, data, level in configs:
        rs = [r for r in runs if (r["kind"], r["plot"], r["ranks"]) == (kind, plot, n)]
        s = {"kind": kind, "plot": plot, "ranks": n, "oversubscribed": n > cores,
             "rows": (total_rows if kind != "weak" else n * a.rows_per_rank), "level": level or 1,
             "sum_bytes": rs[0]["sum_bytes"], "repeats": len(rs)}
        for k in keys:
            if k in rs[0]:
                s[k] = statistics.median(r[k] for r in rs)
        s["slowest_rank_render_s"] = statistics.median(max(r["rank_render_s"]) for r in rs)
        summary.append(s)
    for s in summary:   # speed-up (strong) and efficiency (weak) against 1 rank
        base = next(b for b in summary if (b["kind"], b["plot"], b["ranks"]) == (s["kind"], s["plot"], ranks[0]))
        if s["kind"] == "strong":
            s["speedup_render"] = base["render_s"] / s["render_s"]
            s["speedup_wall"] = base["wall_s"] / s["wall_s"]
        elif s["kind"] == "weak":
            s["efficiency_render"] = base["render_s"] / s["render_s"]
            s["efficiency_wall"] = base["wall_s"] / s["wall_s"]

    # Loopback: the median bandwidth of the native sums on 2 ranks (not oversubscribed).
    two = [r for r in runs if r["ranks"] == 2 and r["kind"] == "strong"]
    loop = {"bytes": two[0]["sum_bytes"] if two else None,
            "sum_s": statistics.median(r["sum_s"] for r in two) if two else None,
            "sum_again_s": statistics.median(r["sum_again_s"] for r in two) if two else None}
    lat = [r for r in runs if r["ranks"] == 2 and r["kind"] == "amortized"]
    if two:
        loop["latency_s"] = statistics.median(r["latency_s"] for r in two)
    if lat:
        loop["lattice_bytes"] = {p: next(r["sum_bytes"] for r in lat if r["plot"] == p) for p in PLOTS}
        loop["lattice_sum_s"] = statistics.median(r["sum_s"] for r in lat)
    if two:
        loop["gbit_s"] = loop["bytes"] * 8 / loop["sum_s"] / 1e9
        loop["again_gbit_s"] = loop["bytes"] * 8 / loop["sum_again_s"] / 1e9
    model = make_model(summary, a.level)

    dev = device_name(a.amortile)
    with open(os.path.join(a.out, "runs.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=sorted({k for r in runs for k in r}))
        w.writeheader()
        w.writerows(runs)
    for name, rows in (("scaling.csv", summary), ("model.csv", model)):
        write_csv(os.path.join(a.out, name), rows)
    json.dump({"device": dev, "cores": cores, "rows": total_rows, "data": os.path.basename(a.data), "size": a.size, "level": a.level, "repeats": a.repeats,
               "mpirun": subprocess.run([a.mpirun, "--version"], capture_output=True, text=True).stdout.splitlines()[0],
               "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "loopback": loop,
               "assumed_networks_gbit_s_latency_s": ASSUMED, "scaling": summary, "model": model},
              open(os.path.join(a.out, "results.json"), "w"), indent=1)
    plot_model(model, a, os.path.join(a.out, "model.png"), dev)
    print(json.dumps({"device": dev, "loopback": loop}, indent=1))


def plot_model(model, a, path, dev):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    ns = [2 ** k for k in range(0, 11)]
    for ax, plot in zip(axes, PLOTS):
        for frame, style in (("native", "-"), (f"amortized a={a.level}", "--")):
            ms = [m for m in model if m["plot"] == plot and m["frame"] == frame]
            if not ms:
                continue
            t1 = ms[0]["render_1_s"]
            ax.plot(ns, [t1 / n * 1e3 for n in ns], style, color="black", label=f"render, {frame}")
            for m, c in zip(ms, ("tab:green", "tab:blue", "tab:red")):
                ax.plot(ns, [math.ceil(math.log2(n)) * m["reduce_per_tree_level_s"] * 1e3 if n > 1 else float("nan")
                             for n in ns], style, color=c, label=f"reduce, {frame}, {m['network']}")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("machines N (table split N ways)")
        ax.set_title(f"{plot} {a.size}, {os.path.basename(a.data).split('.')[0]}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("ms per frame")
    axes[1].legend(fontsize=6.5, loc="lower left")
    fig.suptitle(f"Model: render(1)/N vs ceil(log2 N)·(latency + B/bandwidth); render(1) measured on {device_short(dev)}",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)


if __name__ == "__main__":
    main()
