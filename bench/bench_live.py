"""
Benchmark (not a test): what the live view costs a run, and what a slow client costs it.

The paper scenario (point mass, adaptive, lockstep, composed, recorder on) is flown three
times back to back: without ``--live``; with ``--live`` and no client; with ``--live`` and a
slow client (a ``foxglove.sdk.v1`` client subscribed to every channel that sleeps 50 ms per
message it reads, docs/live.md). Printed per run: the CPU seconds of the whole run (every
process of it), the loop's real-time factor (``summary.json``), and whether its bag's
payloads equal the first run's (``tools/compare_bags.py``). The live view is behind
``--live`` because it is not free (see the figures); a slow client must cost the run
nothing but the server's share of a core.

Usage: ``.venv/bin/python bench/bench_live.py [--duration 60]`` (``make bench`` runs it).
"""

import argparse
import asyncio
import json
import os
import resource
import socket
import subprocess
import sys
import tempfile
import threading

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
from compare_bags import compare, payloads  # noqa: E402 (the tool's own comparison)

SLOW_S = 0.05  # the slow client's pause per message [s]


def free_port():
    """Return a TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def slow_client(port, stop):
    """Subscribe to every channel on ``port``; read a message every SLOW_S s until ``stop``."""
    import websockets

    async def session():
        for _ in range(1200):  # the recorder starts its server first (bounded wait)
            try:
                ws = await websockets.connect(f'ws://127.0.0.1:{port}', max_size=None,
                                              subprotocols=['foxglove.sdk.v1'], max_queue=1)
                break
            except OSError:
                await asyncio.sleep(0.05)
        else:
            return
        subscribed = 0
        try:
            async for frame in ws:
                if isinstance(frame, str) and json.loads(frame)['op'] == 'advertise':
                    channels = json.loads(frame)['channels']
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                        {'id': subscribed + i + 1, 'channelId': c['id']}
                        for i, c in enumerate(channels)]}))
                    subscribed += len(channels)
                await asyncio.sleep(SLOW_S)
                if stop.is_set():
                    return
        except websockets.ConnectionClosed:
            pass
    asyncio.run(session())


def fly(duration, out, live=None):
    """Fly one run; return (CPU s of the whole run, real-time factor)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cmd = [sys.executable, '-m', 'aff_bringup.cli', 'run', '--duration', str(duration),
           '--processes', 'one', '--no-plot', '--out', out]
    if live is not None:
        cmd += ['--live', str(live)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        sys.exit(f'run failed:\n{done.stderr}')
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as f:
        return cpu, json.load(f)['real_time_factor']


def main():
    """Fly the three runs and print their figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='simulated time [s] (default 60)')
    args = parser.parse_args()
    print(f'\n[bench] the live view: point mass, {args.duration:g} s, lockstep, composed; '
          f'load average {" ".join(f"{x:.2f}" for x in os.getloadavg())}', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for label in ('no --live', '--live, no client', f'--live, a client {SLOW_S * 1e3:.0f} '
                      'ms per message'):
            out = os.path.join(tmp, str(len(rows)))
            port = None if label == 'no --live' else free_port()
            stop = threading.Event()
            client = None
            if 'a client' in label:
                client = threading.Thread(target=slow_client, args=(port, stop), daemon=True)
                client.start()
            rows.append((label, *fly(args.duration, out, port), out))
            stop.set()
        base = payloads(rows[0][3], {'/sim/status'})
        print(f'{"run":<34}{"CPU s (all processes)":>24}{"vs no --live":>14}'
              f'{"real-time factor":>18}{"bag as without":>16}')
        for label, cpu, rtf, out in rows:
            same = compare(base, payloads(out, {'/sim/status'})) == []
            print(f'{label:<34}{cpu:24.1f}{cpu / rows[0][1]:14.3f}{rtf:17.1f}x'
                  f'{"yes" if same else "NO":>16}')


if __name__ == '__main__':
    main()
