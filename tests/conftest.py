"""Shared fixtures. Every test run gets its own DDS domain with loopback-only
discovery, so parallel runs on one machine never see each other."""

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# Processes the tests start run the installed package: no cwd or script
# directory on their sys.path (as with python -P).
os.environ["PYTHONSAFEPATH"] = "1"


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context of its own, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
