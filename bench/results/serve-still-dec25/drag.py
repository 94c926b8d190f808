# A drag of pans, each sent as the frame showing the last one arrives (SPLOM of flights-3m, 1920x1080):
# .venv/bin/python bench/results/serve-still-dec25/drag.py splom 1   (plot, level)
import asyncio, json, struct, sys, time, subprocess
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[2]))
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
                    tot, enc = struct.unpack_from("<2f", m, 48)
                    await ws.send(json.dumps({"t": "ack", "seq": seq}))
                    return seq, level, last_id, tot, enc, len(m)
        await frame()
        for i in range(1, 25):
            msg = {"t": "pan", "dx": 7, "dy": 3, "id": i}
            t0 = time.perf_counter()
            await ws.send(json.dumps(msg))
            while True:
                seq, level, last_id, tot, enc, n = await frame()
                print(f"step {i} seq {seq} L{level} id {last_id} render {tot:.1f} enc {enc:.1f} bytes {n} t {1e3*(time.perf_counter()-t0):.1f}")
                if last_id >= i: break
plot, level = sys.argv[1], sys.argv[2]
proc, url = sb.start(str(sb.ROOT / "build/amortile"), "data/flights-3m.csv.gz", plot, level, "auto")
try:
    asyncio.run(main(url, 1920, 1080))
finally:
    proc.terminate(); proc.wait()
