"""A stand-in CNN: publishes scripted outputs on cnn/output, as the inferencer would.

params: steps = [{ class = "L:M", ms = 500 }, ...] (default one step of "C:M"), each class held
for its ms, then the script repeats; rate_hz (default 100); confidence (default 0.91).
"""

import time

import predator

with predator.Stage() as stage:
    steps = stage.params.get("steps", [{"class": "C:M", "ms": 1000}])
    confidence = stage.params.get("confidence", 0.91)
    cycle_ms = sum(s["ms"] for s in steps)
    output = stage.output(predator.CNN_OUTPUT)
    start = time.monotonic()

    def publish() -> None:
        t = (time.monotonic() - start) * 1000 % cycle_ms
        for step in steps:
            t -= step["ms"]
            if t < 0:
                break
        winner = predator.CNN_OUTPUT_NAMES.index(step["class"])
        rest = (1 - confidence) / (predator.CNN_OUTPUTS - 1)

        def fill(m: predator.CnnOutput) -> None:
            for i in range(predator.CNN_OUTPUTS):
                m.probabilities[i] = confidence if i == winner else rest

        output.publish(fill)

    stage.run(period_s=1 / stage.params.get("rate_hz", 100.0), on_tick=publish)
