"""The launcher's live view (--foxglove): a real WebSocket client speaking the Foxglove
WebSocket protocol subscribes to a paced lock-step run and decodes what it receives: the
importance map and the drones' poses, as the launcher heard them; and a client that
subscribes late gets a topic's latest message without waiting for the next."""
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
from rclpy.serialization import deserialize_message, serialize_message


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
        try:
            got = asyncio.run(receive(websockets, address, {"/importance_map", "/drone1/pose"}))
        except Exception as e:
            proc.wait(300)
            reader.join(10)
            raise AssertionError(f"{e!r}; the launcher printed:\n{''.join(lines)}") from e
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


def test_a_late_subscriber_gets_the_latest_message_at_once():
    """Two map messages are written before any client connects and none after: the client's
    subscription alone brings it the second, with its log time."""
    import websockets
    from angle_coverage_ros.launcher.live_view import LiveView
    live = LiveView([("/importance_map", OccupancyGrid)], port=0)
    try:
        for width in (3, 7):
            grid = OccupancyGrid()
            grid.info.width = width
            live.write("/importance_map", serialize_message(grid), 1000 + width)
        got = asyncio.run(receive(websockets, live.url, {"/importance_map"}, timeout=20.0,
                                  log_times=True))
    finally:
        live.close()
    data, log_ns = got["/importance_map"]
    assert deserialize_message(data, OccupancyGrid).info.width == 7 and log_ns == 1007


async def receive(websockets, address, topics, timeout=60.0, log_times=False):
    """The first message of each topic: advertise -> subscribe -> binary message data
    (opcode 1, subscription id u32, log time u64, payload); with log_times, (payload, log
    time)."""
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
                if isinstance(msg, str):      # the server refusing a subscription says so
                    op = json.loads(msg)
                    assert not (op.get("op") == "status" and op.get("level") == 2), op
                elif msg[0] == 1:
                    sub, log_ns = struct.unpack_from("<IQ", msg, 1)
                    got.setdefault(subs[sub], (msg[13:], log_ns) if log_times else msg[13:])
    return got
