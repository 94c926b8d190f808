"""`import amortile` against the command line's --aggregate bits, Datashader's own aggregates (where
Datashader is installed), and the rules of a Python library: no copies of contiguous float columns,
the GIL released while rendering, two threads at once, errors as the right exceptions."""
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import amortile

ROOT = Path(__file__).resolve().parents[2]
AMORTILE = os.environ.get("AMORTILE", str(ROOT / "build" / "amortile"))
FLIGHTS = ROOT / "data" / "flights-100k.csv"

try:
    import datashader as ds
    import datashader.transfer_functions as tf
except ImportError:  # the comparisons say why they are skipped
    ds = None

try:
    import dask.dataframe as dd
except ImportError:
    dd = None

needs_ds = pytest.mark.skipif(ds is None, reason="Datashader is not installed (pip install datashader)")


@pytest.fixture(scope="module")
def flights():
    return pd.read_csv(FLIGHTS)


def cli_aggregate(tmp_path, *args):
    out = tmp_path / "agg.npy"
    r = subprocess.run([AMORTILE, "render", *args, "--aggregate", str(out), "--quiet"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return np.load(out)


def tricky_frame(dtype, rng):
    """NaN rows, values on the range's ends, rows out of range, many rows per pixel."""
    n = 5000
    x = rng.uniform(-1, 11, n).astype(dtype)
    y = rng.normal(5, 3, n).astype(dtype)
    x[::17] = np.nan
    y[::23] = np.nan
    x[1:40:3] = 0.0   # the ends of x_range (0, 10): both inclusive
    x[2:40:3] = 10.0
    y[5:60:5] = 10.0
    return pd.DataFrame({"x": x, "y": y})


# ---- the command line's bits -------------------------------------------------------------------

def test_points_splom_and_pcp_equal_the_command_lines_aggregate(tmp_path, flights):
    cv = amortile.Canvas(plot_width=321, plot_height=203)
    got = cv.points(flights, "distance", "delay")
    want = cli_aggregate(tmp_path, "--data", str(FLIGHTS), "--x", "distance", "--y", "delay", "--size", "321x203")
    assert got.dtype == np.uint32
    np.testing.assert_array_equal(got.values[::-1].astype(np.float32), want)

    cv = amortile.Canvas(plot_width=300, plot_height=300, x_range=(0, 2000), y_range=(-50, 200))
    got = cv.points(flights, "distance", "delay", point_size=3)
    want = cli_aggregate(tmp_path, "--data", str(FLIGHTS), "--x", "distance", "--y", "delay", "--size", "300x300",
                         "--x-range", "0,2000", "--y-range", "-50,200", "--point-size", "3")
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got.values[::-1], want)

    cols = ["day", "hour", "delay", "distance"]
    got = amortile.Canvas(plot_width=240, plot_height=240).splom(flights, cols)
    want = cli_aggregate(tmp_path, "--data", str(FLIGHTS), "--plot", "splom", "--columns", ",".join(cols),
                         "--size", "240x240")
    np.testing.assert_array_equal(got.values[::-1].astype(np.float32), want)

    got = amortile.Canvas(plot_width=301, plot_height=150).line(flights, x=np.arange(4), y=cols, axis=1)
    lo = float(flights[cols].min().min())
    hi = float(flights[cols].max().max())
    want = cli_aggregate(tmp_path, "--data", str(FLIGHTS), "--plot", "pcp", "--columns", ",".join(cols),
                         "--size", "301x150", "--margin", "0", "--y-range", f"{lo!r},{hi!r}")
    np.testing.assert_array_equal(got.values[::-1].astype(np.float32), want)


# ---- Datashader's aggregates ---------------------------------------------------------------------

def test_degenerate_tables_as_datashader():
    """Tables a filter leaves empty, a column of nothing but NaN, one of a single value: the ranges
    Datashader 0.19.1 takes from them, (-1, 1) with no values and v -/+ 1 around one value (worked
    here by hand; compared with Datashader's own where it is installed), and its counts."""
    nan = np.nan
    frames = {
        "empty": pd.DataFrame({"f": np.zeros(0), "g": np.zeros(0)}),
        "empty float32": pd.DataFrame({"f": np.zeros(0, np.float32), "g": np.zeros(0, np.float32)}),
        "f all NaN": pd.DataFrame({"f": [nan, nan, nan], "g": [1.0, 2.0, 3.0]}),
        "all NaN": pd.DataFrame({"f": [nan, nan], "g": [nan, nan]}),
        "one value": pd.DataFrame({"f": [5.0, 5.0], "g": [5.0, 5.0]}),
    }
    # name -> x range, y range, non-zero pixels {(row from the bottom, column): count} of a 4x3 canvas
    want = {"empty": ((-1, 1), (-1, 1), {}), "empty float32": ((-1, 1), (-1, 1), {}),
            "f all NaN": ((-1, 1), (1, 3), {}), "all NaN": ((-1, 1), (-1, 1), {}),
            "one value": ((4, 6), (4, 6), {(1, 2): 2})}
    for name, df in frames.items():
        xr_, yr_, px = want[name]
        for agg in (None, amortile.count("g")):
            ours = amortile.Canvas(plot_width=4, plot_height=3).points(df, "f", "g", agg=agg)
            assert ours.attrs["x_range"] == xr_ and ours.attrs["y_range"] == yr_, name
            expect = np.zeros((3, 4), np.uint32)
            for (r, c), v in px.items():
                expect[r, c] = v
            np.testing.assert_array_equal(ours.values, expect, err_msg=name)
            if ds is not None:
                theirs = ds.Canvas(plot_width=4, plot_height=3).points(df, "f", "g", agg=ds.count() if agg is None else ds.count("g"))
                assert tuple(theirs.attrs["x_range"]) == xr_ and tuple(theirs.attrs["y_range"]) == yr_, name
                np.testing.assert_array_equal(theirs.values, expect, err_msg=name)
            if dd is not None:   # the same from 2 partitions (the ranges from the partitions' stats)
                parts = amortile.Canvas(plot_width=4, plot_height=3).points(dd.from_pandas(df, npartitions=2), "f", "g",
                                                                            agg=agg)
                assert parts.attrs["x_range"] == xr_ and parts.attrs["y_range"] == yr_, name
                np.testing.assert_array_equal(parts.values, expect, err_msg=name)
        # Parallel coordinates take one y range for both axes: (-1, 1) without values, 4..6 around 5.
        line = amortile.Canvas(plot_width=4, plot_height=3).line(df, x=np.array([0.0, 1.0]), y=["f", "g"], axis=1)
        assert line.attrs["y_range"] == (yr_ if name != "f all NaN" else (1, 3)), name
        assert int(line.values.sum()) == (8 if name == "one value" else 0), name
    # A SPLOM of no rows: every panel on (-1, 1), nothing drawn.
    empty = amortile.Canvas(plot_width=64, plot_height=64).splom(frames["empty"].assign(h=np.zeros(0)), ["f", "g", "h"])
    assert int(empty.values.sum()) == 0


@needs_ds
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_points_equal_datashader(dtype):
    rng = np.random.default_rng(7)
    df = tricky_frame(dtype, rng)
    for w, h, xr_, yr_ in [(97, 61, (0, 10), (0, 10)), (200, 150, None, None), (64, 64, (2.5, 3.5), (-2, 12)),
                           (50, 40, (100, 200), (0, 1))]:   # the last: an empty frame
        ours = amortile.Canvas(plot_width=w, plot_height=h, x_range=xr_, y_range=yr_).points(df, "x", "y")
        theirs = ds.Canvas(plot_width=w, plot_height=h, x_range=xr_, y_range=yr_).points(df, "x", "y", agg=ds.count())
        assert ours.dims == theirs.dims and ours.dtype == theirs.dtype
        np.testing.assert_array_equal(ours.values, theirs.values, err_msg=f"{w}x{h} {xr_} {yr_}")
        for d in ours.dims:
            np.testing.assert_allclose(ours.coords[d].values, theirs.coords[d].values, rtol=1e-12)
        assert ours.attrs["x_range"] == pytest.approx(theirs.attrs["x_range"])
        assert ours.attrs["y_range"] == pytest.approx(theirs.attrs["y_range"])
    assert int(ours.values.sum()) == 0
    if dtype == np.float64:
        # Values a double's ulp either side of cell edges, which their float32 offsets cannot tell
        # apart: each must still land in its own cell.
        lo, hi, n = 0.1, 1.1, 97
        edges = lo + np.arange(1, n) * ((hi - lo) / n)
        x = np.concatenate([np.nextafter(edges, -np.inf), edges, np.nextafter(edges, np.inf), [lo, hi]])
        edge_df = pd.DataFrame({"x": x, "y": np.full(x.size, 0.5)})
        ours = amortile.Canvas(plot_width=n, plot_height=3, x_range=(lo, hi), y_range=(0, 1)).points(edge_df, "x", "y")
        theirs = ds.Canvas(plot_width=n, plot_height=3, x_range=(lo, hi), y_range=(0, 1)).points(edge_df, "x", "y",
                                                                                                agg=ds.count())
        np.testing.assert_array_equal(ours.values, theirs.values)


@needs_ds
def test_fractional_unix_times_equal_datashader_at_a_zoom_of_1e6():
    # Unix times with fractions of a second over a day, a third of them within 20 ms of noon:
    # float32 offsets from the column's origin step by 1/256 s there, so views of a second and of
    # 86.4 ms (a zoom of 10^6) need view columns from an origin near them (raster/layout.h).
    rng = np.random.default_rng(11)
    n = 90000
    t = 1.7e9 + np.where(np.arange(n) % 3 == 0, rng.normal(43200, 0.02, n), rng.uniform(0, 86400, n))
    df = pd.DataFrame({"t": t, "y": rng.uniform(0, 1, n), "t2": 1.7e9 + rng.normal(43200, 0.02, n)})
    noon = 1.7e9 + 43200
    for half in (0.5, 0.0432):
        for y, yr in (("y", (0, 1)), ("t2", (noon - half, noon + half))):
            kw = dict(plot_width=640, plot_height=32, x_range=(noon - half, noon + half), y_range=yr)
            ours = amortile.Canvas(**kw).points(df, "t", y)
            theirs = ds.Canvas(**kw).points(df, "t", y, agg=ds.count())
            assert int(theirs.values.sum()) > 300
            np.testing.assert_array_equal(ours.values, theirs.values, err_msg=f"{half} s, {y}")


@needs_ds
def test_count_of_a_column_and_count_cat_equal_datashader():
    rng = np.random.default_rng(3)
    df = tricky_frame(np.float64, rng)
    df["z"] = rng.normal(size=len(df))
    df.loc[::5, "z"] = np.nan
    df["kind"] = pd.Categorical(rng.choice(["b", "a", "c"], len(df)), categories=["c", "a", "b"])
    cv, dcv = (m.Canvas(plot_width=80, plot_height=60, x_range=(0, 10), y_range=(0, 10)) for m in (amortile, ds))
    for agg in [ds.count("z"), amortile.count("z"), ds.count("x")]:
        theirs = dcv.points(df, "x", "y", agg=ds.count(agg.column))
        np.testing.assert_array_equal(cv.points(df, "x", "y", agg=agg).values, theirs.values)
    # Ranges from the data: x's extremes in rows that count("z") leaves out still bound x.
    wide = df.copy()
    wide.loc[0, ["x", "z"]] = [-7.5, np.nan]
    wide.loc[1, ["x", "z"]] = [31.0, np.nan]
    ours = amortile.Canvas(plot_width=80, plot_height=60).points(wide, "x", "y", agg=amortile.count("z"))
    theirs = ds.Canvas(plot_width=80, plot_height=60).points(wide, "x", "y", agg=ds.count("z"))
    assert ours.attrs["x_range"] == theirs.attrs["x_range"] == (-7.5, 31.0)
    np.testing.assert_array_equal(ours.values, theirs.values)
    for agg in [ds.count_cat("kind"), amortile.count_cat("kind")]:
        ours, theirs = cv.points(df, "x", "y", agg=agg), dcv.points(df, "x", "y", agg=ds.count_cat("kind"))
        assert ours.dims == theirs.dims
        assert list(ours.coords["kind"].values) == list(theirs.coords["kind"].values) == ["c", "a", "b"]
        np.testing.assert_array_equal(ours.values, theirs.values)
    # Rows of no category are no plane's; every plane is the count of its category's rows, for
    # 1-pixel points (one pass over the rows) and for discs (a render per category).
    df.loc[::9, "kind"] = np.nan
    for size in [1, 3]:
        ours = cv.points(df, "x", "y", agg=amortile.count_cat("kind"), point_size=size)
        assert ours.dtype == (np.uint32 if size == 1 else np.float32) and ours.shape == (60, 80, 3)
        for k, name in enumerate(["c", "a", "b"]):
            alone = cv.points(df[df["kind"] == name], "x", "y", agg=amortile.count(), point_size=size)
            assert int(alone.values.sum()) > 50
            np.testing.assert_array_equal(ours.values[:, :, k], alone.values, err_msg=f"size {size} {name}")


@needs_ds
def test_width_0_lines_equal_datashader(flights):
    cols = ["day", "hour", "delay", "distance"]
    df = flights[cols].astype("float64")   # Datashader wants one dtype for the y columns
    df.loc[::97, "hour"] = np.nan          # a NaN breaks a polyline
    for w, h, yr_ in [(300, 200, None), (301, 150, None), (1000, 97, None), (211, 120, (-200.0, 6000.0))]:
        ours = amortile.Canvas(plot_width=w, plot_height=h, y_range=yr_).line(df, x=np.arange(4), y=cols, axis=1)
        theirs = ds.Canvas(plot_width=w, plot_height=h, y_range=yr_).line(df, x=np.arange(4), y=cols, axis=1,
                                                                           agg=ds.count())
        assert ours.dims == theirs.dims and ours.dtype == theirs.dtype
        np.testing.assert_array_equal(ours.values, theirs.values, err_msg=f"{w}x{h}")
    # A range that cuts the lines: Datashader clips them at it, this renderer would drop them.
    with pytest.raises(NotImplementedError, match="clips"):
        amortile.Canvas(plot_width=100, plot_height=100, y_range=(0, 500)).line(df, x=np.arange(4), y=cols, axis=1)


@needs_ds
def test_datashaders_shade_takes_our_aggregate(flights):
    ours = amortile.Canvas(plot_width=200, plot_height=120).points(flights, "distance", "delay")
    theirs = ds.Canvas(plot_width=200, plot_height=120).points(flights, "distance", "delay")
    for how in ["eq_hist", "log", "linear"]:
        a, b = tf.shade(ours, how=how), tf.shade(theirs, how=how)
        np.testing.assert_array_equal(a.values, b.values)


def test_shade_is_the_command_lines_image(tmp_path, flights):
    agg = amortile.Canvas(plot_width=160, plot_height=100).points(flights, "distance", "delay")
    img = amortile.shade(agg, cmap="viridis", how="log")
    out = tmp_path / "cli.png"
    r = subprocess.run([AMORTILE, "render", "--data", str(FLIGHTS), "--x", "distance", "--y", "delay", "--size",
                        "160x100", "--cmap", "viridis", "--how", "log", "--out", str(out), "--quiet"], cwd=ROOT)
    assert r.returncode == 0
    from PIL import Image
    want = np.asarray(Image.open(out).convert("RGBA"))
    np.testing.assert_array_equal(img.to_numpy(), want)
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(np.asarray(Image.open(__import__("io").BytesIO(png))), want)


# ---- sources -----------------------------------------------------------------------------------

def test_dicts_2d_arrays_and_other_dtypes_give_the_same_counts():
    rng = np.random.default_rng(1)
    x = rng.integers(0, 100, 2000)
    y = rng.integers(0, 50, 2000)
    cv = amortile.Canvas(plot_width=50, plot_height=25, x_range=(0, 99), y_range=(0, 49))
    base = cv.points({"x": x.astype(np.float64), "y": y.astype(np.float64)}, "x", "y").values
    assert base.sum() == 2000
    for src, a, b in [({"x": x, "y": y}, "x", "y"),                               # int64
                      ({"x": x.astype(np.int16), "y": y.astype(np.uint8)}, "x", "y"),
                      (np.stack([x, y], axis=1).astype(np.float32), "c0", "c1"),  # strided float32
                      (np.stack([x, y], axis=1).astype(np.float64), 0, 1),        # strided float64
                      (pd.DataFrame({"x": x, "y": y.astype(np.float32)}), "x", "y")]:
        np.testing.assert_array_equal(cv.points(src, a, b).values, base)


# ---- memory and threads ------------------------------------------------------------------------

def _rss_kib():
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])


def _peak_kib():
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])


def test_contiguous_float_columns_are_not_copied():
    # Rendering reads the columns once into the device's table (PoCL: host memory, the size of the
    # float32 columns). A host copy of the columns on top would add as much again (float64: twice).
    n = 12_000_000
    rng = np.random.default_rng(5)
    cv = amortile.Canvas(plot_width=64, plot_height=64, x_range=(0, 1), y_range=(0, 1))
    cv.points({"x": np.zeros(10, np.float32), "y": np.zeros(10, np.float32)}, "x", "y")   # kernels built
    for dtype in (np.float32, np.float64):
        cols = {"x": rng.random(n).astype(dtype), "y": rng.random(n).astype(dtype)}
        Path("/proc/self/clear_refs").write_text("5")   # resets VmHWM to the current RSS
        before = _rss_kib()
        agg = cv.points(cols, "x", "y")
        grown = (_peak_kib() - before) * 1024
        device = 2 * n * 4                  # the float32 table on the device
        source = 2 * n * np.dtype(dtype).itemsize
        assert int(agg.values.sum()) == n
        # float32: the device's table only; float64: plus the float32 offsets (not a float64 copy).
        allowed = device * 1.25 if dtype == np.float32 else device * 2 + 0.25 * device
        assert grown < allowed, f"{np.dtype(dtype).name}: the render grew the peak by {grown / 1e6:.0f} MB " \
                                f"(columns {source / 1e6:.0f} MB, device table {device / 1e6:.0f} MB)"
        del cols, agg


def test_tables_of_one_size_one_after_another_each_give_their_own_counts():
    # The module takes the last table's block of packed columns again for the next table of the same
    # size: each render must read its own values, and a block a view still holds is not taken.
    rng = np.random.default_rng(11)
    n, w, h = 300_000, 120, 80   # over 2^18 rows: the columns packed on threads
    frames = [pd.DataFrame({"x": rng.random(n).astype(dt), "y": (rng.random(n) ** k).astype(dt)})
              for k, dt in [(1, np.float32), (3, np.float32), (2, np.float64), (5, np.float32)]]

    def expect(df):   # numpy's histogram of the same cells: both ends inclusive, row 0 = y's bottom
        x, y = df["x"].to_numpy(np.float64), df["y"].to_numpy(np.float64)
        return np.histogram2d(y, x, bins=(h, w), range=((0, 1), (0, 1)))[0]

    cv = amortile.Canvas(plot_width=w, plot_height=h, x_range=(0, 1), y_range=(0, 1))
    view = amortile.View(cv, frames[0], "x", "y", level=1)
    for df in frames[1:] + frames[::-1][:-1]:   # the view's table not last
        agg = cv.points(df, "x", "y")
        assert agg.dtype == np.uint32
        np.testing.assert_array_equal(agg.values, expect(df))
    np.testing.assert_array_equal(view.frame()[0].values, expect(frames[0]))


def test_a_splom_of_float64_columns_keeps_every_row_of_the_datas_own_ranges():
    # A column on axes of two sizes (a SPLOM's x and y) cannot be snapped to both grids; the float32
    # offsets of its extremes could round past its range's floats and fall off every panel (6-18 of
    # 20,000 rows a SPLOM were lost). Each row lies in the data's own ranges: in every panel.
    for seed in range(4):
        rng = np.random.default_rng(seed)
        d = {k: rng.normal(size=20_000) * 10.0 ** float(rng.integers(-3, 6)) + float(rng.integers(-10**6, 10**6))
             for k in "abcd"}
        s = amortile.Canvas(plot_width=400, plot_height=300).splom(d, list("abcd"))
        assert int(s.values.sum()) == 6 * 20_000, seed
        for k, (lo, hi) in s.attrs["ranges"].items():
            assert (lo, hi) == (float(d[k].min()), float(d[k].max()))


def test_the_gil_is_released_while_rendering(flights):
    big = pd.concat([flights] * 6, ignore_index=True)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    cv = amortile.Canvas(plot_width=800, plot_height=600)
    cv.points(big, "distance", "delay")   # kernels built
    t.start()
    time.sleep(0.05)
    start = time.perf_counter()
    agg = cv.points(big, "distance", "delay", point_size=4)   # a long render
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    # The other thread ran throughout: about one tick per millisecond of the render.
    assert len(during) >= 0.3 * (end - start) * 1000, (len(during), end - start)
    assert float(agg.values.sum()) > 0


def test_two_threads_render_two_canvases(flights):
    a = amortile.Canvas(plot_width=200, plot_height=100)
    b = amortile.Canvas(plot_width=150, plot_height=150, x_range=(0, 3000), y_range=(-60, 200))
    want_a = a.points(flights, "distance", "delay").values
    want_b = b.points(flights, "distance", "delay", point_size=2).values
    results, errors = {}, []

    def run(name, cv, ps):
        try:
            for _ in range(5):
                results.setdefault(name, []).append(cv.points(flights, "distance", "delay", point_size=ps).values)
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=("a", a, 1)), threading.Thread(target=run, args=("b", b, 2))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for v in results["a"]:
        np.testing.assert_array_equal(v, want_a)
    for v in results["b"]:
        np.testing.assert_array_equal(v, want_b)


# ---- amortized views ---------------------------------------------------------------------------

def test_a_view_converges_to_the_native_aggregate_and_pans(flights, tmp_path):
    cv = amortile.Canvas(plot_width=160, plot_height=90)
    view = amortile.View(cv, flights, "distance", "delay", level=2)
    infos = [view.frame()[1] for _ in range(4)]
    assert [i["level"] for i in infos] == [2, 2, 2, 2]
    assert infos[-1]["converged"] and not infos[0]["converged"]
    agg, info = view.frame()
    np.testing.assert_array_equal(agg.values, cv.points(flights, "distance", "delay").values.astype(np.float32))
    # A pan by whole pixels converges to the native render of the moved camera (the CLI's camera path).
    view.pan(7, -3)
    for _ in range(5):
        agg, info = view.frame()
    assert info["camera"] == (1.0, 7.0, -3.0) and info["converged"]
    path = tmp_path / "path.json"
    path.write_text('[{"frames": 1, "pan_px": [7, -3]}]')
    want = cli_aggregate(tmp_path, "--data", str(FLIGHTS), "--x", "distance", "--y", "delay", "--size", "160x90",
                         "--amort", "1", "--camera-path", str(path))
    np.testing.assert_array_equal(agg.values[::-1], want)
    # The coordinates follow the camera: moved right by 7 px, the left edge shows smaller values.
    assert agg.coords["distance"].values[0] < cv.points(flights, "distance", "delay").coords["distance"].values[0]
    view.zoom(2.0)
    assert view.camera[0] == 2.0
    _, info = view.frame(level="auto", target_fps=30)
    assert 1 <= info["level"] <= 64
    view.refresh()
    _, info = view.frame(level=3)
    assert info["level"] == 3 and not info["converged"]


def test_a_view_of_float64_decimals_converges_to_the_aggregate():
    # A view's table gets the aggregate's float64 offsets (snapped to the native camera's axes): the
    # converged frame is Canvas.points' (which equals Datashader's), extremes and cell edges included
    # (without: 3 rows lost, 5 pixels off).
    rng = np.random.default_rng(4)
    n = 200_000
    d = {"x": rng.random(n) * 1e-3 + 12345.678, "y": rng.random(n) * 7.1 + 0.3}
    cv = amortile.Canvas(plot_width=300, plot_height=200)
    want = cv.points(d, "x", "y").values
    for level in [1, 2]:
        view = amortile.View(cv, d, "x", "y", level=level)
        for _ in range(level * level):
            agg, info = view.frame()
        assert info["converged"]
        np.testing.assert_array_equal(agg.values, want.astype(agg.dtype), err_msg=f"level {level}")


def test_a_count_cat_view_converges_to_count_cat_per_category_and_pans(flights):
    """View(agg=count_cat): each frame is (y, x, category); after a cycle at rest, and after a pan and
    a cycle, every category's plane is Canvas.points(count_cat)'s of that camera."""
    df = flights.assign(region=pd.Categorical(flights["origin"].str[0]))
    cv = amortile.Canvas(plot_width=120, plot_height=80)
    view = amortile.View(cv, df, "distance", "delay", agg=amortile.count_cat("region"), point_size=2, level=2)
    for _ in range(4):
        agg, info = view.frame()
    want = cv.points(df, "distance", "delay", agg=amortile.count_cat("region"), point_size=2)
    assert info["converged"] and agg.dims == want.dims == ("delay", "distance", "region")
    assert list(agg.coords["region"].values) == list(want.coords["region"].values) == sorted(set(df["region"]))
    np.testing.assert_array_equal(agg.values, want.values)
    assert (want.values.sum(axis=(0, 1)) > 0).sum() > 3   # several categories drawn, each apart
    view.pan(5, 2)
    for _ in range(5):
        agg, info = view.frame()
    moved = np.zeros_like(want.values)
    moved[:-2, 5:] = want.values[2:, :-5]   # rows y-up: down 2 px is 2 rows lower; right 5 px
    assert info["converged"] and info["camera"] == (1.0, 5.0, 2.0)
    np.testing.assert_array_equal(agg.values[:-2, 5:], moved[:-2, 5:])


# ---- errors ------------------------------------------------------------------------------------

def test_bad_input_raises_the_right_exception_naming_the_problem(flights):
    cv = amortile.Canvas(plot_width=100, plot_height=80)
    with pytest.raises(ValueError, match="unknown column 'distnce'"):
        cv.points(flights, "distnce", "delay")
    with pytest.raises(ValueError, match="dtype"):
        cv.points({"x": np.array(["a", "b"]), "y": np.zeros(2)}, "x", "y")
    with pytest.raises(ValueError, match="x-range 1.0,1.0: MIN must be less than MAX"):
        amortile.Canvas(plot_width=10, plot_height=10, x_range=(1, 1)).points(flights, "distance", "delay")
    with pytest.raises(ValueError, match="plot_width"):
        amortile.Canvas(plot_width=0, plot_height=10)
    with pytest.raises(ValueError, match="rows"):
        cv.points({"x": np.zeros(3), "y": np.zeros(4)}, "x", "y")
    # No rows and no ranges: Datashader's empty aggregate on (-1, 1) (test_degenerate_tables_as_datashader).
    none = cv.points({"x": np.zeros(0), "y": np.zeros(0)}, "x", "y")
    assert int(none.values.sum()) == 0 and none.attrs["x_range"] == (-1.0, 1.0)
    # No rows but both ranges given: an empty image (the command line's too).
    empty = amortile.Canvas(plot_width=10, plot_height=8, x_range=(0, 1), y_range=(0, 1))
    assert int(empty.points({"x": np.zeros(0), "y": np.zeros(0)}, "x", "y").values.sum()) == 0
    with pytest.raises(ValueError, match="x and y are both column 'delay'"):
        cv.points(flights, "delay", "delay")
    with pytest.raises(NotImplementedError, match="sum"):
        cv.points(flights, "distance", "delay", agg=ds.sum("delay") if ds else type("sum", (), {})())
    with pytest.raises(NotImplementedError, match="axis=0"):
        cv.line(flights, "distance", "delay")
    dev = amortile.Device()
    closed = amortile.Canvas(plot_width=10, plot_height=10, device=dev)
    dev.close()
    with pytest.raises(RuntimeError, match="closed"):
        closed.points(flights, "distance", "delay")
    with pytest.raises(ValueError, match="device"):
        amortile.Device("no-such-device-anywhere")


@needs_ds
def test_ranges_from_the_data_skip_missing_values_and_refuse_infinities():
    rng = np.random.default_rng(5)
    df = pd.DataFrame({"x": rng.normal(size=5000) * 1e3 + 7, "y": rng.normal(size=5000)})
    for holes in [False, True]:
        if holes:
            df.loc[::17, "x"] = np.nan
            df.loc[5::23, "y"] = np.nan
        ours = amortile.Canvas(plot_width=90, plot_height=70).points(df, "x", "y")
        theirs = ds.Canvas(plot_width=90, plot_height=70).points(df, "x", "y", agg=ds.count())
        assert ours.attrs["x_range"] == theirs.attrs["x_range"] and ours.attrs["y_range"] == theirs.attrs["y_range"]
        np.testing.assert_array_equal(ours.values, theirs.values)
        assert int(ours.values.sum()) == int((df["x"].notna() & df["y"].notna()).sum())
    for bad in [np.inf, -np.inf]:
        df.loc[3, "y"] = bad
        with pytest.raises(ValueError, match="column 'y' holds infinite values"):
            amortile.Canvas(plot_width=90, plot_height=70).points(df, "x", "y")
