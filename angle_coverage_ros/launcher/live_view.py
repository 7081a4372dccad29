"""The mission served live to Foxglove over a WebSocket (angle-coverage-launch --foxglove):
every topic the launcher hears, as the CDR bytes it received with the message's ros2msg
schema (the MCAP recording's), so that Foxglove shows it as from a ROS 2 bridge, on a machine
without ROS. Needs the foxglove-sdk wheel (the package's `live` extra)."""
from __future__ import annotations

from angle_coverage_ros.launcher.recorder import full_definition, type_name

DEFAULT_PORT = 8765


def available() -> bool:
    import importlib.util
    return importlib.util.find_spec("foxglove") is not None


class LiveView:
    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1"):
        import foxglove
        self._foxglove = foxglove
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="angle_coverage_ros", host=host, port=port,
                                            context=self.context)
        self.url = f"ws://{host}:{self.server.port}"
        self.channels = {}

    def add_topic(self, topic: str, msg_class) -> None:
        name = type_name(msg_class)
        schema = self._foxglove.Schema(name=name, encoding="ros2msg",
                                       data=full_definition(name).encode())
        self.channels[topic] = self._foxglove.Channel(topic, message_encoding="cdr", schema=schema,
                                                      context=self.context)

    def write(self, topic: str, data: bytes, log_ns: int) -> None:
        self.channels[topic].log(bytes(data), log_time=log_ns)

    def close(self) -> None:
        self.server.stop()
