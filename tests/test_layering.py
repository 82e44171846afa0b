"""The import graph, as a newcomer reads it: no circle between modules,
type-only and function-level imports counted, and none between packages."""

import ast
import graphlib
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("fc_native", "fc_tunables", "fc_digout", "fc_ros", "fc_sim_node", "planner_node", "esc_tuner_node",
            "fc_bag", "fc_harness", "fc_foxglove")


def _imports(path: pathlib.Path, module: str) -> set[str]:
    """Every project module ``path`` imports, anywhere in it (TYPE_CHECKING blocks and functions too)."""
    package = module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            base = node.module if node.level == 0 else f"{package}.{node.module}"
            names = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        found.update(n for n in names if n.split(".")[0] in PACKAGES)
    return found


def _module_graph() -> dict[str, set[str]]:
    modules = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            modules[name] = path
    return {m: {i for i in _imports(p, m) if i in modules and i != m} for m, p in modules.items()}


def test_no_circle_between_modules():
    graph = _module_graph()
    try:
        list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as err:
        pytest.fail(f"import circle: {' -> '.join(err.args[1])}")


def test_no_circle_between_packages():
    graph: dict[str, set[str]] = {p: set() for p in PACKAGES}
    for module, deps in _module_graph().items():
        graph[module.split(".")[0]].update(d.split(".")[0] for d in deps if d.split(".")[0] != module.split(".")[0])
    try:
        list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as err:
        pytest.fail(f"package circle: {' -> '.join(err.args[1])}")


def test_the_simulators_sub_models_name_their_peers_not_import_them():
    graph = _module_graph()
    sub_models = {f"fc_sim_node.{m}" for m in ("digout", "lanes", "stations", "storage")}
    for m in sub_models:
        assert not graph[m] & sub_models, f"{m} imports {sorted(graph[m] & sub_models)}: use a Protocol"


def test_the_simulator_nodes_run_is_plain_python():
    """fc_sim_node.runner and everything it imports (the hold, pacing, start and
    summary, the model) imports neither rclpy nor a ROS message package."""
    graph = _module_graph()
    seen, todo = set(), ["fc_sim_node.runner"]
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(graph[module])
    assert {"fc_sim_node.sync", "fc_sim_node.pacing", "fc_sim_node.lifecycle"} <= seen
    for module in sorted(seen):
        path = ROOT.joinpath(*module.split(".")).with_suffix(".py")
        path = path if path.exists() else path.with_suffix("") / "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            ros = [n for n in names if n.split(".")[0] == "rclpy" or n.split(".")[0].endswith("_msgs")]
            assert not ros, f"{module} imports {ros}"
