# Small frames against `amortile serve` (SPLOM, 1920x1080, level 1, auto encoding): a table of 2 rows,
# so every frame is a few KB. 4 rounds of a wheel step, a rest of 0.5 s, then 6 pans, each sent as the
# frame showing the one before arrives; prints the time from each camera message to its frame.
#   small_frames.py [AMORTILE]
import asyncio, json, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import serve_bench as sb
import websockets

W, H = 1920, 1080


async def session(url):
    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"t": "hello", "w": W, "h": H}))
        await sb.shown(ws, 0)
        i = 0
        for r in range(4):
            times, sizes = [], []
            for k in range(7):
                i += 1
                msg = ({"t": "zoom", "f": 1.1 if r % 2 == 0 else 1 / 1.1, "x": W / 2, "y": H / 2, "id": i} if k == 0
                       else {"t": "pan", "dx": 7, "dy": 3, "id": i})
                t0 = time.perf_counter()
                await ws.send(json.dumps(msg))
                sizes.append(await sb.shown(ws, i))
                times.append((time.perf_counter() - t0) * 1e3)
                if k == 0:
                    await asyncio.sleep(0.5)
            print("zoom %.0f ms, then pans %s ms (frames %d-%d bytes)"
                  % (times[0], " ".join("%.0f" % t for t in times[1:]), min(sizes), max(sizes)), flush=True)


amortile = sys.argv[1] if len(sys.argv) > 1 else str(sb.ROOT / "build/amortile")
with tempfile.TemporaryDirectory() as tmp:
    table = Path(tmp) / "two-rows.csv"
    table.write_text(",".join(sb.COLUMNS) + "\n" + ",".join("1" for _ in sb.COLUMNS) + "\n"
                     + ",".join("2" for _ in sb.COLUMNS) + "\n")
    proc, url = sb.start(amortile, str(table), "splom", "1", "auto")
    try:
        asyncio.run(session(url))
    finally:
        proc.terminate()
        proc.wait()
