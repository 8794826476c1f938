#!/usr/bin/env python3
"""Serves deterministic events (and frames) over TCP with dv-processing's NetworkWriter, the
independent peer of predator's DV network client.

Usage:
    serve_dv_stream.py OUT_JSON EVENTS_PORT [--frames-port PORT] [--rounds K]
                       [--compression NAME] [--events N] [--wait-s S] [--gap-s S]

Writes OUT_JSON first: the data of every round in DV's conventions (origin top-left, frame rows
from the top): {"width", "height", "rounds": [{"events": [[t, x, y, on], ...], "frames":
[{"timestamp", "exposure", "width", "height", "pixels": [row-major bytes]}]}]}. Then, K times
(1 by default), a round: a fresh process serves the event stream on 127.0.0.1:EVENTS_PORT (and a
frame stream on 127.0.0.1:PORT), prints "ready R", waits for one client on each port, writes
that round's data, prints "sent R" once the writers' queues are empty, and exits while the
clients are still connected: the server goes away, as a DV program that stops does. Between
rounds the ports stay closed for --gap-s seconds (0.5), so that a client sees refused connects.

The process of a round leaves with os._exit: destroying a NetworkWriter that still has a client
deadlocks in dv-processing 2.0.4 (its I/O thread calls back into Python while the destructor
holds the GIL). A round that sees no client within --wait-s seconds (30) fails with status 2;
one whose serving script is killed exits at once.

Needs: python3 -m venv .venv && .venv/bin/pip install dv-processing numpy
"""

import argparse
import json
import os
import subprocess
import sys
import time

from lcg import Lcg

WIDTH, HEIGHT = 346, 260
SOURCE = "DAVIS346_net"


def make_round(index, count, with_frames):
    """The events (corners included) and frames of round `index`."""
    rng = Lcg(1000 + index)
    t = 1_000_000 * (index + 1)
    events = [[t, 0, 0, 1], [t, WIDTH - 1, HEIGHT - 1, 0]]
    while len(events) < count:
        t += rng.next(20)
        events.append([t, rng.next(WIDTH), rng.next(HEIGHT), rng.next(2)])
    frames = []
    if with_frames:
        for k in range(2):
            pixels = [(x * 3 + y * 7 + k * 11 + index * 5) % 256 for y in range(HEIGHT) for x in range(WIDTH)]
            frames.append(
                {
                    "timestamp": t + 1000 * (k + 1),
                    "exposure": 400 + k,
                    "width": WIDTH,
                    "height": HEIGHT,
                    "pixels": pixels,
                }
            )
    return {"events": events, "frames": frames}


def wait_for(condition, deadline, what, parent):
    while not condition():
        if os.getppid() != parent:
            os._exit(3)  # the serving script was killed: so is its round
        if time.monotonic() > deadline:
            print(f"timed out waiting for {what}", file=sys.stderr, flush=True)
            os._exit(2)
        time.sleep(0.002)


def serve_round(args, data):
    """One round in this process; never returns."""
    import dv_processing as dv
    import numpy as np

    compression = getattr(dv.CompressionType, args.compression)
    events = dv.io.Stream.EventStream(0, "events", SOURCE, (WIDTH, HEIGHT))
    events.setCompression(compression)
    writers = [dv.io.NetworkWriter("127.0.0.1", args.events_port, events)]
    if args.frames_port:
        frames = dv.io.Stream.FrameStream(0, "frames", SOURCE, (WIDTH, HEIGHT))
        frames.setCompression(compression)
        writers.append(dv.io.NetworkWriter("127.0.0.1", args.frames_port, frames))
    print(f"ready {args.round}", flush=True)
    deadline = time.monotonic() + args.wait_s
    for writer in writers:
        wait_for(lambda: writer.getClientCount() >= 1, deadline, "a client", args.parent)
    chunk = 700  # several packets per round
    rows = data["events"]
    for start in range(0, len(rows), chunk):
        store = dv.EventStore()
        for t, x, y, on in rows[start : start + chunk]:
            store.push_back(t, x, y, on != 0)
        writers[0].writeEvents(store)
    for frame in data["frames"]:
        image = np.array(frame["pixels"], dtype=np.uint8).reshape(frame["height"], frame["width"])
        writers[1].writeFrame(dv.Frame(frame["timestamp"], frame["exposure"], 0, 0, image, dv.FrameSource.SENSOR))
    for writer in writers:
        wait_for(lambda: writer.getQueuedPacketCount() == 0, deadline, "the queue to drain", args.parent)
    print(f"sent {args.round}", flush=True)
    time.sleep(0.1)
    os._exit(0)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_json")
    parser.add_argument("events_port", type=int)
    parser.add_argument("--frames-port", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--compression", default="NONE")
    parser.add_argument("--events", type=int, default=3000)
    parser.add_argument("--wait-s", type=float, default=30.0)
    parser.add_argument("--gap-s", type=float, default=0.5)
    parser.add_argument("--round", type=int, default=-1, help=argparse.SUPPRESS)
    parser.add_argument("--parent", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.round >= 0:
        with open(args.out_json) as data:
            serve_round(args, json.load(data)["rounds"][args.round])
    rounds = [make_round(i, args.events, args.frames_port != 0) for i in range(args.rounds)]
    with open(args.out_json, "w") as out:
        json.dump({"width": WIDTH, "height": HEIGHT, "rounds": rounds}, out)
    for index in range(args.rounds):
        if index > 0:
            time.sleep(args.gap_s)
        status = subprocess.call(
            [sys.executable] + sys.argv + ["--round", str(index), "--parent", str(os.getpid())]
        )
        if status != 0:
            sys.exit(f"round {index} failed with status {status}")


if __name__ == "__main__":
    main()
