"""Prints controller/state, one line per sample: `python probe.py [INSTANCE] [--count N]`.

Started by the launcher (a `command` node) it reads its instance from the environment; by hand,
give the instance name (the launch config's `name`).
"""

import sys

import predator

args = sys.argv[1:]
count = int(args[args.index("--count") + 1]) if "--count" in args else None
names = [a for a in args if not a.startswith("--") and a != str(count)]
with predator.Stage(instance=names[0] if names else None, node="pyprobe") as stage:
    state = stage.input(predator.CONTROLLER_STATE)
    seen = 0

    def show(s: predator.ControllerState) -> None:
        global seen
        print(f"seq {s.stamp.seq} {predator.FSM_NAMES[s.fsm_state]} "
              f"stop={predator.STOP_NAMES[s.stop_reason]} linear={s.linear_mps:.3f} m/s "
              f"angular={s.angular_radps:.3f} rad/s prey_age={s.prey_age_ms:.1f} ms", flush=True)
        seen += 1
        if count is not None and seen >= count:
            stage.stop()

    stage.run({state: show})
