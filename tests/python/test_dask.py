"""Dask: each partition's integer aggregate rendered where it lies and summed in a tree gives the bits
of the whole table rendered at once, on the threaded scheduler and on a LocalCluster of processes."""
import os
import signal

import numpy as np
import pandas as pd
import pytest

import amortile

dd = pytest.importorskip("dask.dataframe", reason="Dask is not installed (pip install 'dask[dataframe]')")
import dask  # noqa: E402


def frame():
    rng = np.random.default_rng(11)
    n = 20011
    df = pd.DataFrame({
        "x": rng.normal(0, 3, n),                                   # float64, not float32-exact
        "y": rng.uniform(-1, 1, n).astype(np.float32),              # float32 (viewed, not copied)
        "k": rng.integers(0, 40, n),                                # int64
        "w": rng.normal(1e6, 1, n),                                 # a large offset
    })
    df.loc[::13, "x"] = np.nan
    df.loc[5:400:7, "w"] = np.nan                                   # a run of rows with NaN
    df["kind"] = pd.Categorical(rng.choice(["p", "q", "r"], n), categories=["r", "p", "q"])
    return df


def scenes(source):
    cv = amortile.Canvas(plot_width=123, plot_height=77)
    fixed = amortile.Canvas(plot_width=90, plot_height=60, x_range=(-3, 3), y_range=(-0.5, 0.5))
    return {
        "points": cv.points(source, "x", "y").values,
        "points fixed range": fixed.points(source, "x", "y", point_size=2).values,
        "count(w)": cv.points(source, "x", "y", agg=amortile.count("w")).values,
        "count_cat": cv.points(source, "x", "y", agg=amortile.count_cat("kind")).values,
        "pcp": cv.line(source, x=np.arange(3), y=["x", "k", "w"], axis=1).values,
        "splom": amortile.Canvas(plot_width=150, plot_height=150).splom(source, ["x", "y", "k", "w"]).values,
    }


@pytest.fixture(scope="module")
def whole():
    return scenes(frame())


@pytest.mark.parametrize("partitions", [1, 3, 8])
def test_partitions_on_the_threaded_scheduler_give_the_whole_tables_bits(whole, partitions):
    ddf = dd.from_pandas(frame(), npartitions=partitions)
    with dask.config.set(scheduler="threads"):
        got = scenes(ddf)
    for name, want in whole.items():
        assert got[name].dtype == want.dtype, name
        np.testing.assert_array_equal(got[name], want, err_msg=f"{name}, {partitions} partitions")
    assert whole["points"].sum() > 0 and whole["count_cat"].shape[-1] == 3


def test_a_local_cluster_of_processes_gives_the_same_bits(whole):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl, \
            distributed.Client(cl):
        ddf = dd.from_pandas(frame(), npartitions=5)
        got = scenes(ddf)
    for name, want in whole.items():
        np.testing.assert_array_equal(got[name], want, err_msg=name)


def test_a_failing_partition_names_itself():
    df = frame()
    parts = [df.iloc[:7000], df.iloc[7000:14000], df.iloc[14000:].astype({"y": object})]
    parts[2].iloc[5, parts[2].columns.get_loc("y")] = "oops"       # strings in the last partition only
    ddf = dd.from_delayed([dask.delayed(p) for p in parts], meta=df.iloc[:0], verify_meta=False)
    with dask.config.set(scheduler="threads"), pytest.raises(ValueError, match="partition 2"):
        amortile.Canvas(plot_width=50, plot_height=50, x_range=(-3, 3), y_range=(-1, 1)).points(ddf, "x", "y")


def test_a_worker_that_dies_fails_the_render_with_a_clear_error_and_no_hang():
    distributed = pytest.importorskip("distributed")
    df = frame()
    # Partition 1's task ends the worker process that runs it (os._exit: importable on every worker),
    # as a worker killed while loading its partition (out of memory) would be.
    parts = [dask.delayed(df.iloc[:10000]), dask.delayed(os._exit)(17)]
    ddf = dd.from_delayed(parts, meta=df.iloc[:0], verify_meta=False)
    # The scheduler retries a task whose worker died on another worker (allowed-failures times) while
    # the nanny restarts the dead one. The alarm fails the test instead of hanging the suite.
    signal.signal(signal.SIGALRM, lambda *_: pytest.fail("the render hangs after a worker died"))
    signal.alarm(120)
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
                distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                         dashboard_address=None) as cl, distributed.Client(cl):
            with pytest.raises(RuntimeError, match=r"a Dask worker died while reading the partitions' ranges: "
                                                   r"the task .*_exit.*, the work of partition 1, killed"):
                amortile.Canvas(plot_width=50, plot_height=50, x_range=(-3, 3), y_range=(-1, 1)).points(ddf, "x", "y")
    finally:
        signal.alarm(0)
