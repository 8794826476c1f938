#!/usr/bin/env python3
"""Per-event decisions of dv-processing's BackgroundActivityNoiseFilter on a raw event file.

Usage: dv_ba_decisions.py EVENTS.bin WIDTH HEIGHT DT_US [--out FILE]

EVENTS.bin holds 16-byte little-endian records: i64 t_us, u16 x, u16 y, u8 polarity, 3 bytes
padding (predator's DvsEvent). Timestamps must be >= 0 and non-decreasing: dv-processing's
EventStore refuses anything else.

Prints one JSON line: {"dv_processing": version, "events": n, "passed": k, "decisions": "0110..."}
with one character per input event ('1' passed). With --out FILE, the decisions go to FILE as
one byte (0 or 1) per event instead, and the JSON line has no "decisions".

The decisions come from calling the filter's `retain` on one event after another (the per-event
test that `generateEvents` applies); the script also runs the batch API (`accept` then
`generateEvents`) on a fresh filter and exits with status 1 if the two do not pass the same
events, so the decisions are those of the filter as normally used.

Exit status 3: dv_processing (or numpy) cannot be imported.
"""
import json
import sys
from datetime import timedelta

try:
    import numpy as np
    import dv_processing as dv
except ImportError as err:  # the caller decides whether a missing peer is an error
    print(f"dv_ba_decisions.py: {err}", file=sys.stderr)
    sys.exit(3)

RECORD = np.dtype([("t", "<i8"), ("x", "<u2"), ("y", "<u2"), ("p", "u1"), ("pad", "V3")])


def main(argv):
    args = argv[1:]
    out_path = None
    if "--out" in args:
        i = args.index("--out")
        out_path = args[i + 1]
        del args[i : i + 2]
    if len(args) != 4:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    path, width, height, dt_us = args[0], int(args[1]), int(args[2]), int(args[3])
    rec = np.fromfile(path, dtype=RECORD)
    events = list(zip(rec["t"].tolist(), rec["x"].tolist(), rec["y"].tolist(),
                      (rec["p"] != 0).tolist()))
    duration = timedelta(microseconds=dt_us)

    one_by_one = dv.noise.BackgroundActivityNoiseFilter((width, height),
                                                        backgroundActivityDuration=duration)
    decisions = [one_by_one.retain(dv.Event(*e)) for e in events]

    batch = dv.noise.BackgroundActivityNoiseFilter((width, height),
                                                   backgroundActivityDuration=duration)
    store = dv.EventStore()
    for e in events:
        store.push_back(*e)
    batch.accept(store)
    passed = [(e.timestamp(), e.x(), e.y(), e.polarity()) for e in batch.generateEvents()]
    if passed != [e for e, d in zip(events, decisions) if d]:
        print("dv_ba_decisions.py: retain() and generateEvents() disagree", file=sys.stderr)
        return 1

    result = {"dv_processing": getattr(dv, "__version__", "unknown"), "events": len(events),
              "passed": len(passed)}
    if out_path is None:
        result["decisions"] = "".join("1" if d else "0" for d in decisions)
    else:
        np.array(decisions, dtype=np.uint8).tofile(out_path)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
