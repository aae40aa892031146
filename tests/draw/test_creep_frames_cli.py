"""`foam creep --frames-every DT`: frames in the written Dataset, the run itself unchanged by recording,
and a run stopped and resumed from its checkpoint has the frames of the uninterrupted run."""
import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.foam.state import n_frames
from mesofoam.cli import main
from mesofoam.commands import foam as foam_commands
from mesofoam.core.io import read_dataset


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("creepcli")
    fe = d / "f.fe"
    assert main(["foam", "generate", "--bubbles", "30", "--seed", "3", "--out", str(fe)]) == 0
    base = ["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "15"]
    assert main(base + ["--out", str(d / "plain.nc")]) == 0
    assert main(base + ["--frames-every", "0.2", "--out", str(d / "frames.nc")]) == 0
    return d, base, read_dataset(d / "plain.nc"), read_dataset(d / "frames.nc")


def test_frames_are_stored_and_change_nothing_else(runs):
    _, _, plain, framed = runs
    assert n_frames(framed) >= 3 and framed.attrs["frames_every"] == 0.2
    assert int(framed.frame_bubbles[-1]) == 15 == int(plain.bubbles[-1])
    xr.testing.assert_equal(framed[list(plain.data_vars)], plain)  # the run's own variables, equal


def test_stopped_and_resumed_run_has_the_same_frames(runs, tmp_path, monkeypatch):
    _, base, _, framed = runs
    make = foam_commands.make_control

    def stopping_control(*args, **kwargs):  # asks to stop (as Ctrl-C does) after 25 steps and events
        control = make(*args, **kwargs)
        step = control.step

        def step_and_stop(count, state_fn):
            control.stop_requested = control.stop_requested or count >= 25
            return step(count, state_fn)

        control.step = step_and_stop
        return control

    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = base + ["--frames-every", "0.2", "--out", str(out), "--checkpoint", str(ck), "--checkpoint-every", "5"]
    monkeypatch.setattr(foam_commands, "make_control", stopping_control)
    assert main(args) == 130
    part = read_dataset(out)
    assert part.attrs["complete"] == 0 and 0 < n_frames(part) < n_frames(framed)
    monkeypatch.setattr(foam_commands, "make_control", make)
    # resuming with another cadence is refused (one line), with the same one it completes
    assert main(args[:-6] + ["--frames-every", "0.5"] + args[-6:]) == 2
    assert main(args) == 0
    done = read_dataset(out)
    for v in framed.data_vars:
        assert np.array_equal(done[v].values, framed[v].values), v
    assert done.attrs["resumed_from_steps"] > 0
