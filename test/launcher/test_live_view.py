"""The launcher's live view (--foxglove): a real WebSocket client speaking the Foxglove
WebSocket protocol subscribes to a paced lock-step run and decodes what it receives: the
importance map and the drones' poses, as the launcher heard them."""
import asyncio
import json
import re
import struct
import subprocess
import sys
import threading

import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.serialization import deserialize_message


def test_a_websocket_client_receives_the_map_and_the_poses(tmp_path, paper):
    import websockets
    proc = subprocess.Popen([sys.executable, "-m", "angle_coverage_ros.launcher", "--out",
                             str(tmp_path / "out"), "--timeout", "120", "--duration", "3",
                             "--pace", "1", "--no-record", "--no-report", "--foxglove", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, url = [], threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if "ws://" in line:
                url.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert url.wait(120), "".join(lines)
        address = re.search(r"ws://[0-9.]+:\d+", next(l for l in lines if "ws://" in l)).group(0)
        got = asyncio.run(receive(websockets, address, {"/importance_map", "/drone1/pose"}))
    finally:
        code = proc.wait(300)
        reader.join(10)
    assert code == 0, "".join(lines)
    grid = deserialize_message(got["/importance_map"], OccupancyGrid)
    assert (grid.info.width, grid.info.height) == (100, 100) and grid.header.frame_id == "world"
    assert grid.info.resolution == pytest.approx(paper.field_cell)
    pose = deserialize_message(got["/drone1/pose"], PoseStamped)
    assert pose.header.frame_id == "world" and pose.pose.position.z == paper.altitude
    assert -1.5 <= pose.pose.position.x <= 1.5 and -1.5 <= pose.pose.position.y <= 1.5


async def receive(websockets, address, topics, timeout=60.0):
    """The first message of each topic: advertise -> subscribe -> binary message data
    (opcode 1, subscription id u32, log time u64, payload)."""
    got = {}
    async with websockets.connect(address, subprotocols=["foxglove.sdk.v1",
                                                         "foxglove.websocket.v1"]) as ws:
        channels = {}
        async with asyncio.timeout(timeout):
            while set(channels) < topics:
                msg = await ws.recv()
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op.get("op") == "advertise":
                        for ch in op["channels"]:
                            if ch["topic"] in topics:
                                assert ch["encoding"] == "cdr"
                                assert ch["schemaEncoding"] == "ros2msg"
                                channels[ch["topic"]] = ch["id"]
            subs = {k: topic for k, topic in enumerate(sorted(channels))}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": k, "channelId": channels[topic]} for k, topic in subs.items()]}))
            while set(got) < topics:
                msg = await ws.recv()
                if isinstance(msg, bytes) and msg[0] == 1:
                    sub, _ = struct.unpack_from("<IQ", msg, 1)
                    got.setdefault(subs[sub], msg[13:])
    return got
