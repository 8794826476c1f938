"""Reads an MCAP trial of `predator record` with the `mcap` and `mcap-ros2-support` packages
(readers independent of predator's) and prints what it holds as one JSON object.

usage: read_trial.py FILE [--killed] [--counts]

--killed reads a file whose recorder was killed (no summary, no footer): record by record up to
the first one that is not whole, as any streaming reader does. --counts only counts the messages
of each channel (no decoding), for a quick look at a growing file.
"""

import hashlib
import json
import struct
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory


def digest(value: dict) -> str:
    """A digest of a message without its stamp (which a replay makes its own)."""
    content = {k: v for k, v in value.items() if k != "stamp"}
    if isinstance(content.get("header"), dict):
        content["header"] = {k: v for k, v in content["header"].items() if k != "stamp"}
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()


def main() -> None:
    path = sys.argv[1]
    killed = "--killed" in sys.argv[2:]
    counts_only = "--counts" in sys.argv[2:]
    channels = {}
    images = []
    cnn_json = []
    cnn_outputs = []
    commands = []
    ros = {"twists": [], "scan_rays": [], "odom_quaternion_norms": []}
    error = None
    statistics = None
    attachments = []
    metadata = {}
    decoder = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        if killed:
            reader = NonSeekingReader(f, decoder_factories=[decoder])
        else:
            reader = make_reader(f, decoder_factories=[decoder])
            summary = reader.get_summary()
            statistics = {
                "message_count": summary.statistics.message_count,
                "channel_message_counts": {
                    summary.channels[k].topic: v
                    for k, v in summary.statistics.channel_message_counts.items()
                },
            }
            attachments = [a.name for a in reader.iter_attachments()]
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            f.seek(0)
            reader = make_reader(f, decoder_factories=[decoder])
        try:
            # A killed file is read as a stream reads it, in file order, up to the cut.
            for schema, channel, message in reader.iter_messages(log_time_order=not killed):
                c = channels.setdefault(
                    channel.topic,
                    {
                        "count": 0,
                        "schema": schema.name if schema else "",
                        "schema_encoding": schema.encoding if schema else "",
                        "message_encoding": channel.message_encoding,
                        "seqs": [],
                        "log_times": [],
                        "digests": [],
                    },
                )
                c["count"] += 1
                c["seqs"].append(message.sequence)
                c["log_times"].append(message.log_time)
                if counts_only:
                    continue
                if channel.message_encoding == "json":
                    value = json.loads(message.data)
                    c["digests"].append(digest(value))
                    if channel.topic.startswith("launcher/"):
                        c["last"] = value
                    if channel.topic == "cnn/output":
                        cnn_outputs.append(
                            {
                                "origin_t_us": value["stamp"]["origin_t_us"],
                                "probabilities": value["probabilities"],
                            }
                        )
                    if channel.topic == "controller/state":
                        commands.append([value["linear_mps"], value["angular_radps"]])
                    if channel.topic == "cnn/input":
                        side = value["side"]
                        cnn_json.append(
                            {"seq": value["stamp"]["seq"], "values": value["values"][: side * side]}
                        )
                elif channel.message_encoding == "cdr":
                    key = channel.id
                    if key not in decoders:
                        decoders[key] = decoder.decoder_for("cdr", schema)
                    decoded = decoders[key](message.data)
                    name = schema.name if schema else ""
                    if name == "geometry_msgs/msg/Twist":
                        ros["twists"].append(
                            [decoded.linear.x, decoded.linear.y, decoded.angular.z]
                        )
                        continue
                    if name == "sensor_msgs/msg/LaserScan":
                        ros["scan_rays"].append(len(decoded.ranges))
                        continue
                    if name == "nav_msgs/msg/Odometry":
                        q = decoded.pose.pose.orientation
                        ros["odom_quaternion_norms"].append(
                            (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) ** 0.5
                        )
                        continue
                    image = decoded
                    if image.encoding == "32FC1":
                        n = image.width * image.height
                        values = list(struct.unpack("<%df" % n, bytes(image.data)))
                    else:
                        values = None
                    images.append(
                        {
                            "topic": channel.topic,
                            "seq": message.sequence,
                            "width": image.width,
                            "height": image.height,
                            "encoding": image.encoding,
                            "step": image.step,
                            "frame_id": image.header.frame_id,
                            "stamp_ns": image.header.stamp.sec * 1_000_000_000
                            + image.header.stamp.nanosec,
                            "publish_time": message.publish_time,
                            "values": values,
                        }
                    )
        except Exception as e:  # the end of a killed recording
            if not killed:
                raise
            error = "%s: %s" % (type(e).__name__, e)
    print(
        json.dumps(
            {
                "channels": channels,
                "images": images,
                "cnn_json": cnn_json,
                "cnn_outputs": cnn_outputs,
                "commands": commands,
                "ros": ros,
                "statistics": statistics,
                "attachments": attachments,
                "metadata": metadata,
                "error": error,
            }
        )
    )


if __name__ == "__main__":
    main()
