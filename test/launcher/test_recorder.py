"""A recording cut short (the launcher SIGKILLed mid-run): the mcap reader refuses it, and
recorder.salvage() recovers every message of its complete chunks into a valid file."""
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from angle_coverage_ros.launcher.recorder import McapRecorder


def test_a_cut_recording_is_refused_and_its_complete_chunks_salvaged(tmp_path):
    path = tmp_path / "mission.mcap"
    rec = McapRecorder(path, chunk_size=4096)           # many small chunks
    rec.add_topic("/objective", Float64)
    for k in range(2000):
        rec.write("/objective", serialize_message(Float64(data=float(k))), k + 1, k + 1)
    rec._file.flush()                                   # what reached the disk before the kill
    whole = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) * 2 // 3])       # the launcher died here: no summary
    with pytest.raises(Exception), open(cut, "rb") as f:
        list(make_reader(f).iter_messages())
    fixed = tmp_path / "fixed.mcap"
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.launcher.recorder",
                           str(cut), str(fixed)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    got = [m.ros_msg.data for m in read_ros2_messages(str(fixed))]
    n = int(proc.stdout.split()[0])
    assert got == [float(k) for k in range(n)]          # every one, in order, from the start
    assert 1000 < n < 2000                               # the complete chunks of the first 2/3
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()           # a complete file: it has a summary
    (channel,) = summary.channels.values()
    assert "offered_qos_profiles" in channel.metadata
    rec.close()
    # the recording is never its own destination, and a missing one is named
    for src, dst, says in ((cut, tmp_path / "." / "cut.mcap", "is the recording itself"),
                           (tmp_path / "none.mcap", fixed, "no such recording")):
        proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.launcher.recorder",
                               str(src), str(dst)], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and says in proc.stderr and "Traceback" not in proc.stderr
    assert cut.read_bytes() == whole[: len(whole) * 2 // 3]


def test_header_stamps_read_in_place_equal_the_decoded_ones():
    """Every HEADER_FIRST type, serialized by rclpy, stamps from 0 to past 2^31 ns: the 8 bytes
    after the encapsulation are header.stamp."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray, PoseStamped, TwistStamped
    from nav_msgs.msg import OccupancyGrid

    from angle_coverage_ros.launcher.decode import HEADER_FIRST, header_stamp_ns
    types = [PoseStamped, TwistStamped, PoseArray, OccupancyGrid, DiagnosticArray]
    assert {t.__name__ for t in types} == HEADER_FIRST
    for cls in types:
        for sec, nanosec in ((0, 0), (3, 100_000_000), (40, 999_999_999), (2**31 - 1, 1)):
            msg = cls()
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = "world"
            assert header_stamp_ns(serialize_message(msg)) == sec * 10**9 + nanosec
