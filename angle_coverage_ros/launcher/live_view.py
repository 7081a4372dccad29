"""The mission served live to Foxglove over a WebSocket (angle-coverage-launch --foxglove):
every topic the launcher hears, as the CDR bytes it received with the message's ros2msg
schema (the MCAP recording's), so that Foxglove shows it as from a ROS 2 bridge, on a machine
without ROS. A client that subscribes gets the topic's latest message at once, as a
transient-local reader would, so the map shows without waiting for the next view. Needs the
foxglove-sdk wheel (the package's `live` extra).

Every channel is made before the server starts: a client connected when a channel appears can
be told of it before the server's own table of that client's channels holds it, and a client
that subscribes at once is then refused ("unknown channel"), measured with foxglove-sdk 0.30.
The channels a client finds when it connects are in that table before it is heard."""
from __future__ import annotations

import threading

from angle_coverage_ros.launcher.recorder import full_definition, type_name

DEFAULT_PORT = 8765


def available() -> bool:
    import importlib.util
    return importlib.util.find_spec("foxglove") is not None


class LiveView:
    def __init__(self, topics, port: int = DEFAULT_PORT, host: str = "127.0.0.1"):
        """topics: (topic, message class) pairs, every topic the view will serve."""
        import foxglove
        self.context = foxglove.Context()
        self.channels, self.latest = {}, {}
        self._lock = threading.Lock()
        for topic, msg_class in topics:
            name = type_name(msg_class)
            schema = foxglove.Schema(name=name, encoding="ros2msg",
                                     data=full_definition(name).encode())
            self.channels[topic] = foxglove.Channel(topic, message_encoding="cdr", schema=schema,
                                                    context=self.context)
        view = self

        class Listener(foxglove.websocket.ServerListener):
            def on_subscribe(self, client, channel) -> None:
                view.send_latest(channel.topic)

        self.server = foxglove.start_server(name="angle_coverage_ros", host=host, port=port,
                                            context=self.context, server_listener=Listener())
        self.url = f"ws://{host}:{self.server.port}"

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
