"""The ``frames`` bubble-scale effect in the calibration ensemble: ``[calibrate.frames] every`` sets the
cadence, each run file holds its frames at the times the rule says (the first after the first step or
event, then the first at or after each multiple of ``every``, the final state last), the effect only
observes (the run is the same without it), its options enter the calibration key, and ``foam animate``
reads the ensemble's run files."""
import math

import numpy as np
import pytest

pytest.importorskip("mesofoam.calibrate.ensemble")

from mesofoam import scene  # noqa: E402
from mesofoam.calibrate.ensemble import CreepTask, run_ensemble  # noqa: E402
from mesofoam.calibrate.foam.state import foam_from_dataset, n_frames  # noqa: E402
from mesofoam.cli import main  # noqa: E402
from mesofoam.core.io import read_dataset  # noqa: E402
from mesofoam.core.parallel import SerialClient  # noqa: E402

EVERY = 0.05
TABLE = {"samples": 2, "bubbles": 24, "until_bubbles": 18, "stress_fractions": [0.0, 0.3],
         "effects": ["coarsening", "imposed_stress", "t1_records", "frames"], "frames": {"every": EVERY}}


def fake_shear(spec):
    return {"G": 0.4, "sigma_y": 0.1, "sigma_y_err": 0.01}


def _cfg(table):
    return scene.parse({"calibrate": table}).calibrate


@pytest.fixture(scope="module")
def ensemble(tmp_path_factory):
    runs = tmp_path_factory.mktemp("ensemble") / "runs"
    cfg = _cfg(TABLE)
    pooled, _ = run_ensemble(cfg, client=SerialClient(), shear_fn=fake_shear, runs_dir=runs,
                             creep_fn=CreepTask(cfg.effects, cfg.options), progress=lambda m: None)
    files = sorted(runs.glob("sample*_stress*.nc"))
    assert len(files) == 4
    return cfg, pooled, files


def expected_steps(time, every):
    """Series indices the rule picks: the first point after the start, then the first point at or after
    each multiple of every that the run passes, and the last point."""
    want = {1, len(time) - 1}
    for m in range(1, int(math.floor(time[-1] / every)) + 1):
        want.add(int(np.argmax(time >= m * every - 1e-12)))
    return sorted(want)


def test_the_ensemble_runs_hold_their_frames_at_the_rule_s_times(ensemble):
    cfg, pooled, files = ensemble
    assert dict(cfg.options)["frames"].every == EVERY
    for f in files:
        ds = read_dataset(f)
        time = ds.time.values
        assert ds.attrs["frames_every"] == EVERY and ds.attrs["effects"].endswith("frames")
        assert time[-1] > 3 * EVERY  # a few multiples of every are passed
        steps = ds.frame_step.values
        assert steps.tolist() == expected_steps(time, EVERY), f.name
        np.testing.assert_array_equal(ds.frame_time.values, time[steps])
        np.testing.assert_array_equal(ds.frame_strain.values, ds.strain.values[steps])
        assert int(ds.frame_bubbles[-1]) == int(ds.bubbles[-1]) == foam_from_dataset(ds, -1).n_bubbles <= 18
        assert ds.frame_t1.values[-1] == ds.sizes["t1"] and ds.frame_t2.values[-1] == ds.sizes["t2"]
    assert pooled.sizes["run"] == 4 and "frame" not in pooled.dims  # the calibration pools the T1s only


def test_a_run_with_frames_is_the_run_without(ensemble):
    cfg, _, files = ensemble
    ds = read_dataset(files[-1])
    spec = _spec_of(ds)
    plain = CreepTask()(spec)
    np.testing.assert_array_equal(ds.strain.values, plain.strain.values)
    np.testing.assert_array_equal(ds.time.values, plain.time.values)
    for v in plain.data_vars:
        if plain[v].dims[:1] in (("t1",), ("t2",)):
            np.testing.assert_array_equal(ds[v].values, plain[v].values, err_msg=v)
    assert ds.sizes["t1"] == plain.sizes["t1"] > 0


def _spec_of(ds):
    from mesofoam.calibrate.gallery import _spec

    return _spec(ds.attrs["task_spec"])


def test_foam_animate_reads_an_ensemble_run(ensemble, tmp_path, capsys):
    _, _, files = ensemble
    out = tmp_path / "run.gif"
    assert main(["foam", "animate", str(files[-1]), "--out", str(out), "--dpi", "30"]) == 0
    k = n_frames(read_dataset(files[-1]))
    assert f"{k} frames with Pillow" in capsys.readouterr().out and out.stat().st_size > 0


def test_the_options_enter_the_calibration_key():
    base = {k: v for k, v in TABLE.items() if k != "frames"}
    key = _cfg(base).key()
    assert _cfg({**base, "frames": {"every": 0.1}}).key() == key  # the default, written out
    assert _cfg({**base, "frames": {"every": EVERY}}).key() != key
    assert _cfg({**base, "frames": {"every": math.inf}}).key() not in (key, _cfg(TABLE).key())
    plain = {k: v for k, v in base.items() if k != "effects"}
    assert _cfg(plain).key() != key  # naming frames changes the runs, so the key
    assert _cfg({**plain, "imposed_stress": {"increments": 8}}).key() == _cfg(plain).key()
    assert _cfg({**plain, "imposed_stress": {"increments": 4}}).key() != _cfg(plain).key()


@pytest.mark.parametrize("frames, match", [
    ({"every": -1}, "[calibrate.frames] every = -1 is not allowed; expected a number > 0 (or inf)"),
    ({"every": 0}, "[calibrate.frames] every = 0 is not allowed"),
    ({"evry": 0.1}, "[calibrate.frames] unknown key 'evry'; allowed: every"),
    (0.1, "[calibrate] frames must be a table [calibrate.frames] of its options"),
])
def test_bad_frames_options_are_one_line(frames, match):
    with pytest.raises(scene.SceneError) as err:
        _cfg({**TABLE, "frames": frames})
    assert match in str(err.value) and "\n" not in str(err.value)


def test_options_of_an_effect_not_named_are_refused():
    table = {k: v for k, v in TABLE.items() if k != "effects"}
    with pytest.raises(scene.SceneError, match=r"\[calibrate.frames\] configures an effect that is not in "
                                               r"effects \(coarsening, imposed_stress, t1_records\)"):
        _cfg(table)


def test_the_calibration_foam_picture_uses_the_run_s_own_frames(ensemble, tmp_path, monkeypatch):
    from mesofoam.calibrate import gallery

    _, _, files = ensemble
    monkeypatch.setattr(gallery, "creep", lambda *a, **k: pytest.fail("a run with frames was made again"))
    path = gallery.calibration_foam_picture(files[0].parent, tmp_path / "foam.png", dpi=40)
    assert path is not None and path.stat().st_size > 0


def test_a_run_without_frames_is_made_again_with_them(ensemble):
    from mesofoam.calibrate import gallery

    cfg, _, files = ensemble
    ds = read_dataset(files[0])
    plain = CreepTask()(_spec_of(ds))
    plain.attrs["task_spec"] = ds.attrs["task_spec"]
    stored, again = gallery.rerun(_write(plain, files[0].parent.parent / "plain.nc"))
    assert n_frames(again) == 2 and again.frame_step.values.tolist() == [1, again.sizes["step"] - 1]
    np.testing.assert_array_equal(again.strain.values, stored.strain.values)


def _write(ds, path):
    from mesofoam.core.io import write_dataset

    return write_dataset(ds, path)
