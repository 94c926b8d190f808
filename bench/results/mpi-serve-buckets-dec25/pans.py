# Pans against `amortile serve`, one process or `mpirun -n N` (SPLOM of flights-3m, 1920x1080, JPEG):
# 24 pans, each sent as the frame showing the one before arrives; prints the median, min and max time
# from a pan to its frame, and with AMORTILE_MPI_TIMES set the ranks' times are in that file.
#   pans.py AMORTILE RANKS LEVEL      (RANKS 0: one process)
import asyncio, json, statistics, subprocess, sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import serve_bench as sb
import websockets

amortile, n, level = sys.argv[1], int(sys.argv[2]), sys.argv[3]
W, H = 1920, 1080
cmd = [amortile, "serve", "--data", "data/flights-3m.csv.gz", "--plot", "splom", "--columns", ",".join(sb.COLUMNS),
       "--margin", "0", "--port", "0", "--encoding", "jpeg", "--quiet", "--amort", level]
if n:
    cmd = ["mpirun", "--oversubscribe", "--allow-run-as-root", "-n", str(n)] + cmd
proc = subprocess.Popen(cmd, cwd=sb.ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
line = proc.stdout.readline()
if not line.startswith("open http://"):
    raise SystemExit(line + proc.stderr.read())
url = "ws://127.0.0.1:" + line.split()[1].rstrip("/").rsplit(":", 1)[1] + "/ws"


async def go():
    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"t": "hello", "w": W, "h": H}))
        await sb.shown(ws, 0)
        ts = []
        for i in range(1, 25):
            t0 = time.perf_counter()
            await ws.send(json.dumps({"t": "pan", "dx": 7, "dy": 3, "id": i}))
            await sb.shown(ws, i)
            ts.append((time.perf_counter() - t0) * 1e3)
        print(f"{amortile} ranks {n} level {level}: a pan to its frame median {statistics.median(ts):.1f} ms, "
              f"min {min(ts):.1f}, max {max(ts):.1f}", flush=True)

try:
    asyncio.run(go())
finally:
    proc.terminate()
    proc.wait()
