"""Every scene in runs/ loads and validates (all of its tables), and names the stages it runs."""
from pathlib import Path

import pytest

from mesofoam.scene import load

RUNS = sorted((Path(__file__).resolve().parents[2] / "runs").glob("*.toml"))


def test_there_are_scenes():
    names = {p.name for p in RUNS}
    assert {"default.toml", "scaling.toml"} <= names


@pytest.mark.parametrize("path", RUNS, ids=[p.stem for p in RUNS])
def test_scene_validates(path):
    scene = load(path)
    assert (scene.stages or scene.accuracy is not None or scene.multiscale is not None
            or scene.paper is not None), path
    if scene.lattice is not None:
        assert scene.lattice.run.n_events > 0
    if scene.sweep is not None:
        from mesofoam.sweep import tasks

        ts = tasks(scene)
        assert len(ts) == len({t.key for t in ts}) == len({t.seed for t in ts})


def test_default_scene_is_the_whole_pipeline():
    scene = load(Path(__file__).resolve().parents[2] / "runs" / "default.toml")
    assert scene.stages == ["calibrate", "lattice", "analysis"]
    assert scene.calibrate.effects == ("coarsening", "imposed_stress", "t1_records")
    assert scene.calibrate.seed == scene.lattice.run.seed == scene.seed == 1


def test_the_1600_bubble_scene_reuses_the_multiscale_calibration():
    from mesofoam.study.multiscale import calibration_config

    runs = Path(__file__).resolve().parents[2] / "runs"
    keys = {calibration_config(load(runs / f).multiscale).key()
            for f in ("multiscale.toml", "multiscale-1600.toml", "multiscale-1600-more.toml",
                      "multiscale-1600-spread.toml", "multiscale-1600-spread-32.toml", "multiscale-400-spread.toml",
                      "multiscale-spread.toml")}
    assert len(keys) == 1
