#!/usr/bin/env python3
"""Writes AEDAT 4.0 files with dv-processing, the independent peer of predator's reader.

Usage:
    write_aedat4.py OUT_DIR            # interop files: OUT_DIR/<COMPRESSION>.aedat4 for NONE,
                                       # LZ4, LZ4_HIGH, ZSTD, ZSTD_HIGH, and OUT_DIR/expected.json
    write_aedat4.py OUT_DIR --bench N  # N events only: OUT_DIR/bench_<COMPRESSION>.aedat4 for
                                       # NONE, LZ4, ZSTD

The interop files hold the same deterministic data: a few thousand events on a 346x260 sensor,
in several packets, a few 8-bit frames, IMU samples and triggers. expected.json holds that data
as it was handed to dv-processing, in DV's conventions (origin top-left, frame rows from the
top): {"width", "height", "events": [[t, x, y, on], ...], "frames": [{"timestamp", "exposure",
"width", "height", "pixels": [row-major bytes]}], "imu": [{"t", "temperature", "accel": [3],
"gyro": [3]}], "triggers": [[t, type], ...]}. Every file is read back with dv-processing's own
reader, and the script fails if its events differ.

Needs: python3 -m venv .venv && .venv/bin/pip install dv-processing numpy
"""

import json
import os
import sys

import dv_processing as dv
import numpy as np

from lcg import Lcg

WIDTH, HEIGHT = 346, 260
COMPRESSIONS = ["NONE", "LZ4", "LZ4_HIGH", "ZSTD", "ZSTD_HIGH"]


def make_events(count, seed=7):
    """(t, x, y, on) tuples in time order, corners included."""
    rng = Lcg(seed)
    events = [(1000, 0, 0, True), (1000, WIDTH - 1, HEIGHT - 1, False)]
    t = 1000
    while len(events) < count:
        t += rng.next(20)
        events.append((t, rng.next(WIDTH), rng.next(HEIGHT), rng.next(2) == 1))
    return events


def make_frames():
    """Three 8-bit grey frames of a pattern that shows row and column order."""
    frames = []
    for k in range(3):
        y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
        image = ((x * 3 + y * 7 + k * 11) % 256).astype(np.uint8)
        frames.append({"timestamp": 20_000 + k * 10_000, "exposure": 500 + k, "image": image})
    return frames


def f32(value):
    """The float32 nearest `value`, as a Python float (exact in JSON)."""
    return float(np.float32(value))


def make_imu():
    return [
        {
            "t": 1500 + 1000 * i,
            "temperature": f32(30 + i * 0.25),
            "accel": [f32(i * 0.125), f32(-1 + i * 0.0625), f32(0.5)],
            "gyro": [f32(i), f32(-i * 0.5), f32(3.75)],
        }
        for i in range(25)
    ]


def make_triggers():
    return [(2500 + 700 * i, 1 + i % 9) for i in range(12)]


def event_store(events):
    store = dv.EventStore()
    for t, x, y, on in events:
        store.push_back(t, x, y, on)
    return store


def write_interop(out_dir):
    events = make_events(5000)
    frames = make_frames()
    imu = make_imu()
    triggers = make_triggers()
    chunk = 700  # several event packets
    for name in COMPRESSIONS:
        path = os.path.join(out_dir, name + ".aedat4")
        config = dv.io.MonoCameraWriter.Config("DAVIS346_test", getattr(dv.CompressionType, name))
        config.addEventStream((WIDTH, HEIGHT))
        config.addFrameStream((WIDTH, HEIGHT))
        config.addImuStream()
        config.addTriggerStream()
        writer = dv.io.MonoCameraWriter(path, config)
        writer.setPackagingCount(10)
        for start in range(0, len(events), chunk):
            writer.writeEvents(event_store(events[start : start + chunk]))
        for frame in frames:
            writer.writeFrame(
                dv.Frame(frame["timestamp"], frame["exposure"], 0, 0, frame["image"], dv.FrameSource.SENSOR)
            )
        for s in imu:
            a, g = s["accel"], s["gyro"]
            writer.writeImu(dv.IMU(s["t"], s["temperature"], *a, *g, 0.0, 0.0, 0.0))
        for t, kind in triggers:
            writer.writeTrigger(dv.Trigger(t, dv.TriggerType(kind)))
        del writer
        check_events(path, events)
    expected = {
        "width": WIDTH,
        "height": HEIGHT,
        "events": [[t, x, y, int(on)] for t, x, y, on in events],
        "frames": [
            {
                "timestamp": f["timestamp"],
                "exposure": f["exposure"],
                "width": WIDTH,
                "height": HEIGHT,
                "pixels": f["image"].reshape(-1).tolist(),
            }
            for f in frames
        ],
        "imu": imu,
        "triggers": [list(t) for t in triggers],
    }
    with open(os.path.join(out_dir, "expected.json"), "w") as out:
        json.dump(expected, out)


def check_events(path, events):
    """Reads `path` back with dv-processing and fails unless its events are `events`."""
    recording = dv.io.MonoCameraRecording(path)
    got = []
    while True:
        batch = recording.getNextEventBatch()
        if batch is None:
            break
        array = batch.numpy()
        got.extend(zip(array["timestamp"].tolist(), array["x"].tolist(), array["y"].tolist(), array["polarity"].tolist()))
    want = [(t, x, y, int(on)) for t, x, y, on in events]
    if [(t, x, y, int(p)) for t, x, y, p in got] != want:
        sys.exit(f"{path}: dv-processing reads back other events than it was given")


def write_bench(out_dir, count):
    store = event_store(make_events(count, seed=11))
    for name in ["NONE", "LZ4", "ZSTD"]:
        path = os.path.join(out_dir, "bench_" + name + ".aedat4")
        config = dv.io.MonoCameraWriter.Config("DAVIS346_bench", getattr(dv.CompressionType, name))
        config.addEventStream((WIDTH, HEIGHT))
        writer = dv.io.MonoCameraWriter(path, config)
        writer.writeEvents(store)
        del writer


def main():
    if len(sys.argv) == 2:
        write_interop(sys.argv[1])
    elif len(sys.argv) == 4 and sys.argv[2] == "--bench":
        write_bench(sys.argv[1], int(sys.argv[3]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
