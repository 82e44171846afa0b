"""The experiments' runs are valid before any of them starts: every spec an
experiment hands to the runner resolves its tuned parameters (an initial
value outside its map's range fails each run of it only after the study has
started, as rho 4 on MAP2's [0.5, 3.9] once did in the optimum study)."""

import pytest

from fc_harness import experiments


class Stop(Exception):
    pass


@pytest.mark.parametrize("name", ["rq1", "rq2", "rq3", "gamma", "transfer", "rq4", "optimum"])
def test_every_run_an_experiment_asks_for_resolves_its_parameters(name, tmp_path, monkeypatch):
    asked = {}

    def run_all(specs, *args, **kwargs):
        asked.update(specs)
        raise Stop

    monkeypatch.setattr(experiments, "run_all", run_all)
    with pytest.raises(Stop):
        experiments.main([name, "--out", str(tmp_path), "--seeds", "1", "--hours", "6"])
    assert asked
    floors = {}
    for key, spec in asked.items():
        floor = floors.setdefault(spec.map, experiments.floor_of(spec.map))
        assert spec.resolved(floor).parameters(floor), key
