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


FLEET_WRITERS = ("digout", "lanes", "stations", "storage", "metrics")
_MUTATORS = {"append", "appendleft", "pop", "popleft", "remove", "extend", "insert", "clear", "update", "sort"}


def _fleet_writes(source: str) -> list[int]:
    """Lines where ``source`` changes the fleet's state other than by a method of ``Fleet``.

    The fleet is ``self._fleet``, a name ``fleet`` or a name bound to either
    (``f, fleet = self.floor, self._fleet`` too); an alias of one of its
    arrays is a name bound to an attribute of it. A write is an (augmented)
    assignment or ``del`` into an attribute of the fleet, into a subscript of
    one or of an alias, or an in-place list method called on one."""
    tree = ast.parse(source)
    fleet_names, aliases = {"fleet"}, set()

    def is_fleet(e: ast.expr) -> bool:
        return ((isinstance(e, ast.Attribute) and e.attr == "_fleet")
                or (isinstance(e, ast.Name) and e.id in fleet_names))

    def is_array(e: ast.expr) -> bool:
        if isinstance(e, ast.Subscript):   # fleet.idle_at[n] is a list of the fleet's too
            e = e.value
        return (isinstance(e, ast.Attribute) and is_fleet(e.value)) or (isinstance(e, ast.Name) and e.id in aliases)

    for _ in range(2):   # bindings, then bindings of bindings
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign):
                for target in node.targets:
                    pairs = (zip(target.elts, node.value.elts)
                             if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple)
                             else [(target, node.value)])
                    for t, v in pairs:
                        if isinstance(t, ast.Name):
                            if is_fleet(v):
                                fleet_names.add(t.id)
                            elif is_array(v):
                                aliases.add(t.id)
    lines = []
    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = [t for tt in node.targets for t in (tt.elts if isinstance(tt, ast.Tuple) else [tt])]
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif isinstance(node, ast.Delete):
            targets = node.targets
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr in _MUTATORS and is_array(node.func.value)):
            lines.append(node.lineno)
        for t in targets:
            if ((isinstance(t, ast.Subscript) and is_array(t.value))
                    or (isinstance(t, ast.Attribute) and is_fleet(t.value))):
                lines.append(t.lineno)
    return sorted(lines)


def test_the_fleet_write_check_finds_writes():
    src = """
class A:
    def m(self, r):
        self._fleet.pod[r] = 3
        f, fleet, kin = self.floor, self._fleet, self._kin
        fleet.wait_token[r] += 1
        fl = fleet
        fl.xy[r], x = (0.0, 0.0), 1
        moving = fl.moving
        moving[r] = True
        fleet.idle_count = 0
        fleet.idle_at[r].append(r)
        fleet.set_state(r, 0, 0.0)
        y = fleet.pod[r]
        other.pod[r] = 1
"""
    assert _fleet_writes(src) == [4, 6, 8, 10, 11, 12]


@pytest.mark.parametrize("module", FLEET_WRITERS)
def test_sub_models_change_the_fleet_only_through_its_methods(module):
    path = ROOT / "fc_sim_node" / f"{module}.py"
    lines = _fleet_writes(path.read_text())
    assert not lines, f"fc_sim_node/{module}.py writes the fleet's arrays directly at lines {lines}: use a Fleet method"
