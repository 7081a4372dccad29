"""rclpy adapters over the core: parameters -> core objects, messages <-> arrays."""
import signal
import sys


def exit_cleanly_on_sigint_while_starting() -> None:
    """A node stopped while it still imports (a launcher ending the run just after starting
    it again) ends with 0 instead of a KeyboardInterrupt trace; run_node takes over later."""
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
