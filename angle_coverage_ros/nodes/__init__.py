"""rclpy adapters over the core: parameters -> core objects, messages <-> arrays."""
