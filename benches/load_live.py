#!/usr/bin/env python3
"""Live WebSocket load for benches/load.sh (loopback only, bounded in count and time).

  load_live.py paced --url ws://127.0.0.1:PORT/api/v1/simulations/live --sessions 50
      N paced sessions at once; prints the p50/p99/max lateness of frames: the arrival
      time of each frame against the wall time its last sample is due
      (start + simulated time / pace), over all sessions.
  load_live.py unread --url ... --seconds 20
      One unpaced run whose frames are never read (the client stops reading after the
      start message); the caller watches the server's RSS meanwhile.

Needs the `websockets` package (pip install websockets).
"""

import argparse
import asyncio
import json
import time

import websockets

START = {"type": "start", "request": {"scenario": "paper_fig8"}}


async def paced_session(url, pace, t_end, out):
    async with websockets.connect(url, max_size=None) as ws:
        req = dict(START, pace=pace)
        req["request"] = dict(START["request"], t_end_s=t_end)
        t0 = time.monotonic()
        await ws.send(json.dumps(req))
        async for raw in ws:
            now = time.monotonic()
            msg = json.loads(raw)
            if msg["type"] == "frame":
                t_last = msg["signals"]["time_s"][-1]
                out.append(now - (t0 + t_last / pace))
            elif msg["type"] in ("done", "error"):
                if msg["type"] == "error":
                    raise RuntimeError(msg)
                return


async def paced(args):
    lateness = []
    await asyncio.wait_for(
        asyncio.gather(*(paced_session(args.url, args.pace, args.t_end, lateness) for _ in range(args.sessions))),
        timeout=args.t_end / args.pace + 60,
    )
    lateness.sort()
    q = lambda p: lateness[min(len(lateness) - 1, int(p * len(lateness)))] * 1e3
    print(f"sessions={args.sessions} pace={args.pace} frames={len(lateness)} "
          f"lateness_ms p50={q(0.5):.1f} p99={q(0.99):.1f} max={lateness[-1] * 1e3:.1f}")


async def unread(args):
    # A read queue of one message: past it the client stops reading from the socket.
    async with websockets.connect(args.url, max_size=None, max_queue=1) as ws:
        # 600 s simulated: unbounded buffering would show as tens of MB.
        await ws.send(json.dumps(dict(START, request={"scenario": "paper_fig8", "t_end_s": 600})))
        await asyncio.sleep(args.seconds)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["paced", "unread"])
    ap.add_argument("--url", required=True)
    ap.add_argument("--sessions", type=int, default=50)
    ap.add_argument("--pace", type=float, default=1.0)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    if not args.url.startswith(("ws://127.", "ws://localhost", "ws://[::1]")):
        raise SystemExit("loopback targets only")
    asyncio.run(paced(args) if args.mode == "paced" else unread(args))


if __name__ == "__main__":
    main()
