#!/usr/bin/env python3
"""A scripted ROS 2 robot on Eclipse Cyclone DDS (PyPI `cyclonedds`), an independent DDS
implementation: it publishes sensor_msgs/LaserScan on `rt/<scan>` and prints every
geometry_msgs/Twist it receives on `rt/<cmd_vel>`, as ROS 2 names its DDS topics and types.

DDS stays on loopback: interface `lo` only, multicast off, the one peer 127.0.0.1.

Output, one JSON object per line on stdout:
  {"event": "ready"}
  {"event": "twist", "t_ns": <CLOCK_MONOTONIC ns>, "linear": [x, y, z], "angular": [x, y, z],
   "scene": "<scene in force when it arrived>"}
Commands, one per line on stdin:
  clear                  every ray returns `--far` metres
  obstacle D B W         rays within W/2 degrees of bearing B (degrees, positive left) return D m
  silent                 stop publishing scans (the controller must stop: never drive blind)
  quit
"""

import argparse
import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass

CYCLONE_LOOPBACK = (
    "<CycloneDDS><Domain id='any'>"
    "<General><Interfaces><NetworkInterface name='lo' multicast='false'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>"
    "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
    "</Domain></CycloneDDS>"
)
# Before cyclonedds is imported: it reads the configuration when the first entity is made.
os.environ["CYCLONEDDS_URI"] = CYCLONE_LOOPBACK

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float32, float64, int32, sequence, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
class LaserScan_(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header_
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3_
    angular: Vector3_


RAYS = 360


def ranges_for(scene, far):
    """The ranges of one scan: RAYS rays from -pi, counter-clockwise."""
    out = [far] * RAYS
    if scene[0] == "obstacle":
        d, b, w = scene[1], math.radians(scene[2]), math.radians(scene[3])
        for i in range(RAYS):
            a = -math.pi + i * 2 * math.pi / RAYS
            diff = math.atan2(math.sin(a - b), math.cos(a - b))
            if abs(diff) <= w / 2:
                out[i] = d
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--scan-topic", default="rt/scan")
    ap.add_argument("--cmd-vel-topic", default="rt/cmd_vel")
    ap.add_argument("--scan-hz", type=float, default=20.0)
    ap.add_argument("--far", type=float, default=8.0)
    ap.add_argument("--timeout-s", type=float, default=120.0, help="exit by itself after this")
    args = ap.parse_args()

    dp = DomainParticipant(args.domain)
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    command = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    scan_writer = DataWriter(dp, Topic(dp, args.scan_topic, LaserScan_), qos=sensor)
    twist_reader = DataReader(dp, Topic(dp, args.cmd_vel_topic, Twist_), qos=command)

    lock = threading.Lock()
    state = {"scene": ("clear",), "name": "clear", "quit": False}

    def read_commands():
        for line in sys.stdin:
            words = line.split()
            if not words:
                continue
            with lock:
                if words[0] == "clear":
                    state["scene"], state["name"] = ("clear",), "clear"
                elif words[0] == "obstacle" and len(words) == 4:
                    state["scene"] = ("obstacle", float(words[1]), float(words[2]), float(words[3]))
                    state["name"] = line.strip()
                elif words[0] == "silent":
                    state["scene"], state["name"] = ("silent",), "silent"
                elif words[0] == "quit":
                    state["quit"] = True
                else:
                    print(json.dumps({"event": "error", "line": line.strip()}), flush=True)
        with lock:
            state["quit"] = True

    threading.Thread(target=read_commands, daemon=True).start()
    print(json.dumps({"event": "ready"}), flush=True)

    deadline = time.monotonic() + args.timeout_s
    period = 1.0 / args.scan_hz
    next_scan = time.monotonic()
    while time.monotonic() < deadline:
        with lock:
            if state["quit"]:
                break
            scene, name = state["scene"], state["name"]
        now = time.monotonic()
        if now >= next_scan:
            next_scan += period
            if scene[0] != "silent":
                t = time.time_ns()
                scan_writer.write(LaserScan_(
                    header=Header_(stamp=Time_(sec=t // 10**9, nanosec=t % 10**9), frame_id="laser"),
                    angle_min=-math.pi,
                    angle_max=math.pi - 2 * math.pi / RAYS,
                    angle_increment=2 * math.pi / RAYS,
                    time_increment=0.0,
                    scan_time=period,
                    range_min=0.05,
                    range_max=30.0,
                    ranges=ranges_for(scene, args.far),
                    intensities=[],
                ))
        for twist in twist_reader.take(N=64):
            if not isinstance(twist, Twist_):
                continue  # an invalid-sample notice
            print(json.dumps({
                "event": "twist",
                "t_ns": time.monotonic_ns(),
                "linear": [twist.linear.x, twist.linear.y, twist.linear.z],
                "angular": [twist.angular.x, twist.angular.y, twist.angular.z],
                "scene": name,
            }), flush=True)
        time.sleep(0.002)


if __name__ == "__main__":
    main()
