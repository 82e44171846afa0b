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


@pytest.fixture(scope="module")
def local_ray():
    """The runner's own local start of Ray (2 CPUs), shut down after the module."""
    ray = pytest.importorskip("ray")
    from fc_harness import runner

    assert not ray.is_initialized()
    os.environ.pop("RAY_ADDRESS", None)
    assert runner.connect(2) == 2
    yield
    ray.shutdown()


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the code under test closes, kept open for the test to read
    what was drawn (series, labels) rather than the size of a file."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    yield figures
    for fig in figures:
        fig.clf()


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context of its own, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def start_tuner():
    """Start ``esc_tuner_node`` processes (test_esc_node's command line); each is
    stopped after the test, killed if it does not stop."""
    import subprocess

    from helpers.tuner_node import tuner_process

    started = []

    def start(state_file, extra=()):
        started.append(tuner_process(state_file, extra))
        return started[-1]

    yield start
    for proc in started:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:  # stuck in a loop that never looks at signals
            proc.kill()
            proc.wait()


def pytest_pyfunc_call(pyfuncitem):
    """A test marked ``source`` patches a core's internals (a module's
    functions, an object's methods), which the compiled cores do not let it
    do: in a process running them, the test runs again in one loading their
    Python source (FC_ESC_PURE=1, fc_native) and passes or fails with it."""
    if pyfuncitem.get_closest_marker("source") is None:
        return None
    import subprocess
    import sys

    import fc_native

    if fc_native.pure_requested() or not (fc_native.built_compiled() or "compiled" in fc_native.BUILDS.values()):
        return None
    done = subprocess.run(  # addopts cleared: the test runs whatever its other marks
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", pyfuncitem.nodeid],
        cwd=pyfuncitem.config.rootpath, env=dict(os.environ, **{fc_native.PURE_ENV: "1"}),
        capture_output=True, text=True, timeout=900)
    last = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
    if done.returncode == 0 and " passed" in last:
        return True
    if done.returncode == 0 and " skipped" in last:
        pytest.skip(f"skipped on the cores' source: {last}")
    pytest.fail(f"on the cores' source ({fc_native.PURE_ENV}=1):\n{done.stdout[-6000:]}{done.stderr[-2000:]}",
                pytrace=False)
