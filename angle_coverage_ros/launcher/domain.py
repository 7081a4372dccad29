"""Which ROS domain a run takes: two missions on one domain would read each other's poses and
psi and both end "successfully" with wrong numbers, so the launcher looks first."""
from __future__ import annotations

import random
import time

GRAPH_NODES = ("importance_node", "simulator_node", "controller_node")
DISCOVERY_WAIT = 2.0     # wall seconds of listening for a graph already on the domain (1 s
                         # missed a running simulator one time in two on a busy machine)


def mission_nodes_on(domain: int, wait: float = DISCOVERY_WAIT,
                     discovery: str | None = None) -> list[str]:
    """The nodes of a mission graph (by this package's node names) already on `domain`,
    heard with the launcher's own discovery settings (discovery: through these servers)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from angle_coverage_ros.launcher.supervisor import adopt_environment, run_environment
    adopt_environment(run_environment(domain, discovery))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("domain_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + wait
        found: list[str] = []
        while time.monotonic() < deadline and not found:
            ex.spin_once(timeout_sec=0.05)
            found = sorted(f"{ns.rstrip('/')}/{name}" for name, ns in
                           node.get_node_names_and_namespaces() if name in GRAPH_NODES)
        ex.shutdown()
        node.destroy_node()
        return found
    finally:
        rclpy.shutdown(context=ctx)


def free_domain(tries: int = 10, rng: random.Random | None = None,
                discovery: str | None = None) -> int | None:
    """A random domain in 100-199 with no mission graph on it (None if `tries` all had one)."""
    rng = rng or random.Random()
    for _ in range(tries):
        domain = rng.randint(100, 199)
        if not mission_nodes_on(domain, discovery=discovery):
            return domain
    return None
