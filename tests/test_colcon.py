"""The way ROS developers build: a colcon workspace with this repository in
its ``src/`` builds every package (``colcon build``, and with
``--symlink-install``), and the install space alone provides them: the
packages import from it, the maps are under ``share/fc_sim_node/maps``, and
a node starts from its ``lib/<pkg>/`` launcher as ``ros2 run`` starts it.

The underlay is this test's interpreter (the ROS 2 wheels and the project's
dependencies); after ``source install/setup.bash`` every import is checked
to come from the workspace, not from the interpreter's own copy. Slow (the
interfaces' typesupport is generated and compiled, about a minute):
``.ci/run`` runs it after the default suite."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.ros]

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ["esc_tuner_node", "fc_esc_common", "fc_foxglove", "fc_sim_node", "msgs_schema", "planner_node"]


def _colcon() -> str:
    found = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    assert found, "colcon is a test dependency (colcon-common-extensions)"
    return found


def _workspace(tmp_path: Path) -> Path:
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    subprocess.run(["git", "clone", "-q", str(REPO), str(ws / "src" / "fc-esc")], check=True)
    return ws


def _env(ws: Path) -> dict[str, str]:
    """The environment after ``source install/setup.bash``, as a user has it."""
    out = subprocess.run(["bash", "-c", "source install/setup.bash >/dev/null 2>&1 && env -0"], cwd=ws,
                         env={**os.environ, "AMENT_PREFIX_PATH": sys.prefix}, capture_output=True, check=True)
    return dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)


@pytest.mark.parametrize("symlink", [False, True], ids=["install", "symlink-install"])
def test_colcon_builds_every_package_and_the_install_space_runs_a_node(tmp_path, symlink):
    ws = _workspace(tmp_path)
    listed = subprocess.run([_colcon(), "list", "--names-only"], cwd=ws, capture_output=True, text=True, check=True)
    assert sorted(listed.stdout.split()) == PACKAGES
    build = [_colcon(), "build", "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}"]
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix, "CMAKE_PREFIX_PATH": sys.prefix}
    done = subprocess.run(build + (["--symlink-install"] if symlink else []), cwd=ws, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    env = _env(ws)
    where = subprocess.run(
        [sys.executable, "-P", "-c", "import fc_sim_node.node, planner_node.node, esc_tuner_node.node, fc_digout, "
         "fc_foxglove.node, msgs_schema.msg as m; print(fc_sim_node.node.__file__, planner_node.node.__file__, "
         "esc_tuner_node.node.__file__, fc_digout.__file__, fc_foxglove.node.__file__, m.__file__)"],
        cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    for path in where.stdout.split():
        assert Path(path).resolve().is_relative_to(ws.resolve()), f"{path} is not from the workspace"
    assert sorted(p.name for p in (ws / "install/fc_sim_node/share/fc_sim_node/maps").glob("*.yaml")) == \
        ["MAP1.yaml", "MAP1_N1.yaml", "MAP2.yaml", "MAP2x4.yaml"]
    launcher = ws / "install/planner_node/lib/planner_node/planner_node"
    assert os.access(launcher, os.X_OK)
    node = subprocess.run([str(launcher), "--ros-args", "-p", "nosuch:=1"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    # it started, declared its parameters and refused the unknown one, as it does from the pip install
    assert node.returncode == 2 and "planner_node: unknown parameter nosuch" in node.stderr, node.stderr
