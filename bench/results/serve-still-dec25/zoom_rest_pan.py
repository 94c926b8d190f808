# A wheel step, a rest of 0.5 s, then a drag of 4 pans: the time from each camera message to the frame
# showing it (SPLOM of flights-3m, 1920x1080, level 1), 4 rounds.
# .venv/bin/python bench/results/serve-still-dec25/zoom_rest_pan.py [AMORTILE]
import asyncio, json, sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import serve_bench as sb
import websockets


async def main(url, w, h):
    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"t": "hello", "w": w, "h": h}))

        async def frame():
            while True:
                m = await ws.recv()
                if isinstance(m, bytes):
                    seq, level, conv, last_id = sb.parse(m)
                    await ws.send(json.dumps({"t": "ack", "seq": seq}))
                    return last_id

        await frame()
        i = 0
        for r in range(4):
            times = []
            for k in range(5):
                i += 1
                msg = ({"t": "zoom", "f": 1.1 if r % 2 == 0 else 1 / 1.1, "x": w / 2, "y": h / 2, "id": i} if k == 0
                       else {"t": "pan", "dx": 7, "dy": 3, "id": i})
                t0 = time.perf_counter()
                await ws.send(json.dumps(msg))
                while await frame() < i:
                    pass
                times.append((time.perf_counter() - t0) * 1e3)
                if k == 0:
                    await asyncio.sleep(0.5)
            print("zoom %.0f ms, then pans %s ms" % (times[0], " ".join("%.0f" % t for t in times[1:])), flush=True)


amortile = sys.argv[1] if len(sys.argv) > 1 else str(sb.ROOT / "build/amortile")
proc, url = sb.start(amortile, "data/flights-3m.csv.gz", "splom", "1", "auto")
try:
    asyncio.run(main(url, 1920, 1080))
finally:
    proc.terminate()
    proc.wait()
