"""Amortile from Python, in Datashader's vocabulary.

    import amortile as ds                      # where the code said: import datashader as ds
    cv = ds.Canvas(plot_width=1920, plot_height=1080)
    agg = cv.points(df, "distance", "delay")   # an xarray.DataArray of uint32 counts, y ascending
    img = ds.shade(agg, cmap="fire", how="eq_hist")

The scene is built and checked by the same library as `amortile render` (api/options.h), so the
aggregates are the command line's `--aggregate` bits, and Datashader's for points and width-0 lines.
"""
from __future__ import annotations

import threading
import uuid

import numpy as np

from . import _core

__all__ = ["Canvas", "View", "Image", "Device", "count", "count_cat", "shade", "devices"]

try:  # xarray is optional: without it, aggregates are NumPy arrays
    import xarray as _xr
except ImportError:  # pragma: no cover - exercised only without xarray
    _xr = None


# ---- devices ---------------------------------------------------------------------------------

def devices():
    """Every OpenCL device as 'INDEX: PLATFORM: DEVICE (TYPE, VERSION)'; pass the index or part of the
    name as device=."""
    return list(_core.devices())


class Device:
    """An OpenCL device and its context (compiled kernels, buffers), shared by the canvases that name
    it. close() releases it; using it afterwards raises RuntimeError."""

    def __init__(self, selector: str | int | None = None):
        self.selector = "" if selector is None else str(selector)
        self._ctx = _core.Context(self.selector)

    @property
    def name(self):
        return self._ctx.device

    @property
    def closed(self):
        return self._ctx.closed

    def close(self):
        self._ctx.close()

    def __repr__(self):
        return f"amortile.Device({self.selector!r}{', closed' if self.closed else ''})"


_devices: dict[str, Device] = {}
_devices_lock = threading.Lock()


def _device(device) -> Device:
    if isinstance(device, Device):
        return device
    key = "" if device is None else str(device)
    with _devices_lock:
        d = _devices.get(key)
        if d is None or d.closed:
            d = _devices[key] = Device(key)
        return d


# ---- reductions ------------------------------------------------------------------------------

class count:
    """Rows per pixel; count(column) counts only rows where that column is not NaN."""

    def __init__(self, column: str | None = None):
        self.column = column

    def __repr__(self):
        return f"count({self.column!r})" if self.column else "count()"


class count_cat:
    """Rows per pixel and category of a categorical (or string) column."""

    def __init__(self, column: str):
        self.column = column

    def __repr__(self):
        return f"count_cat({self.column!r})"


def _reduction(agg):
    """('count', column or None) or ('count_cat', column); Datashader's own objects are accepted."""
    if agg is None:
        return "count", None
    if isinstance(agg, count):
        return "count", agg.column
    if isinstance(agg, count_cat):
        return "count_cat", agg.column
    t = type(agg)
    module = getattr(t, "__module__", "") or ""
    if module.startswith("datashader"):
        if t.__name__ == "count":
            return "count", getattr(agg, "column", None)
        if t.__name__ == "count_cat":
            return "count_cat", agg.column
    raise NotImplementedError(
        f"the reduction {module + '.' if module else ''}{t.__name__} is not one amortile draws; "
        "use count(), count(column) or count_cat(column)")


# ---- sources ---------------------------------------------------------------------------------

def _names(source):
    if isinstance(source, dict):
        return list(source)
    if isinstance(source, np.ndarray):
        return [f"c{k}" for k in range(source.shape[1])] if source.ndim == 2 else []
    columns = getattr(source, "columns", None)
    return [str(c) for c in columns] if columns is not None else []


def _raw(source, name):
    """The column `name` of a DataFrame, a dict of arrays or a 2-D array (columns c0, c1, ... or their
    index), as it is."""
    if isinstance(source, np.ndarray):
        if source.ndim != 2:
            raise ValueError(f"a NumPy source must be 2-D (rows x columns); this one has shape {source.shape}")
        k = name if isinstance(name, (int, np.integer)) else (
            int(name[1:]) if isinstance(name, str) and name[:1] == "c" and name[1:].isdigit() else None)
        if k is None or not 0 <= k < source.shape[1]:
            raise ValueError(f"unknown column {name!r}: a 2-D array's columns are c0..c{source.shape[1] - 1}")
        return source[:, k]
    try:
        return source[name]
    except (KeyError, IndexError, TypeError):
        pass
    raise ValueError(f"unknown column {name!r}; the source has: {', '.join(map(str, _names(source))) or 'no columns'}")


def _columns(source, names):
    """{canonical name: float32/float64 array} of the named columns (2-D arrays: c0, c1, ...)."""
    out = {}
    for n in names:
        raw = _raw(source, n)
        key = f"c{int(n) if not isinstance(n, str) else int(n[1:])}" if isinstance(source, np.ndarray) else str(n)
        out[key] = _numeric(key, raw)
    return out


def _numeric(name, col):
    """A float32 or float64 1-D array for the library: float32 and float64 as they are (no copy where
    contiguous), other numbers converted to float64, datetimes to int64 nanoseconds (as Datashader)."""
    dtype = getattr(col, "dtype", None)
    if dtype is not None and str(dtype) == "category":
        raise ValueError(f"column {name!r} is categorical: use it with count_cat({name!r}), not as an axis")
    a = col.to_numpy() if hasattr(col, "to_numpy") else np.asarray(col)
    if a.ndim != 1:
        raise ValueError(f"column {name!r} must be 1-D; it has shape {a.shape}")
    if a.dtype == np.float32:
        return a if a.flags.c_contiguous else np.ascontiguousarray(a)
    if a.dtype == np.float64:
        return a
    if np.issubdtype(a.dtype, np.datetime64):
        return a.astype("datetime64[ns]").astype(np.int64).astype(np.float64)
    if np.issubdtype(a.dtype, np.bool_) or np.issubdtype(a.dtype, np.number):
        return a.astype(np.float64)
    raise ValueError(f"column {name!r} has dtype {a.dtype}, not numbers: give a numeric column "
                     "(strings and categories only as count_cat's column)")


def _categorical(name, col):
    """Float codes (NaN for missing) and the category names, in the column's own category order."""
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover
        pd = None
    if pd is not None and isinstance(getattr(col, "dtype", None), pd.CategoricalDtype):
        codes = col.cat.codes.to_numpy()
        cats = [str(c) for c in col.cat.categories]
    else:
        a = np.asarray(col)
        if a.dtype.kind not in "OUS":
            raise ValueError(f"count_cat({name!r}) needs a categorical or string column; it has dtype {a.dtype}")
        uniq, codes = np.unique(a.astype(str), return_inverse=True)
        cats = [str(c) for c in uniq]
    f = codes.astype(np.float32)
    f[codes < 0] = np.nan
    return f, cats


def _array_span(a, name):
    """A column's range as the library takes it from the data (python/_core.cpp fill_data_ranges, for
    the columns it is given as they are): min..max of its finite values, widened by 1 both ways when
    that is one value, (-1, 1) with none (Datashader's)."""
    if a.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(a.min()), float(a.max())   # two passes; NaN or an infinity shows in them
    if np.isfinite(lo) and np.isfinite(hi):
        return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)
    if np.isinf(a).any():
        raise ValueError(f"column {name!r} holds infinite values; give an explicit range")
    fin = a[np.isfinite(a)]
    if fin.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(fin.min()), float(fin.max())
    return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)


def _float_text(v):
    return repr(float(v))


def _range_text(r, what):
    if r is None:
        return None
    try:
        lo, hi = float(r[0]), float(r[1])
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"{what} must be (min, max); got {r!r}") from None
    return f"{_float_text(lo)},{_float_text(hi)}"


# ---- results ---------------------------------------------------------------------------------

def _pixel_centres(lo, hi, n):
    # Datashader's LinearAxis.compute_index: inverse of x * s + t at pixel centres.
    s = n / (hi - lo)
    t = -lo * s
    return ((np.arange(n) + 0.5) - t) / s


def _data_array(counts, x, y, xr_, yr_, extra=None):
    """Datashader's shape of an aggregate: dims (y, x[, category]), y ascending."""
    if _xr is None:
        return counts
    h, w = counts.shape[:2]
    dims = [y, x]
    coords = {x: _pixel_centres(xr_[0], xr_[1], w), y: _pixel_centres(yr_[0], yr_[1], h)}
    if extra is not None:
        dims.append(extra[0])
        coords[extra[0]] = extra[1]
    return _xr.DataArray(counts, dims=dims, coords=coords, attrs={"x_range": tuple(xr_), "y_range": tuple(yr_)})


def _up(a):
    """Row 0 = the top (the library's) -> row 0 = the bottom (y ascending, Datashader's)."""
    return np.ascontiguousarray(a[::-1])


# ---- canvas ----------------------------------------------------------------------------------

class Canvas:
    """Datashader's Canvas: plot_width x plot_height pixels over x_range x y_range (None: the data's
    min..max). device= an index or part of a name (amortile.devices()), or a Device."""

    def __init__(self, plot_width=600, plot_height=600, x_range=None, y_range=None,
                 x_axis_type="linear", y_axis_type="linear", device=None):
        for name, v in (("plot_width", plot_width), ("plot_height", plot_height)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not 1 <= v <= 32768:
                raise ValueError(f"{name} must be a whole number of pixels, 1..32768; got {v!r}")
        for name, t in (("x_axis_type", x_axis_type), ("y_axis_type", y_axis_type)):
            if t != "linear":
                raise NotImplementedError(f"{name}={t!r}: amortile draws linear axes only")
        self.plot_width, self.plot_height = int(plot_width), int(plot_height)
        self.x_range = None if x_range is None else tuple(float(v) for v in x_range)
        self.y_range = None if y_range is None else tuple(float(v) for v in y_range)
        _range_text(self.x_range, "x_range")
        _range_text(self.y_range, "y_range")
        self.device = _device(device)

    def _size(self):
        return f"{self.plot_width}x{self.plot_height}"

    def _scatter(self, source, x, y, agg, point_size):
        kind, column = _reduction(agg)
        cols = _columns(source, [x, y])
        if len(cols) != 2:   # an xarray.DataArray cannot have two dims of one name (Datashader fails the same way)
            raise ValueError(f"x and y are both column {x!r}: the aggregate's dims need two names; "
                             "draw it against a copy of itself under another name")
        x, y = list(cols)
        cats = {}
        options = {"plot": "scatter", "x": x, "y": y, "size": self._size(), "margin": "0",
                   "point-size": _float_text(point_size)}
        # Ranges from the data as Datashader takes them, the values' own min and max in double: the
        # module's C++ finds them as it stores the columns.
        if self.x_range is not None:
            options["x-range"] = _range_text(self.x_range, "x_range")
        if self.y_range is not None:
            options["y-range"] = _range_text(self.y_range, "y_range")
        if kind == "count" and column is not None and column not in (x, y):
            # count(column): rows where that column is NaN are not drawn, x made NaN there; x's range
            # stays the whole column's (Datashader's bounds do not depend on the reduction).
            if self.x_range is None:
                options["x-range"] = _range_text(_array_span(cols[x], x), "x_range")
            mask = np.isnan(_numeric(column, _raw(source, column)))
            cols[x] = np.where(mask, np.nan, cols[x]).astype(cols[x].dtype, copy=False)
        if kind == "count_cat":
            codes, names = _categorical(column, _raw(source, column))
            cols[column] = codes
            cats[column] = names
            options["color-by"] = column
        return kind, column, cols, cats, options

    def points(self, source, x, y, agg=None, point_size=1):
        """Counts of the rows (x, y) per pixel: an xarray.DataArray (dims (y, x), y ascending, uint32;
        float32 coverage for point_size > 1), or with count_cat dims (y, x, column)."""
        if _is_dask(source):
            return _dask_points(self, source, x, y, agg, point_size)
        kind, column, cols, cats, options = self._scatter(source, x, y, agg, point_size)
        x, y = options["x"], options["y"]
        total, per, ranges, _ = self.device._ctx.aggregate(options, cols, cats, stacked=kind == "count_cat")
        xr_, yr_ = ranges[x], ranges[y]
        if kind == "count_cat":   # (y, x, column), y ascending already
            return _data_array(per, x, y, xr_, yr_, (column, cats[column]))
        return _data_array(_up(total), x, y, xr_, yr_)

    def line(self, source, x, y, agg=None, axis=0, line_width=0):
        """axis=1: parallel coordinates, one polyline per row through the columns y at the positions x
        (evenly spaced, as np.arange(len(y))), all on one y range (the canvas's, else the columns'
        min..max), as Datashader's Canvas.line(df, x=positions, y=columns, axis=1). line_width=0
        draws aliased 1-pixel lines (Datashader's), > 0 anti-aliased ones."""
        if axis != 1:
            raise NotImplementedError(
                "line(axis=0) (one polyline through the rows) is not drawn by amortile; "
                "axis=1 draws parallel coordinates")
        kind, column = _reduction(agg)
        if kind != "count" or column is not None:
            raise NotImplementedError("line() aggregates with count() only")
        if isinstance(y, str) or len(y) < 2:
            raise ValueError("line(axis=1) needs y = a list of two or more columns")
        xs = np.asarray(x, dtype=np.float64)
        if xs.shape != (len(y),):
            raise ValueError(f"line(axis=1) needs one x position per y column: {len(y)} columns, x={x!r}")
        steps = np.diff(xs)
        if not (steps > 0).all() or not np.allclose(steps, steps[0], rtol=0, atol=abs(steps[0]) * 1e-12):
            raise NotImplementedError("line(axis=1) draws evenly spaced, increasing x positions only")
        if self.x_range is not None and tuple(self.x_range) != (xs[0], xs[-1]):
            raise NotImplementedError("line(axis=1) spans the x positions exactly: give x_range=None or "
                                      f"({xs[0]}, {xs[-1]})")
        if _is_dask(source):
            return _dask_line(self, source, xs, y, line_width)
        cols = _columns(source, y)
        yr_ = self._line_range(cols)
        options = {"plot": "pcp", "columns": ",".join(cols), "size": self._size(), "margin": "0",
                   "line-width": _float_text(line_width), "y-range": _range_text(yr_, "y_range")}
        total, _, _, _ = self.device._ctx.aggregate(options, cols, {})
        return _data_array(_up(total), "x", "y", (float(xs[0]), float(xs[-1])), yr_)

    def _line_range(self, cols, span=None):
        """The y range of parallel coordinates: the canvas's, else the columns' min..max. A canvas range
        must hold every value: Datashader clips the lines that leave it, this renderer drops them."""
        if span is None:
            lo = min((float(np.nanmin(a)) for a in cols.values() if np.isfinite(a).any()), default=np.inf)
            hi = max((float(np.nanmax(a)) for a in cols.values() if np.isfinite(a).any()), default=-np.inf)
        else:
            lo, hi = span
        if self.y_range is None:   # Datashader's: (-1, 1) with no values, widened by 1 around one value
            if not lo <= hi:
                return (-1.0, 1.0)
            return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)
        if lo <= hi and (lo < self.y_range[0] or hi > self.y_range[1]):
            raise NotImplementedError(
                f"line(axis=1) with y_range={self.y_range}: the columns span {lo}..{hi}; Datashader clips the "
                "lines that leave the range, amortile would drop them: give y_range=None or one that holds them")
        return self.y_range

    def splom(self, source, columns, agg=None, point_size=1):
        """Every pair i < j of `columns` (x = column i, y = column j) in the lower-left triangle of a
        (d-1) x (d-1) grid, in one pass: the whole image's counts, dims (y, x) in pixels (y ascending);
        attrs name the columns and each panel's pixel box."""
        kind, column = _reduction(agg)
        if kind != "count" or column is not None:
            raise NotImplementedError("splom() aggregates with count() only")
        if _is_dask(source):
            total, ranges = _dask_splom(self, source, columns, point_size)
        else:
            cols = _columns(source, columns)
            options = {"plot": "splom", "columns": ",".join(cols), "size": self._size(),
                       "point-size": _float_text(point_size)}
            total, _, ranges, _ = self.device._ctx.aggregate(options, cols, {})
        out = _up(total)
        if _xr is None:
            return out
        h, w = out.shape
        return _xr.DataArray(out, dims=["y", "x"], coords={"x": np.arange(w), "y": np.arange(h)},
                             attrs={"columns": list(columns), "ranges": {k: tuple(v) for k, v in ranges.items()}})


# ---- Dask: each partition's integer aggregate on the worker that holds it, summed in a tree ------

def _is_dask(source):
    return type(source).__module__.split(".")[0] in ("dask", "dask_expr") and hasattr(source, "to_delayed")


def _partition_stats(pdf, index, names):
    """Per column of one partition: (finite min, finite max, whether every value is a float32 as it is)."""
    try:
        out = []
        for n in names:
            a = _numeric(n, _raw(pdf, n))
            fin = a[np.isfinite(a)]
            exact = a.dtype == np.float32 or bool(np.all((a.astype(np.float32).astype(np.float64) == a) | np.isnan(a)))
            out.append((float(fin.min()) if fin.size else np.inf, float(fin.max()) if fin.size else -np.inf, exact))
        return out
    except Exception as e:
        raise type(e)(f"partition {index}: {e}") from e


def _dask_stats(ddf, names):
    """Per column, over all partitions: (min, max) of the values and the origin the whole column gets
    in one table (0 when every value is a float32 as it is), so that every partition maps and stores its
    rows as one table would."""
    import dask
    run = uuid.uuid4().hex
    parts = _compute("reading the partitions' ranges", [
        dask.delayed(_partition_stats)(p, i, names, dask_key_name=f"amortile-ranges-partition-{i}-{run}")
        for i, p in enumerate(ddf.to_delayed())])
    stats = {}
    for k, n in enumerate(names):
        lo = min(p[k][0] for p in parts)
        hi = max(p[k][1] for p in parts)
        exact = all(p[k][2] for p in parts)
        origin = 0.0 if exact or not lo <= hi else _core.choose_origin(lo, hi)
        stats[n] = (lo if lo <= hi else np.nan, hi if lo <= hi else np.nan, origin)
    return stats


def _data_span(lo, hi, name):
    # The library's data_range: min..max, widened by 1 both ways when it is one value; (-1, 1), as
    # Datashader's, with no values.
    if not lo <= hi:
        return (-1.0, 1.0)
    return (lo - 1.0, hi + 1.0) if lo == hi else (lo, hi)


def _partition_raw(pdf, index, selector, options, names, origins, count_column, cat):
    """One partition's fixed-point aggregate (uint64; with count_cat (K, H, W)), on the worker."""
    try:
        cols = _columns(pdf, names)
        if count_column is not None:
            mask = np.isnan(_numeric(count_column, _raw(pdf, count_column)))
            x = names[0]
            cols[x] = np.where(mask, np.nan, cols[x]).astype(cols[x].dtype, copy=False)
        cats = {}
        if cat is not None:
            column, names_ = cat
            col = pdf[column]
            codes = pd_codes(col, names_)
            cols[column] = codes
            cats[column] = names_
        total, per, _, _ = _device(selector)._ctx.aggregate(options, cols, cats, origins, True)
        return np.stack(per) if cat is not None else total
    except Exception as e:
        raise type(e)(f"partition {index}: {e}") from e


def pd_codes(col, categories):
    """Codes of a column's values in `categories` (NaN for missing or unknown values)."""
    import pandas as pd
    codes = pd.Categorical(np.asarray(col.astype(object) if hasattr(col, "astype") else col),
                           categories=categories).codes
    f = codes.astype(np.float32)
    f[codes < 0] = np.nan
    return f


def _dask_sum(ddf, canvas, options, names, origins, count_column=None, cat=None):
    import dask
    run = uuid.uuid4().hex
    each = [dask.delayed(_partition_raw)(p, i, canvas.device.selector, options, names, origins, count_column, cat,
                                         dask_key_name=f"amortile-render-partition-{i}-{run}")
            for i, p in enumerate(ddf.to_delayed())]
    parts = each
    while len(parts) > 1:   # a tree of pairwise integer sums, as Datashader reduces Dask partitions
        parts = [dask.delayed(np.add)(parts[i], parts[i + 1]) if i + 1 < len(parts) else parts[i]
                 for i in range(0, len(parts), 2)]
    return _compute("rendering the partitions", parts[:1], each)[0]


def _compute(what, tasks, partitions=None):
    """dask.compute of the tasks (by default each one a partition's), with a worker that died said in
    so many words: distributed's KilledWorker (the scheduler gave up retrying a task on other workers)
    becomes a RuntimeError that names the task and the partition whose work it was (the one of
    `partitions`, the per-partition tasks, that needs it: loading the partition or rendering it)."""
    import dask
    try:
        return dask.compute(*tasks)
    except Exception as e:
        if type(e).__name__ != "KilledWorker":
            raise
        key = e.args[0] if e.args else None
        which = _partitions_needing(key, tasks if partitions is None else partitions)
        on = f" partition {which[0]}" if len(which) == 1 else f" partitions {which}" if which else " the partitions"
        raise RuntimeError(f"a Dask worker died while {what}: the task {key!r}, the work of{on}, killed "
                           f"every worker that ran it, so nothing was rendered ({e})") from e


def _partitions_needing(key, tasks):
    """The indices of the tasks whose graphs hold `key`."""
    from dask.optimization import cull
    dsk = {}
    for t in tasks:
        dsk.update(dict(t.__dask_graph__()))
    return [i for i, t in enumerate(tasks) if key in cull(dsk, [t.key])[0]]


def _dask_points(canvas, ddf, x, y, agg, point_size):
    kind, column = _reduction(agg)
    x, y = str(x), str(y)
    stats = _dask_stats(ddf, [x, y])
    xr_ = canvas.x_range or _data_span(stats[x][0], stats[x][1], x)
    yr_ = canvas.y_range or _data_span(stats[y][0], stats[y][1], y)
    options = {"plot": "scatter", "x": x, "y": y, "size": canvas._size(), "margin": "0",
               "point-size": _float_text(point_size), "x-range": _range_text(xr_, "x_range"),
               "y-range": _range_text(yr_, "y_range")}
    origins = {n: stats[n][2] for n in (x, y)}
    count_column = column if kind == "count" and column is not None and column not in (x, y) else None
    cat = None
    if kind == "count_cat":
        col = ddf[column]
        if str(col.dtype) == "category":
            names = [str(c) for c in col.cat.as_known().cat.categories]
        else:
            names = sorted(str(v) for v in col.dropna().unique().compute())
        cat = (column, names)
        options["color-by"] = column
    raw = _dask_sum(ddf, canvas, options, [x, y], origins, count_column, cat)
    if cat is not None:
        stack = np.stack([_up(_core.from_raw(np.ascontiguousarray(r))) for r in raw], axis=-1)
        return _data_array(stack, x, y, xr_, yr_, (column, cat[1]))
    return _data_array(_up(_core.from_raw(raw)), x, y, xr_, yr_)


def _dask_line(canvas, ddf, xs, y, line_width):
    y = [str(c) for c in y]
    stats = _dask_stats(ddf, y)
    finite = [(stats[c][0], stats[c][1]) for c in y if stats[c][0] <= stats[c][1]]
    span = (min(a for a, _ in finite), max(b for _, b in finite)) if finite else (np.inf, -np.inf)
    yr_ = canvas._line_range({}, span)
    options = {"plot": "pcp", "columns": ",".join(y), "size": canvas._size(), "margin": "0",
               "line-width": _float_text(line_width), "y-range": _range_text(yr_, "y_range")}
    raw = _dask_sum(ddf, canvas, options, y, {c: stats[c][2] for c in y})
    return _data_array(_up(_core.from_raw(raw)), "x", "y", (float(xs[0]), float(xs[-1])), yr_)


def _dask_splom(canvas, ddf, columns, point_size):
    columns = [str(c) for c in columns]
    stats = _dask_stats(ddf, columns)
    ranges = {c: _data_span(stats[c][0], stats[c][1], c) for c in columns}
    options = {"plot": "splom", "columns": ",".join(columns), "size": canvas._size(),
               "point-size": _float_text(point_size),
               "ranges": ";".join(_range_text(ranges[c], "range") for c in columns)}
    raw = _dask_sum(ddf, canvas, options, columns, {c: stats[c][2] for c in columns})
    return _core.from_raw(raw), ranges


# ---- shading ---------------------------------------------------------------------------------

class Image:
    """An RGBA image (row 0 = the top, as shown); shows itself in a notebook."""

    def __init__(self, rgba):
        self.data = rgba

    def to_numpy(self):
        return self.data

    def __array__(self, dtype=None, copy=None):
        return self.data if dtype is None else self.data.astype(dtype)

    @property
    def shape(self):
        return self.data.shape

    def _repr_png_(self):
        return bytes(_core.encode_png(self.data))

    def save(self, path):
        """Writes the image as a PNG file."""
        with open(path, "wb") as f:
            f.write(self._repr_png_())

    def to_pil(self):
        from PIL import Image as PILImage
        return PILImage.fromarray(self.data, "RGBA")


def shade(agg, cmap="fire", how="eq_hist", background=None):
    """Shades an aggregate (this module's or any (y, x) array, y ascending) with the renderer's
    colormaps (viridis, inferno, magma, plasma, fire, greys, ...) and transfer functions (linear, log,
    cbrt, eq_hist); a (y, x, category) count_cat aggregate mixes the categories' colours."""
    values = np.asarray(agg.values if hasattr(agg, "values") and hasattr(agg, "dims") else agg)
    bg = "transparent" if background is None else str(background)
    if not isinstance(cmap, str):
        raise NotImplementedError("cmap must be the name of one of the renderer's colormaps")
    if values.ndim == 2:
        top = np.ascontiguousarray(values[::-1], dtype=np.float32)
        return Image(_core.shade(top, how, cmap, bg))
    if values.ndim == 3:
        per = np.ascontiguousarray(np.moveaxis(values[::-1], -1, 0), dtype=np.float32)
        return Image(_core.shade_categorical(per, how, bg))
    raise ValueError(f"shade needs a 2-D aggregate or a 3-D count_cat one; got shape {values.shape}")


# ---- amortized views -------------------------------------------------------------------------

class View:
    """An amortized view of a canvas's scene: frames at 1/level resolution reconstructed into the
    native image (exact once the camera rests for level^2 frames), a camera that pans and zooms.
    plot: 'points' (x, y), 'line' (y = columns, axis=1), or 'splom' (columns)."""

    def __init__(self, canvas: Canvas, source, x=None, y=None, plot="points", columns=None, agg=None,
                 point_size=1, line_width=0, level=4, mode="isotropic", target_fps=None):
        self.canvas = canvas
        self._cat = None
        if plot == "points":
            kind, column, cols, cats, options = canvas._scatter(source, x, y, agg, point_size)
            if kind == "count_cat":   # frames of dims (y, x, column), one amortized aggregate per category
                self._cat = (column, cats[column])
            self._axes = (options["x"], options["y"])
        elif plot == "line":
            cols = _columns(source, y)
            yr_ = canvas._line_range(cols)
            options = {"plot": "pcp", "columns": ",".join(cols), "size": canvas._size(), "margin": "0",
                       "line-width": _float_text(line_width), "y-range": _range_text(yr_, "y_range")}
            cats = {}
            self._axes = None
        elif plot == "splom":
            cols = _columns(source, columns)
            options = {"plot": "splom", "columns": ",".join(cols), "size": canvas._size(),
                       "point-size": _float_text(point_size)}
            cats = {}
            self._axes = None
        else:
            raise ValueError(f"plot={plot!r}: use 'points', 'line' or 'splom'")
        options["amort"] = "auto" if level == "auto" else str(level)
        if target_fps is not None:
            options["target-fps"] = _float_text(target_fps)
        options["mode"] = mode
        self._view = _core.View(canvas.device._ctx, options, cols, cats, canvas.plot_width, canvas.plot_height)
        self._ranges = self._view.ranges()

    @property
    def camera(self):
        """(zoom, offset x, offset y): screen = zoom * rest + offset, in pixels."""
        return self._view.camera

    def pan(self, dx, dy):
        """Moves the picture by (dx, dy) pixels (positive dx: right, positive dy: down)."""
        self._view.pan(float(dx), float(dy))

    def zoom(self, factor, about=None):
        """Zooms by `factor` about the pixel `about` (default: the centre)."""
        ax, ay = about if about is not None else (self.canvas.plot_width / 2, self.canvas.plot_height / 2)
        self._view.zoom(float(factor), float(ax), float(ay))

    def refresh(self):
        """Drops the history (after the data changed): the next frames start from blocks again."""
        self._view.refresh()

    def frame(self, level=None, mode=None, target_fps=None):
        """Renders the next frame: (aggregate, info). level: 1..64, or 'auto' to hold target_fps;
        None keeps the current setting. info: level, mode, phase, render/reconstruct/total ms,
        converged (every pixel the native render's), camera."""
        if level is not None or mode is not None or target_fps is not None:
            v = self._view
            if level is None:
                level = "auto" if v.automatic else v.level
            lv = 0 if level == "auto" else int(level)
            if not (lv == 0 or 1 <= lv <= 64):
                raise ValueError(f"level={level!r}: give 1..64 or 'auto'")
            self._view.set_level(lv, mode or v.mode, float(target_fps if target_fps is not None else v.target_fps))
        cov, info, parts = self._view.render()
        info = dict(info)
        if self._cat is not None:
            out = np.stack([_up(p) for p in parts], axis=-1)
        else:
            out = _up(cov)
        if self._axes is not None and _xr is not None:
            x, y = self._axes
            (x0, x1), (y0, y1) = self._ranges[x], self._ranges[y]
            z, ox, oy = info["camera"]
            w, h = self.canvas.plot_width, self.canvas.plot_height
            # The values at the screen's edges: screen = zoom * rest + offset (y: rows from the top).
            vx = (x0 + (0 - ox) / z / w * (x1 - x0), x0 + (w - ox) / z / w * (x1 - x0))
            vy = (y1 - (h - oy) / z / h * (y1 - y0), y1 - (0 - oy) / z / h * (y1 - y0))
            return _data_array(out, x, y, vx, vy, self._cat), info
        return out, info
