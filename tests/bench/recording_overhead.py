"""What recording costs: ``python tests/bench/recording_overhead.py`` (after ``make py-develop`` and
``cargo build --release -p quadgym-baselines --bin quadgym-bench``).

Cases (the Foxglove SDK issue's table), each run ``--rounds`` times (default 5), interleaved, medians reported:

- the paper run (``quadgym-bench --no-plots``: 8 episodes of 60 s at 1 kHz, logged at 100 Hz) without logging,
  with MCAP only, and with MCAP and rrd: the wall time of the whole process;
- the same with MCAP and a live WebSocket client subscribed to every channel (``--foxglove-ws`` on a free
  loopback port, ``--foxglove-wait-secs 10``; the client connects, subscribes and decodes nothing, it counts
  the frames). Its process wall time includes the wait for the client, so the case is compared with MCAP alone
  on the time the benchmark prints itself (simulation and recording, ``runs simulated in``);
- ``make_vec("quadgym/Track-v0", num_envs=1024)`` stepped with random actions, recording env 0 at 100 Hz to
  MCAP (every step: Track-v0 controls at 100 Hz) against not recording, env-steps/s over ``--vec-steps`` steps.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import statistics
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)

ROOT = Path(__file__).parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def client(port: int, counts: dict[str, int], stop: threading.Event) -> None:
    from websockets.sync.client import connect

    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5, max_size=None)
            break
        except OSError:
            time.sleep(0.01)
    else:
        return
    with ws:
        while not stop.is_set():
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # the server stopped with the benchmark
                return
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    subs = [{"id": i + 1, "channelId": ch["id"]} for i, ch in enumerate(msg["channels"])]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                counts["frames"] = counts.get("frames", 0) + 1


def run_bench(binary: str, args: list[str], out: Path, ws_port: int | None = None) -> tuple[float, float, int]:
    """(process wall s, the benchmark's own 'simulated in' s, live frames received)."""
    counts: dict[str, int] = {}
    stop = threading.Event()
    thread = None
    if ws_port is not None:
        thread = threading.Thread(target=client, args=(ws_port, counts, stop), daemon=True)
        thread.start()
    start = time.perf_counter()
    done = subprocess.run([binary, "--no-plots", "--out", str(out), *args], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    if thread is not None:
        time.sleep(0.5)
        stop.set()
        thread.join(timeout=5)
    m = re.search(r"runs simulated in ([0-9.]+) s", done.stderr)
    return wall, float(m.group(1)) if m else float("nan"), counts.get("frames", 0)


def vec_rate(record: bool, steps: int, tmp: Path) -> float:
    kwargs: dict[str, Any] = {"record": {"mcap": tmp / "vec.mcap", "envs": [0]}} if record else {}
    envs = gym.make_vec("quadgym/Track-v0", num_envs=1024, **kwargs)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (64, 1024, 4)).astype(np.float32)
    for k in range(20):
        envs.step(actions[k % 64])
    start = time.perf_counter()
    for k in range(steps):
        envs.step(actions[k % 64])
    elapsed = time.perf_counter() - start
    envs.close()
    return steps * 1024 / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bench", default=str(ROOT / "target" / "release" / "quadgym-bench"))
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--vec-steps", type=int, default=2000)
    parser.add_argument("--skip-vec", action="store_true")
    args = parser.parse_args()
    walls: dict[str, list[float]] = {}
    own: dict[str, list[float]] = {}
    frames: list[int] = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for _ in range(args.rounds):
            cases: list[tuple[str, list[str], int | None]] = [
                ("none", [], None),
                ("mcap", ["--mcap", str(tmp / "p.mcap")], None),
                ("mcap+rrd", ["--mcap", str(tmp / "p.mcap"), "--rrd", str(tmp / "p.rrd")], None),
            ]
            port = free_port()
            cases.append(
                (
                    "mcap+ws client",
                    ["--mcap", str(tmp / "p.mcap"), "--foxglove-ws", f"127.0.0.1:{port}", "--foxglove-wait-secs", "10"],
                    port,
                )
            )
            for name, extra, ws_port in cases:
                wall, inner, got = run_bench(args.bench, extra, tmp / "out", ws_port)
                walls.setdefault(name, []).append(wall)
                own.setdefault(name, []).append(inner)
                if ws_port is not None:
                    frames.append(got)
        base = statistics.median(walls["none"])
        print(f"{'case':16} {'wall s (median)':>16} {'vs none':>8} {'own s (median)':>15}  wall runs")
        for name in walls:
            w = statistics.median(walls[name])
            print(
                f"{name:16} {w:16.3f} {100 * (w / base - 1):+7.0f}% {statistics.median(own[name]):15.3f}  "
                + " ".join(f"{x:.2f}" for x in walls[name])
            )
        mc, ws = statistics.median(own["mcap"]), statistics.median(own["mcap+ws client"])
        print(f"live client vs MCAP alone, on the benchmark's own time: {100 * (ws / mc - 1):+.0f}%")
        print(f"live frames received per run: {frames} (of 192,000 messages written)")
        if not args.skip_vec:
            os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
            rates: dict[bool, list[float]] = {False: [], True: []}
            for _ in range(args.rounds):
                for record in (False, True):
                    rates[record].append(vec_rate(record, args.vec_steps, tmp))
            off, on = statistics.median(rates[False]), statistics.median(rates[True])
            print(
                f"make_vec Track-v0 1024 envs: {off:,.0f} env-steps/s without recording, {on:,.0f} recording env 0 "
                f"to MCAP ({100 * (on / off - 1):+.1f}%)"
            )


if __name__ == "__main__":
    main()
