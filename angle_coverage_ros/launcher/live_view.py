"""The mission served live to Foxglove over a WebSocket (angle-coverage-launch --foxglove):
every topic the launcher hears, as the CDR bytes it received with the message's ros2msg
schema (the MCAP recording's), so that Foxglove shows it as from a ROS 2 bridge, on a machine
without ROS. A client that subscribes gets the topic's latest message at once, as a
transient-local reader would, so the map shows without waiting for the next view. Needs the
foxglove-sdk wheel (the package's `live` extra)."""
from __future__ import annotations

import threading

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
        self.channels, self.latest = {}, {}
        self._lock = threading.Lock()
        view = self

        class Listener(foxglove.websocket.ServerListener):
            def on_subscribe(self, client, channel) -> None:
                view.send_latest(channel.topic)

        self.server = foxglove.start_server(name="angle_coverage_ros", host=host, port=port,
                                            context=self.context, server_listener=Listener())
        self.url = f"ws://{host}:{self.server.port}"

    def add_topic(self, topic: str, msg_class) -> None:
        name = type_name(msg_class)
        schema = self._foxglove.Schema(name=name, encoding="ros2msg",
                                       data=full_definition(name).encode())
        self.channels[topic] = self._foxglove.Channel(topic, message_encoding="cdr", schema=schema,
                                                      context=self.context)

    def write(self, topic: str, data: bytes, log_ns: int) -> None:
        with self._lock:
            self.latest[topic] = (bytes(data), log_ns)
            self.channels[topic].log(self.latest[topic][0], log_time=log_ns)

    def send_latest(self, topic: str) -> None:
        """On a new subscription: the latest message again (the channel's other subscribers
        get it once more, which a viewer shows as the same state)."""
        with self._lock:
            if topic in self.latest:
                data, log_ns = self.latest[topic]
                self.channels[topic].log(data, log_time=log_ns)

    def close(self) -> None:
        self.server.stop()
