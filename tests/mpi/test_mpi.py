"""`mpirun -n N amortile render ...` against one process's `amortile render` of the same table: the
same image, aggregate and summary line, bit for bit, on 1, 2 and 4 ranks (oversubscribed on this
2-core machine), with cuts that fall inside quoted multi-line CSV fields and inside runs of missing
values, ranks with no rows, and parts that see different column types and categories. And ranks
that fail: a malformed row on one rank, a rank that dies, one that hangs."""
import gzip
import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest

AMORTILE = os.environ.get("AMORTILE", os.path.join(os.path.dirname(__file__), "../../build/amortile"))
MPIRUN = os.environ.get("MPIEXEC") or shutil.which("mpirun")
if not MPIRUN:
    pytest.skip("no mpirun (apt-get install openmpi-bin)", allow_module_level=True)
RANKS = (1, 2, 4)
TIMEOUT = 120   # seconds for one command: a hang fails the test instead of the suite
# Each rank's own PoCL would start a thread per core: 4 ranks on 2 cores are slow enough.
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")


def single(*args):
    env = {k: v for k, v in ENV.items() if not k.startswith(("OMPI_COMM_WORLD", "PMIX_"))}
    return subprocess.run([AMORTILE, "render", *args], capture_output=True, text=True, env=env, timeout=TIMEOUT)


def mpi(n, *args, env=None):
    return subprocess.run([MPIRUN, "--oversubscribe", "--allow-run-as-root", "-n", str(n), AMORTILE, "render", *args],
                          capture_output=True, text=True, env=dict(ENV, **(env or {})), timeout=TIMEOUT)


def cuts(path, n):
    """The byte offsets where n ranks cut the body of a CSV (frontends/mpi.cpp share)."""
    data = open(path, "rb").read()
    body = data.index(b"\n") + 1
    return data, body, [body + (len(data) - body) * k // n for k in range(1, n)]


def quoted_at(data, body, pos):
    return data[body:pos].count(b'"') % 2 == 1


def write_csv(path):
    """Fixed-width records, so that the cuts' places are known: x, y, a quoted label with a newline,
    a comma and an escaped quote in it, a category, a large-offset column, a time column. Runs of
    NaN rows around every cut of 2 and 4 ranks; cuts inside the quoted labels."""
    rng = np.random.default_rng(7)
    m = 1001
    recs = []
    for i in range(m):
        # w: a large offset whose range differs from part to part (so does each part's own origin)
        x, y, w = rng.normal(0, 2), rng.uniform(-1, 1), 1.7e9 + i * 86.4 + rng.uniform(0, 50)
        recs.append([f"{x:9.4f}", f"{y:9.4f}", f"{w:18.4f}"])
    header = "x,y,label,kind,w,when\n"
    rec_len = len(",".join(recs[0])) + len(',"lab\nel, ""q"" 0000",k0,2024-01-01T00:00:00Z\n')
    body_len = m * rec_len
    nan_rows = set()
    for n in (2, 4):
        for k in range(1, n):
            at = body_len * k // n // rec_len
            nan_rows.update(range(at - 3, at + 4))
    lines = [header]
    for i, (x, y, w) in enumerate(recs):
        if i in nan_rows:
            x, y = f"{'nan':>9}", f"{'':>9}"
        # Labels, categories and dates that differ from part to part too.
        lines.append(f'{x},{y},"lab\nel, ""q"" {i * 37 // m:04d}",k{(i * 5 // m + 3 * (i % 2)) % 5},{w},'
                     f'2024-01-{1 + i * 28 // m:02d}T{i % 24:02d}:00:00Z\n')
    text = "".join(lines)
    assert len(text) == len(header) + body_len
    open(path, "w").write(text)
    data, body, c2 = cuts(path, 2)
    _, _, c4 = cuts(path, 4)
    assert any(quoted_at(data, body, c) for c in c2 + c4), "no cut inside a quoted field"
    starts = [body + i * rec_len for i in range(m)]
    for c in c2 + c4:
        row = max(i for i, s in enumerate(starts) if s <= c)
        assert row in nan_rows and c != starts[row]   # inside a record of a run of missing values


def write_npy(path, a):
    a = np.ascontiguousarray(a)
    np.save(path, a)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mpi")
    f = {"csv": str(d / "t.csv"), "npy": str(d / "t.npy"), "tiny": str(d / "tiny.csv"), "npy3": str(d / "t3.npy")}
    write_csv(f["csv"])
    with open(f["csv"], "rb") as src, gzip.open(str(d / "t.csv.gz"), "wb") as dst:
        dst.write(src.read())
    f["gz"] = str(d / "t.csv.gz")
    rng = np.random.default_rng(3)
    a = rng.normal(0, 1, (5003, 3))
    a[1200:1300, 1] = np.nan
    a[:, 2] += 1e6
    write_npy(f["npy"], a)
    write_npy(f["npy3"], rng.normal(0, 1, (3, 2)).astype(np.float32))
    # Two records, four ranks: two of them read none. The parts see different categories.
    open(f["tiny"], "w").write("a,b,c\n1.5,2,zeta\n3,4.25,alpha\n")
    # Types that only the whole file decides: numbers in the first half and text in the second; numbers
    # and then dates (both strings as a whole); categories only in the second half.
    n = 400
    with open(str(d / "types.csv"), "w") as t:
        t.write("x,y,mixed,numdate,cat\n")
        for i in range(n):
            mixed = str(i % 9) if i < n - 5 else "many"
            numdate = str(i) if i < n // 2 else f"2024-02-{1 + i % 28:02d}"
            cat = "" if i < n // 2 else f"c{i % 4}"
            t.write(f"{i * 0.37 % 11:.3f},{(i * i) % 17},{mixed},{numdate},{cat}\n")
    f["types"] = str(d / "types.csv")
    f["dir"] = str(d)
    return f


SCENES = {
    "scatter": ["--x", "x", "--y", "y", "--size", "96x64"],
    "scatter-offset": ["--x", "w", "--y", "x", "--size", "80x50", "--how", "linear"],
    "scatter-time": ["--x", "when", "--y", "y", "--size", "70x40"],
    "scatter-cat": ["--x", "x", "--y", "y", "--size", "64x64", "--color-by", "kind"],
    "scatter-label": ["--x", "label", "--y", "y", "--size", "64x48"],
    "scatter-label-cat": ["--x", "y", "--y", "x", "--size", "64x48", "--color-by", "label"],
    "splom": ["--plot", "splom", "--columns", "x,y,w", "--size", "120x120"],
    "pcp": ["--plot", "pcp", "--columns", "x,y,w,kind", "--size", "150x80"],
    "pcp-wide": ["--plot", "pcp", "--columns", "y,x,w", "--size", "150x80", "--line-width", "1.5"],
}


def same(tmp_path, data, args, ranks=RANKS, name="r"):
    ref_png, ref_npy, ref_json = (str(tmp_path / f"{name}-1p.{e}") for e in ("png", "npy", "json"))
    r = single("--data", data, *args, "--out", ref_png, "--aggregate", ref_npy, "--summary", ref_json)
    assert r.returncode == 0, r.stderr
    for n in ranks:
        png, npy, js = (str(tmp_path / f"{name}-{n}.{e}") for e in ("png", "npy", "json"))
        m = mpi(n, "--data", data, *args, "--out", png, "--aggregate", npy, "--summary", js)
        assert m.returncode == 0, m.stderr
        assert open(png, "rb").read() == open(ref_png, "rb").read(), f"{n} ranks: another image"
        assert open(npy, "rb").read() == open(ref_npy, "rb").read(), f"{n} ranks: another aggregate"
        assert open(js).read() == open(ref_json).read(), f"{n} ranks: another summary"
        assert m.stderr.splitlines()[-1] == r.stderr.splitlines()[-1], "another summary line"


@pytest.mark.parametrize("scene", SCENES)
def test_csv_cut_inside_quoted_fields_and_missing_runs(files, tmp_path, scene):
    same(tmp_path, files["csv"], SCENES[scene])


def test_gzip_csv(files, tmp_path):
    same(tmp_path, files["gz"], SCENES["pcp"], ranks=(2,))


def test_npy_row_ranges(files, tmp_path):
    same(tmp_path, files["npy"], ["--plot", "splom", "--columns", "c0,c1,c2", "--size", "90x90"])
    same(tmp_path, files["npy"], ["--plot", "pcp", "--columns", "c0,c1,c2", "--size", "90x60"], ranks=(4,), name="p")


def test_ranks_without_rows(files, tmp_path):
    same(tmp_path, files["tiny"], ["--x", "a", "--y", "b", "--size", "20x20", "--color-by", "c"], ranks=(4,))
    same(tmp_path, files["npy3"], ["--x", "c0", "--y", "c1", "--size", "20x20"], ranks=(4,), name="n")


def test_column_types_decided_by_the_whole_file(files, tmp_path):
    same(tmp_path, files["types"], ["--plot", "pcp", "--columns", "x,y,mixed,numdate", "--size", "60x40"], ranks=(2, 4))
    same(tmp_path, files["types"], ["--x", "x", "--y", "y", "--color-by", "cat", "--size", "30x30"], ranks=(2,),
         name="c")


def split_records(path, fractions, out_dir, stem):
    """The CSV's records (line feeds outside quotes end them) cut into files at the given fractions of
    its records, each file with the header: the bytes of every record as they are."""
    data = open(path, "rb").read()
    body = data.index(b"\n") + 1
    starts, quotes = [body], 0
    for i in range(body, len(data)):
        quotes += data[i] == ord('"')
        if data[i] == ord("\n") and quotes % 2 == 0 and i + 1 < len(data):
            starts.append(i + 1)
    starts.append(len(data))
    n = len(starts) - 1
    at = [0] + [int(n * f) for f in fractions] + [n]
    for k in range(len(at) - 1):
        with open(os.path.join(out_dir, f"{stem}{k:02d}.csv"), "wb") as f:
            f.write(data[:body] + data[starts[at[k]]:starts[at[k + 1]]])
    return os.path.join(out_dir, stem + "*.csv")


def same_as_one_file(tmp_path, whole, pattern, args, ranks=RANKS, name="p"):
    """A pattern of files rendered by one process and by every rank count: the bits of one process
    rendering the file of all their rows (the summary naming the pattern instead)."""
    import json
    ref_png, ref_npy, ref_json = (str(tmp_path / f"{name}-whole.{e}") for e in ("png", "npy", "json"))
    r = single("--data", whole, *args, "--out", ref_png, "--aggregate", ref_npy, "--summary", ref_json)
    assert r.returncode == 0, r.stderr
    ref_summary = json.load(open(ref_json))
    ref_summary["data"] = pattern
    for n in (0,) + tuple(ranks):
        png, npy, js = (str(tmp_path / f"{name}-{n}.{e}") for e in ("png", "npy", "json"))
        m = (single if n == 0 else lambda *a: mpi(n, *a))("--data", pattern, *args, "--out", png, "--aggregate", npy,
                                                          "--summary", js)
        who = "one process" if n == 0 else f"{n} ranks"
        assert m.returncode == 0, m.stderr
        assert open(png, "rb").read() == open(ref_png, "rb").read(), f"{who}: another image"
        assert open(npy, "rb").read() == open(ref_npy, "rb").read(), f"{who}: another aggregate"
        assert json.load(open(js)) == ref_summary, f"{who}: another summary"
        assert m.stderr.splitlines()[-1] == r.stderr.splitlines()[-1].replace(whole, pattern)


@pytest.mark.parametrize("scene", ["scatter-offset", "scatter-label-cat", "splom", "pcp"])
def test_a_pattern_of_files_whole_files_per_rank(files, tmp_path, scene):
    """t.csv in 5 files of uneven sizes (quoted multi-line fields inside them): 1, 2 and 4 ranks of
    whole files, and one process, give the bits of the one file."""
    pattern = split_records(files["csv"], [0.1, 0.45, 0.5, 0.8], str(tmp_path), "t-part")
    same_as_one_file(tmp_path, files["csv"], pattern, SCENES[scene])


def test_a_pattern_whose_files_see_other_types_and_a_rank_with_no_file(files, tmp_path):
    """types.csv in 3 files: numbers in the first and text in the last, numbers and then dates, the
    categories only in the later ones; 4 ranks for 3 files leave one rank without a file."""
    pattern = split_records(files["types"], [0.4, 0.7], str(tmp_path), "types-")
    same_as_one_file(tmp_path, files["types"], pattern, ["--plot", "pcp", "--columns", "x,y,mixed,numdate", "--size", "60x40"],
                     ranks=(2, 4))
    same_as_one_file(tmp_path, files["types"], pattern, ["--x", "x", "--y", "y", "--color-by", "cat", "--size", "30x30"],
                     ranks=(4,), name="c")


def test_a_pattern_of_npy_files(files, tmp_path):
    a = np.load(files["npy"])
    for k, (b, e) in enumerate([(0, 1000), (1000, 1250), (1250, 5003)]):
        write_npy(str(tmp_path / f"n{k}.npy"), a[b:e])
    same_as_one_file(tmp_path, files["npy"], str(tmp_path / "n*.npy"),
                     ["--plot", "pcp", "--columns", "c0,c1,c2", "--size", "90x60"], ranks=(2, 4))


def test_a_pattern_of_files_with_other_columns_fails_naming_them(files, tmp_path):
    open(tmp_path / "a.csv", "w").write("x,y\n1,2\n3,4\n")
    open(tmp_path / "b.csv", "w").write("x,z\n1,2\n")
    out = str(tmp_path / "x.png")
    for n in (0, 2):
        m = (single if n == 0 else lambda *a: mpi(n, *a))("--data", str(tmp_path / "*.csv"), "--x", "x", "--y", "y",
                                                          "--out", out)
        assert m.returncode == 1, m.stderr
        assert f"'{tmp_path / 'b.csv'}' has the columns x,z but '{tmp_path / 'a.csv'}' has x,y" in m.stderr, m.stderr
        assert not os.path.exists(out)
    m = mpi(2, "--data", str(tmp_path / "none*.csv"), "--x", "x", "--y", "y", "--out", out)
    assert m.returncode == 1 and m.stderr.count("matches no file") == 1, m.stderr


def test_malformed_rows_skipped_are_counted_over_every_rank(files, tmp_path):
    path = str(tmp_path / "bad.csv")
    rows = [f"{i % 13},{i % 7}" for i in range(300)]
    for i in (20, 150, 280):
        rows[i] = "1,2,3"
    open(path, "w").write("x,y\n" + "\n".join(rows) + "\n")
    same(tmp_path, path, ["--x", "x", "--y", "y", "--size", "16x16", "--bad-rows", "skip"], ranks=(2, 4))


def test_a_malformed_row_on_one_rank_fails_the_run_naming_rank_and_line(files, tmp_path):
    path = str(tmp_path / "bad.csv")
    rows = [f"{i % 13},{i % 7}" for i in range(300)]
    rows[280] = "1,2,3"   # line 282, in the last rank's share
    open(path, "w").write("x,y\n" + "\n".join(rows) + "\n")
    out = str(tmp_path / "bad.png")
    r = single("--data", path, "--x", "x", "--y", "y", "--out", out)
    assert r.returncode == 1 and f"{path}:282:" in r.stderr
    m = mpi(2, "--data", path, "--x", "x", "--y", "y", "--out", out)
    assert m.returncode == 1
    assert f"amortile: error: rank 1 of 2: {path}:282: expected 2 fields, found 3" in m.stderr, m.stderr
    assert not os.path.exists(out)


def test_an_error_every_rank_makes_is_said_once(files, tmp_path):
    m = mpi(2, "--data", files["csv"], "--x", "nope", "--y", "y", "--out", str(tmp_path / "x.png"))
    assert m.returncode == 1
    assert m.stderr.count("unknown column 'nope'") == 1, m.stderr


def test_a_quote_inside_an_unquoted_field_cannot_be_cut(files, tmp_path):
    path = str(tmp_path / "inch.csv")
    open(path, "w").write("x,y,size\n" + "".join(f"{i},{i % 5},{i % 3}\"\n" for i in range(200)))
    out = str(tmp_path / "inch.png")
    assert single("--data", path, "--x", "x", "--y", "y", "--out", out).returncode == 0
    os.remove(out)
    m = mpi(1, "--data", path, "--x", "x", "--y", "y", "--out", out)   # one rank cuts nothing
    assert m.returncode == 0, m.stderr
    os.remove(out)
    m = mpi(2, "--data", path, "--x", "x", "--y", "y", "--out", out)
    assert m.returncode == 1 and "quote inside an unquoted field" in m.stderr, m.stderr
    assert not os.path.exists(out)


def test_a_rank_that_dies_fails_the_run_and_writes_nothing(files, tmp_path):
    out = str(tmp_path / "killed.png")
    m = mpi(2, "--data", files["csv"], *SCENES["scatter"], "--out", out, env={"AMORTILE_TEST_MPI_KILL": "1"})
    assert m.returncode != 0
    assert "rank 1" in m.stderr and "signal 9" in m.stderr, m.stderr
    assert not os.path.exists(out)


def test_a_rank_that_hangs_is_named_after_the_timeout(files, tmp_path):
    out = str(tmp_path / "hung.png")
    m = mpi(2, "--data", files["csv"], *SCENES["scatter"], "--out", out,
            env={"AMORTILE_TEST_MPI_HANG": "1", "AMORTILE_MPI_TIMEOUT": "3"})
    assert m.returncode != 0
    assert "rank 1 did not finish step 'render' in 3 s" in m.stderr, m.stderr
    assert not os.path.exists(out)


def test_amortized_frames_summed_and_reconstructed_on_rank_0(files, tmp_path):
    """Every rank renders the same lattice frame of its part; rank 0 reconstructs: every frame of a
    path that pans, zooms and rests is the single process's, and so are the last image, its
    aggregate and the summary."""
    path = str(tmp_path / "path.json")
    open(path, "w").write('[{"frames": 3, "pan_px": [3, -1]}, {"frames": 3, "zoom": 1.1}, {"frames": 4}]')
    for scene, level in (("scatter-offset", 2), ("pcp", 3), ("splom", 2), ("scatter-label-cat", 2)):
        args = SCENES[scene] + ["--amort", str(level), "--camera-path", path]
        ref = tmp_path / f"{scene}-1p"
        ref.mkdir()
        r = single("--data", files["csv"], *args, "--frame-out", str(ref / "f%02d.png"),
                   "--out", str(ref / "last.png"), "--aggregate", str(ref / "last.npy"))
        assert r.returncode == 0, r.stderr
        for n in (2, 4):
            d = tmp_path / f"{scene}-{n}"
            d.mkdir()
            m = mpi(n, "--data", files["csv"], *args, "--frame-out", str(d / "f%02d.png"),
                    "--out", str(d / "last.png"), "--aggregate", str(d / "last.npy"))
            assert m.returncode == 0, m.stderr
            assert sorted(os.listdir(d)) == sorted(os.listdir(ref))
            for f in os.listdir(ref):
                assert (d / f).read_bytes() == (ref / f).read_bytes(), f"{scene}, {n} ranks: {f} differs"
            assert m.stderr.splitlines()[-1] == r.stderr.splitlines()[-1]


def test_amortized_a_rank_that_dies_mid_sequence_writes_nothing(files, tmp_path):
    out = str(tmp_path / "killed.png")
    m = mpi(2, "--data", files["csv"], *SCENES["scatter"], "--amort", "2", "--out", out,
            env={"AMORTILE_TEST_MPI_KILL": "1"})
    assert m.returncode != 0 and "signal 9" in m.stderr, m.stderr
    assert not os.path.exists(out)


def test_serve_color_by_is_refused_under_mpirun(files):
    m = subprocess.run([MPIRUN, "--oversubscribe", "--allow-run-as-root", "-n", "2", AMORTILE, "serve", "--data",
                        files["csv"], *unsized(SCENES["scatter-cat"]), "--port", "0"],
                       capture_output=True, text=True, env=ENV, timeout=TIMEOUT)
    assert m.returncode == 1 and m.stderr.count("--color-by is not served across ranks yet") == 1, m.stderr


def test_auto_level_is_refused_under_mpirun(files, tmp_path):
    m = mpi(2, "--data", files["csv"], *SCENES["scatter"], "--amort", "auto", "--target-fps", "10", "--out", str(tmp_path / "a.png"))
    assert m.returncode == 1 and m.stderr.count("--amort auto does not run under mpirun") == 1, m.stderr


def batch(n, jobs_file, env=None):
    cmd = [AMORTILE, "batch", jobs_file]
    if n:
        cmd = [MPIRUN, "--oversubscribe", "--allow-run-as-root", "-n", str(n)] + cmd
        env = dict(ENV, **(env or {}))
    else:
        env = {k: v for k, v in ENV.items() if not k.startswith(("OMPI_COMM_WORLD", "PMIX_"))}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=TIMEOUT)


@pytest.mark.parametrize("split", ["rows", "jobs"])
def test_batch_splits_the_rows_or_the_jobs(files, tmp_path, split):
    import json
    jobs = [
        {"data": files["csv"], "plot": "pcp", "columns": ["x", "y", "w"], "size": "90x50"},
        {"data": files["csv"], "x": "w", "y": "y", "size": "40x40", "amort": 2},
        {"data": files["npy"], "plot": "splom", "columns": ["c0", "c1"], "size": "60x60"},
    ]
    outputs = {}
    for n in (0, 2):
        d = tmp_path / f"{split}-{n}"
        d.mkdir()
        doc = {"split": split, "jobs": [dict(j, out=str(d / f"j{i}.png"), aggregate=str(d / f"j{i}.npy"))
                                        for i, j in enumerate(jobs)]}
        (d / "jobs.json").write_text(json.dumps(doc))
        r = batch(n, str(d / "jobs.json"))
        assert r.returncode == 0, r.stderr
        outputs[n] = {f: (d / f).read_bytes() for f in sorted(os.listdir(d)) if f != "jobs.json"}
    assert len(outputs[0]) == 6 and outputs[2] == outputs[0]


def test_batch_a_failing_job_is_named(files, tmp_path):
    import json
    d = tmp_path
    doc = {"jobs": [{"data": files["csv"], "x": "x", "y": "y", "out": str(d / "a.png")},
                    {"data": files["csv"], "x": "x", "y": "nope", "out": str(d / "b.png")}]}
    (d / "jobs.json").write_text(json.dumps(doc))
    r = batch(2, str(d / "jobs.json"))
    assert r.returncode == 1 and f"batch job 1 in '{d / 'jobs.json'}': unknown column 'nope'" in r.stderr, r.stderr
    assert not os.path.exists(d / "a.png")   # every job is checked before the first runs


# ---- `mpirun -n N amortile serve`: rank 0 serves, every rank renders its rows of each frame ----------

def serve(n, args, env=None):
    """A server (n = 0: one process) and its WebSocket address."""
    cmd = [AMORTILE, "serve", *args, "--port", "0", "--encoding", "raw", "--quiet"]
    if n:
        cmd = [MPIRUN, "--oversubscribe", "--allow-run-as-root", "-n", str(n)] + cmd
        env = dict(ENV, **(env or {}))
    else:
        env = {k: v for k, v in ENV.items() if not k.startswith(("OMPI_COMM_WORLD", "PMIX_"))}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = p.stdout.readline()
    if not line.startswith("open http://"):
        p.kill()
        raise AssertionError("the server did not start: " + line + p.stderr.read())
    return p, "ws://127.0.0.1:" + line.split()[1].rstrip("/").rsplit(":", 1)[1] + "/ws"


def stop(p):
    p.terminate()
    try:
        return p.communicate(timeout=30)[1]
    except subprocess.TimeoutExpired:
        p.kill()
        raise AssertionError("the server did not stop: " + p.communicate()[1])


def view_frames(url, ops, w, h):
    """A view's frames (or its error): after hello, and after each camera message until the frame
    that shows it has converged. One message at a time, so the frames are the same on any server.
    An op {"rest": s} waits s seconds instead."""
    import asyncio
    import json
    import websockets

    async def go():
        got = []
        async with websockets.connect(url, max_size=None) as ws:
            async def until_converged(last_id):
                while True:
                    m = await asyncio.wait_for(ws.recv(), TIMEOUT)
                    if isinstance(m, str):
                        j = json.loads(m)
                        if j["t"] == "error":
                            got.append(j["message"])
                            return False
                        continue
                    seq, fw, fh, level, flags = struct.unpack_from("<5I", m, 4)
                    last, axes = struct.unpack_from("<2I", m, 56)
                    got.append((level, flags & 1, last, m[24:48], m[64 + axes:]))
                    await ws.send(json.dumps({"t": "ack", "seq": seq}))
                    if flags & 1 and last == last_id:
                        return True
            await ws.send(json.dumps({"t": "hello", "w": w, "h": h}))
            if await until_converged(0):
                i = 0
                for op in ops:
                    if "rest" in op:   # the view rests that long (seconds), nothing sent
                        await asyncio.sleep(op["rest"])
                        continue
                    i += 1
                    await ws.send(json.dumps(dict(op, id=i)))
                    if not await until_converged(i):
                        break
        return got
    return asyncio.run(asyncio.wait_for(go(), 2 * TIMEOUT))


def unsized(args):
    """A scene's options without its --size (a view's size is the page's)."""
    k = args.index("--size")
    return args[:k] + args[k + 2:]


SERVE_OPS = [{"t": "pan", "dx": 3, "dy": -2}, {"t": "zoom", "f": 1.3, "x": 30, "y": 20}, {"t": "pan", "dx": -7, "dy": 1}]


@pytest.mark.parametrize("scene,level", [("pcp", 3), ("scatter-offset", 2)])
def test_serve_as_rank_0_every_frame_is_one_process_s(files, scene, level):
    """Each frame of a view that pans and zooms (its level, camera and every pixel) is the frame the
    same view gets from a server of one process: every rank renders its rows of each lattice frame,
    rank 0 sums them and reconstructs."""
    args = ["--data", files["csv"], *unsized(SCENES[scene]), "--amort", str(level)]
    runs = {}
    for n in (0, 2, 4) if scene == "pcp" else (0, 2):
        p, url = serve(n, args)
        try:
            runs[n] = view_frames(url, SERVE_OPS, 96, 64)
        finally:
            stop(p)
        assert all(isinstance(f, tuple) for f in runs[n]), runs[n][-1]
    assert len(runs[0]) > 3 * level * level
    for n, frames in runs.items():
        assert len(frames) == len(runs[0]), f"{n} ranks"
        for k, (a, b) in enumerate(zip(frames, runs[0])):
            assert a == b, f"{n} ranks: frame {k} differs"


def test_serve_auto_level_under_mpirun_converges_to_the_native_render(files, tmp_path):
    """--amort auto (the serve default) is rank 0's controller: the level may differ from run to run,
    the resting view is the native render of the whole table."""
    args = ["--data", files["csv"], *unsized(SCENES["splom"])]
    p, url = serve(2, args)
    try:
        frames = view_frames(url, SERVE_OPS[:1], 90, 90)
    finally:
        stop(p)
    assert isinstance(frames[-1], tuple), frames[-1]
    path = tmp_path / "path.json"
    path.write_text('[{"frames": 1, "pan_px": [3, -2]}]')
    ref = tmp_path / "native.png"
    r = single("--data", files["csv"], *unsized(SCENES["splom"]), "--size", "90x90", "--camera-path", str(path),
               "--out", str(ref))
    assert r.returncode == 0, r.stderr
    from PIL import Image
    want = np.asarray(Image.open(ref).convert("RGBA"))
    got = np.frombuffer(frames[-1][4], np.uint8).reshape(90, 90, 4)
    assert int((got != want).any(axis=2).sum()) == 0


def test_serve_ranks_draw_from_buckets_sorted_as_rank_0_sorts(files, tmp_path):
    """The other ranks draw their rows of rank 0's frames as rank 0 does, from buckets sorted once a zoom
    holds (they read every row of every frame before): at level 1 the first frame sorts, the pan after
    it draws from those buckets, the zoom's frame reads the rows, and the rest after it sorts for the
    new zoom (rank 0's order), so that the pan after the rest sorts nothing. The frames are one
    process's (buckets and rows give the same bits)."""
    args = ["--data", files["csv"], *unsized(SCENES["scatter-offset"]), "--amort", "1"]
    ops = [{"t": "pan", "dx": 3, "dy": -2}, {"t": "zoom", "f": 1.3, "x": 30, "y": 20}, {"rest": 2.0},
           {"t": "pan", "dx": -7, "dy": 1}]
    times = tmp_path / "times.json"
    runs = {}
    for n in (0, 2):
        p, url = serve(n, args, env={"AMORTILE_MPI_TIMES": str(times)} if n else None)
        try:
            runs[n] = view_frames(url, ops, 96, 64)
        finally:
            stop(p)
        assert all(isinstance(f, tuple) for f in runs[n]), runs[n][-1]
    assert len(runs[2]) == len(runs[0]) == 4
    for k, (a, b) in enumerate(zip(runs[2], runs[0])):
        assert a == b, f"frame {k} differs"
    rank1 = json.loads(times.read_text())["own_counts"][1]
    assert rank1.get("frames") == 4, rank1
    assert rank1.get("sorts in frames") == 1, rank1   # the first frame's
    assert rank1.get("sorts at rest") == 1, rank1     # after the zoom


def test_serve_a_rank_that_fails_a_frame_fails_the_view_naming_it_and_serves_on(files):
    p, url = serve(2, ["--data", files["csv"], *unsized(SCENES["scatter"]), "--amort", "2"],
                   env={"AMORTILE_TEST_MPI_FAIL_FRAME": "1"})
    try:
        for _ in range(2):   # a second view after the first failed: the server is still there
            frames = view_frames(url, [], 40, 30)
            assert frames == ["the view failed: rank 1 of 2: a frame failed (test)"], frames
    finally:
        err = stop(p)
    assert "device error: rank 1 of 2: a frame failed (test)" in err, err
