"""Shared fixtures. ROS traffic of the tests stays inside this process (see ros-environment.md)."""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import pytest

# Nodes in one process still talk; other processes on the machine are never discovered.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"


@pytest.fixture
def ros_context() -> Iterator[object]:
    """A fresh rclpy context on a random domain id, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=random.randint(1, 101))
    try:
        yield context
    finally:
        context.try_shutdown()
