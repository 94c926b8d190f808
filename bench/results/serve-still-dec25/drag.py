# A drag, as a page sends it, against `amortile serve` (SPLOM of flights-3m, 1920x1080, level 1):
#   drag.py [AMORTILE]              24 pans, each sent as the frame showing the last one arrives; per
#                                   frame: its seq, level, last id, render and shade+encode ms, bytes,
#                                   and the time since the pan was sent
#   drag.py --zoom-rest [AMORTILE]  4 rounds of a wheel step, a rest of 0.5 s, then 4 pans: the time
#                                   from each camera message to the frame showing it
import asyncio, json, struct, sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import serve_bench as sb
import websockets

W, H = 1920, 1080


async def session(url, body):
    async with websockets.connect(url, max_size=None) as ws:
        await ws.send(json.dumps({"t": "hello", "w": W, "h": H}))

        async def frame():
            while True:
                m = await ws.recv()
                if isinstance(m, bytes):
                    seq, level, conv, last_id = sb.parse(m)
                    await ws.send(json.dumps({"t": "ack", "seq": seq}))
                    return m, seq, level, last_id

        async def send(msg):
            await ws.send(json.dumps(msg))
            return time.perf_counter()

        await frame()
        await body(send, frame)


async def drag(send, frame):
    for i in range(1, 25):
        t0 = await send({"t": "pan", "dx": 7, "dy": 3, "id": i})
        while True:
            m, seq, level, last_id = await frame()
            render, enc = struct.unpack_from("<2f", m, 48)
            print(f"step {i} seq {seq} L{level} id {last_id} render {render:.1f} enc {enc:.1f} bytes {len(m)} "
                  f"t {1e3 * (time.perf_counter() - t0):.1f}")
            if last_id >= i:
                break


async def zoom_rest_pan(send, frame):
    i = 0
    for r in range(4):
        times = []
        for k in range(5):
            i += 1
            t0 = await send({"t": "zoom", "f": 1.1 if r % 2 == 0 else 1 / 1.1, "x": W / 2, "y": H / 2, "id": i} if k == 0
                            else {"t": "pan", "dx": 7, "dy": 3, "id": i})
            while (await frame())[3] < i:
                pass
            times.append((time.perf_counter() - t0) * 1e3)
            if k == 0:
                await asyncio.sleep(0.5)
        print("zoom %.0f ms, then pans %s ms" % (times[0], " ".join("%.0f" % t for t in times[1:])), flush=True)


args = sys.argv[1:]
body = drag
if args and args[0] == "--zoom-rest":
    body, args = zoom_rest_pan, args[1:]
amortile = args[0] if args else str(sb.ROOT / "build/amortile")
proc, url = sb.start(amortile, "data/flights-3m.csv.gz", "splom", "1", "auto")
try:
    asyncio.run(session(url, body))
finally:
    proc.terminate()
    proc.wait()
