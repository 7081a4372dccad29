"""MCAP recording of raw ROS 2 messages, readable by ros2 bag and Foxglove.

Each channel carries CDR bytes as received; its schema is the message's full "ros2msg"
definition: the .msg text, then every dependency once, depth first in sorted order, each
after a line of 80 '=' and "MSG: pkg/Type" (what rosbag2 writes). Its metadata holds
offered_qos_profiles, the QoS its publishers offered, in rosbag2's YAML (metadata version 9),
so that `ros2 bag play` offers the same; a channel is registered at its first message, when
its publishers are known.
"""
from __future__ import annotations

import os
import re
import struct
import sys
from pathlib import Path

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def type_name(msg_class) -> str:
    """geometry_msgs.msg.PoseStamped -> 'geometry_msgs/msg/PoseStamped'."""
    pkg, ns = msg_class.__module__.split(".")[:2]
    return f"{pkg}/{ns}/{msg_class.__name__}"


def _msg_text(pkg: str, name: str) -> str:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes + [sys.prefix]:
        path = Path(prefix) / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    raise FileNotFoundError(f"{pkg}/msg/{name}.msg is in no prefix of AMENT_PREFIX_PATH or {sys.prefix}")


def _dependencies(text: str, pkg: str) -> set[str]:
    deps = set()
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        tok = re.sub(r"<=\d+$", "", re.sub(r"\[[^\]]*\]$", "", line.split()[0]))
        if tok in PRIMITIVES:
            continue
        parts = tok.split("/")
        deps.add(f"{parts[0]}/{parts[-1]}" if len(parts) > 1 else f"{pkg}/{tok}")
    return deps


def full_definition(name: str) -> str:
    """The concatenated definition of 'pkg/msg/Type'."""
    seen: set[str] = set()

    def walk(pkg: str, msg: str) -> str:
        text = _msg_text(pkg, msg)
        out = text
        for dep in sorted(_dependencies(text, pkg)):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + walk(*dep.split("/"))
        return out

    pkg, _, msg = name.split("/")
    return walk(pkg, msg)


def _duration(d) -> dict:
    ns = d.nanoseconds
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos_profiles(profiles) -> str:
    """rclpy QoS profiles (a topic's publishers') as rosbag2 writes them."""
    import yaml
    return yaml.safe_dump([{
        "history": p.history.name.lower(), "depth": int(p.depth),
        "reliability": p.reliability.name.lower(), "durability": p.durability.name.lower(),
        "deadline": _duration(p.deadline), "lifespan": _duration(p.lifespan),
        "liveliness": p.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(p.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions)}
        for p in profiles], sort_keys=False)


class McapRecorder:
    """Writes raw messages of registered topics to one MCAP file. offered(topic): the QoS
    profiles of the topic's publishers."""

    def __init__(self, path: Path, offered=lambda topic: [], chunk_size: int = 1 << 20):
        from mcap.writer import CompressionType, Writer
        self._file = open(path, "wb")
        # LZ4: a lock-step run must not wait for the recorder; zstd costs several times more CPU
        self._writer = Writer(self._file, compression=CompressionType.LZ4, chunk_size=chunk_size)
        self._writer.start(profile="ros2", library="angle_coverage_ros")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._offered = offered
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msg_class) -> None:
        name = type_name(msg_class)
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(
                name=name, encoding="ros2msg", data=full_definition(name).encode())
        self._types[topic] = name
        self._seq[topic] = 0
        self.counts[topic] = 0

    def write(self, topic: str, data: bytes, log_ns: int, publish_ns: int) -> None:
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[self._types[topic]],
                metadata={"offered_qos_profiles": offered_qos_profiles(self._offered(topic))})
        self._writer.add_message(channel_id=self._channels[topic], data=bytes(data),
                                 sequence=self._seq[topic], log_time=log_ns,
                                 publish_time=publish_ns or log_ns)
        self._seq[topic] += 1
        self.counts[topic] += 1

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()
            self._file.close()
            self._file = None


def salvage(src: Path, dst: Path) -> int:
    """The messages of every complete chunk of a recording cut short (its launcher killed:
    no summary, no footer, maybe half a chunk), written to a new, complete MCAP file; returns
    how many. A reader refuses the cut file; this one reads records in order and stops at the
    first that is incomplete."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    count = 0
    with open(src, "rb") as f, open(dst, "wb") as out:
        writer = Writer(out, compression=CompressionType.LZ4)
        writer.start(profile="ros2", library="angle_coverage_ros")
        schemas, channels = {}, {}
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                                record.data)
                elif isinstance(record, Channel):
                    channels[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schemas[record.schema_id],
                        dict(record.metadata))
                elif isinstance(record, Message):
                    writer.add_message(channels[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    count += 1
        except (McapError, EOFError, ValueError, KeyError, struct.error):
            pass                        # the cut: everything before it is kept
        writer.finish()
    return count


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser(description="Recover the complete chunks of a mission.mcap "
                                             "that was cut short (its launcher killed).")
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    args = ap.parse_args()
    prog = "python -m angle_coverage_ros.launcher.recorder"
    refused = (f"{args.src}: no such recording" if not args.src.is_file() else
               f"{args.dst}: is the recording itself: write the recovered one elsewhere"
               if args.dst.exists() and args.dst.resolve() == args.src.resolve() else None)
    if refused:
        print(f"{prog}: {refused}", file=sys.stderr)
        sys.exit(2)
    print(f"{salvage(args.src, args.dst)} messages recovered into {args.dst}")
