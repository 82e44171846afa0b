"""Map loading: shipped maps load; maps that cannot work are refused naming the field."""

import copy

import pytest
import yaml
from helpers.floors import GOOD

from fc_sim_node.floor import MAPS_DIR, FloorError, build_floor, load_floor


def bad(**edits):
    doc = copy.deepcopy(GOOD)
    for path, value in edits.items():
        node = doc
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        node[keys[-1]] = value
    return doc


@pytest.mark.parametrize("name", ["MAP1", "MAP2", "MAP1_N1", "MAP2x4"])
def test_shipped_maps_load(name):
    floor = load_floor(name)
    assert floor.n_pods > 0 and floor.stations
    assert floor.default_robots <= floor.cells_without_pod()
    for st in floor.stations:
        assert 0 <= st.node < floor.n_nodes


def test_map2x4_is_four_times_map2():
    small, large = load_floor("MAP2"), load_floor("MAP2x4")
    assert (large.n_blocks, large.n_pods, large.default_robots) == \
        (4 * small.n_blocks, 4 * small.n_pods, 4 * small.default_robots)
    assert (large.size, large.pick_time_s) == (small.size, small.pick_time_s)
    assert len(large.stations) == 206  # one at each lane end of the perimeter


def test_map1_n1_has_one_cell_larger_blocks():
    assert load_floor("MAP1_N1").size == load_floor("MAP1").size + 1


def test_tiny_map_geometry():
    floor = build_floor(GOOD, "tiny.yaml")
    assert floor.n_blocks == 6 and floor.pods_per_block == 6
    assert floor.n_nodes == 4 * 3
    # every crossing reaches every other
    for n in range(floor.n_nodes):
        assert all(floor.hops(n, m) >= 0 for m in range(floor.n_nodes))


@pytest.mark.parametrize("doc, field", [
    (bad(blocks__colour="red"), "blocks.colour: unknown key"),
    (bad(extra=1), "extra: unknown key"),
    (bad(blocks__cols=5), "blocks.cols"),
    (bad(blocks__storage_density=1.2), "blocks.storage_density"),
    (bad(blocks__storage_density=1.0), "blocks.storage_density"),
    (bad(stations__list__1__position=[40, 0]), "stations.list[1].position: (40, 0) off the floor"),
    (bad(stations__list__0__position=[5, 5]), "stations.list[0].position"),
    (bad(robots=10_000), "robots:"),
    (bad(blocks__origin_cells=[0, 3]), "blocks.origin_cells"),
    (bad(floor__obstacles=[[2, 0, 1, 1], [4, 0, 1, 1], [3, 1, 1, 1]]), "stations.list[0].position: (3, 0) unreachable"),
    (bad(floor__obstacles=[[4, 4, 2, 2]]), "floor.obstacles[0]: overlaps"),
    (bad(stations__list__1__id="A"), "stations.list[1].id"),
])
def test_bad_maps_are_refused_naming_the_field(doc, field):
    with pytest.raises(FloorError) as err:
        build_floor(doc, "bad.yaml")
    assert str(err.value).startswith("bad.yaml: ")
    assert field in str(err.value)


def test_unknown_map_name_names_its_file_and_the_shipped_maps():
    with pytest.raises(FloorError) as err:
        load_floor("NO_SUCH_MAP")
    assert str(err.value) == (f"{MAPS_DIR.joinpath('NO_SUCH_MAP.yaml')}: no such map "
                              "(shipped maps: MAP1, MAP1_N1, MAP2, MAP2x4; or a .yaml path)")


def test_load_floor_reports_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(FloorError, match="no such map"):
        load_floor(str(tmp_path / "nope.yaml"))
    path = tmp_path / "x.yaml"
    path.write_text("floor: [1, 2\n")
    with pytest.raises(FloorError, match="not valid YAML"):
        load_floor(str(path))
    path.write_text(yaml.safe_dump(GOOD))
    assert load_floor(str(path)).name == "tiny"
