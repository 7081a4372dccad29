"""A graph on several hosts: which of the mission's nodes this launcher runs (--nodes), and how
the nodes of every host find each other: through a Fast DDS discovery server
(--discovery-server, the ROS_DISCOVERY_SERVER format; --serve-discovery starts it here)."""
from __future__ import annotations

import glob
import ipaddress
import os
import re
import shutil
import sys
import sysconfig
from pathlib import Path

NODE_PARTS = ("importance", "controllers", "simulator")
EXECUTABLE_PART = {"importance_node": "importance", "controller_node": "controllers",
                   "controller_group": "controllers", "simulator_node": "simulator"}
DISCOVERY_PORT = 11811
DISCOVERY_SERVER_NAME = "discovery_server"
_HOST_NAME = re.compile(r"[A-Za-z0-9]([A-Za-z0-9-]*[A-Za-z0-9])?"
                        r"(\.[A-Za-z0-9]([A-Za-z0-9-]*[A-Za-z0-9])?)*")


class HostsError(ValueError):
    """A bad --nodes or --discovery-server value; the message says what is allowed."""


def parse_node_parts(text: str) -> frozenset[str]:
    """'all' or a comma-separated list of importance, controllers, simulator."""
    words = [w.strip() for w in text.split(",")]
    if words == ["all"]:
        return frozenset(NODE_PARTS)
    bad = [w for w in words if w not in NODE_PARTS]
    if bad or not words:
        raise HostsError(f"{text!r}: must be 'all' or a comma-separated list of "
                         + ", ".join(NODE_PARTS))
    return frozenset(words)


def parse_discovery_servers(text: str) -> list[tuple[str, int]]:
    """ADDRESS[:PORT] of each discovery server, separated by ';' as in ROS_DISCOVERY_SERVER
    (the port defaults to 11811)."""
    servers = []
    for item in text.split(";"):
        item = item.strip()
        host, _, port = item.partition(":")
        if not _valid_host(host):
            raise HostsError(f"{item!r}: must be ADDRESS[:PORT] (an IPv4 address or a host "
                             "name), several separated by ';'")
        if port and not (port.isdigit() and 1 <= int(port) <= 65535):
            raise HostsError(f"{item!r}: the port must be an integer in 1..65535")
        servers.append((host, int(port) if port else DISCOVERY_PORT))
    return servers


def _valid_host(host: str) -> bool:
    """An IPv4 address (when it is all digits and dots) or a host name."""
    if re.fullmatch(r"[\d.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return False
        return True
    return bool(_HOST_NAME.fullmatch(host))


def discovery_variable(servers: list[tuple[str, int]]) -> str:
    """ROS_DISCOVERY_SERVER's value for these servers."""
    return ";".join(f"{h}:{p}" for h, p in servers)


def part_of(node_name: str) -> str | None:
    """The graph part of a node listed by rclpy (its name without namespace), None if it is
    not one of the mission's."""
    return EXECUTABLE_PART.get(node_name.rsplit("/", 1)[-1])


def bind_problem(address: str, port: int, udp: bool) -> str | None:
    """Why a server could not listen on address:port (not an address of this host, the port
    taken), found by binding a socket there for a moment; None when it could."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM if udp else socket.SOCK_STREAM) as s:
        if not udp:                     # as a server does: a closed connection's TIME_WAIT is free
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((address, port))
        except OSError as e:
            return e.strerror or str(e)
        except (OverflowError, TypeError, ValueError) as e:
            return str(e)
    return None


def discovery_server_command(address: str, port: int) -> tuple[list[str], dict[str, str]]:
    """(argv, extra environment) of Fast DDS's discovery server listening on address:port as
    server 0. The ROS wheels ship the binary beside the interpreter but with a run path that
    does not find their libraries, so the library folders are given."""
    found = sorted(glob.glob(str(Path(sys.prefix) / "bin" / "fast-discovery-server-*")))
    binary = found[-1] if found else shutil.which("fast-discovery-server")
    if binary is None:
        raise HostsError("no fast-discovery-server next to this Python nor on PATH (it comes "
                         "with Fast DDS: the ROS 2 wheels or a ROS 2 install)")
    libs = [str(Path(sys.prefix) / "lib"),
            str(Path(sysconfig.get_paths()["purelib"]) / "ros_fastrtps.libs")]
    old = os.environ.get("LD_LIBRARY_PATH")
    env = {"LD_LIBRARY_PATH": os.pathsep.join(libs + ([old] if old else []))}
    return [binary, "-i", "0", "-l", address, "-p", str(port)], env
