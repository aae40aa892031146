"""Runs that lose nothing: SIGKILL at several moments, resume from the checkpoint, same Dataset as an
uninterrupted run; Ctrl-C leaves a valid partial result; checkpoints of another run are refused."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr

from mesofoam.core.checkpoint import RunControl
from mesofoam.cli import main

LATTICE = """
[lattice]
L = 32
n_events = 120000
sigma = 0.05
seed = 4
series_points = 300
event_table_every = 50
effects = ["coarsening_events", "stress_bias", "elastic_interactions", "field_snapshots"]
[lattice.material]
G = 0.42
sigma_y = 0.2
c = 1.25
lambda_mean = 0.3
chi = 8.0
[lattice.elastic_interactions]
fft_backend = "numpy"
[lattice.field_snapshots]
every = 30000
"""
RUN_ATTRS = (  # noqa
    "wall_time_s", "resumed_from_events", "resumed_from_steps")


def _open(path):
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    for k in RUN_ATTRS:  # wall time and the resume note differ by construction
        ds.attrs.pop(k, None)
    return ds


def _cli(args):
    return [sys.executable, "-c", "import sys; from mesofoam.cli import main; sys.exit(main(sys.argv[1:]))",
            *args]


def _errors(err: str) -> list[str]:
    """The lines of stderr that are not progress reports (tqdm redraws lines with carriage returns)."""
    return [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip() and not ln.startswith("lattice:")]


def _run_until(args, ck, writes=None, delay=None, sig=signal.SIGKILL):
    """Start the CLI; send ``sig`` once the checkpoint file has been (re)written ``writes`` times, or
    after ``delay`` s. Returns (return code, stderr)."""
    p = subprocess.Popen(_cli(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen, ino, t0 = 0, None, time.monotonic()
    while p.poll() is None:
        try:
            st = os.stat(ck)
            if (st.st_ino, st.st_mtime_ns) != ino:
                ino, seen = (st.st_ino, st.st_mtime_ns), seen + 1
        except FileNotFoundError:
            pass
        if (writes is not None and seen >= writes) or (delay is not None and time.monotonic() - t0 > delay):
            p.send_signal(sig)
            break
        time.sleep(0.005)
    _, err = p.communicate(timeout=120)
    return p.returncode, err


@pytest.fixture(scope="module")
def lattice_ref(tmp_path_factory):
    d = tmp_path_factory.mktemp("lat")
    scene = d / "s.toml"
    scene.write_text(textwrap.dedent(LATTICE))
    assert main(["lattice", str(scene), "--out", str(d / "ref.nc")]) == 0
    return scene, _open(d / "ref.nc")


@pytest.mark.parametrize("writes, delay", [(1, None), (3, None), (None, 0.4 + 0.8 * np.random.default_rng(7).random())],
                         ids=["after-1st-checkpoint", "after-3rd-checkpoint", "random-delay"])
def test_lattice_killed_and_resumed_is_identical(lattice_ref, tmp_path, writes, delay):
    scene, ref = lattice_ref
    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = ["lattice", str(scene), "--out", str(out), "--checkpoint", str(ck), "--checkpoint-every", "12000"]
    rc, _ = _run_until(args, ck, writes=writes, delay=delay)
    if writes is not None:
        assert rc == -signal.SIGKILL and not out.exists()
    else:  # at a random moment: maybe even after the output was written
        assert rc in (0, -signal.SIGKILL)
    assert main(args) == 0
    xr.testing.assert_identical(ref, _open(out))


def test_lattice_ctrl_c_leaves_partial_result_and_resumes(lattice_ref, tmp_path):
    scene, ref = lattice_ref
    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = ["lattice", str(scene), "--out", str(out), "--checkpoint", str(ck), "--checkpoint-every", "12000"]
    rc, err = _run_until(args, ck, writes=2, sig=signal.SIGINT)
    assert rc == 130, err
    lines = _errors(err)
    assert len(lines) == 1 and "interrupted after" in lines[0] and "complete = 0" in lines[0], err
    assert "Traceback" not in err
    part = _open(out)
    assert part.attrs["complete"] == 0 and 0 < part.attrs["events_done"] < 120000
    assert int(part.events[-1]) == part.attrs["events_done"]
    n = part.sizes["sample"]
    np.testing.assert_array_equal(part.strain.values[:n - 1], ref.strain.values[:n - 1])
    assert main(args) == 0
    xr.testing.assert_identical(ref, _open(out))


def test_ctrl_c_without_checkpoint_writes_partial_result(lattice_ref, tmp_path):
    scene, _ = lattice_ref
    long = tmp_path / "long.toml"  # 100x longer: minutes, so the signal lands inside the run
    long.write_text(scene.read_text().replace("n_events = 120000", "n_events = 12000000"))
    out = tmp_path / "out.nc"
    p = subprocess.Popen(_cli(["lattice", str(long), "--out", str(out)]), stderr=subprocess.PIPE, text=True,
                         stdout=subprocess.DEVNULL)
    seen = ""
    while "lattice:" not in seen:  # the progress bar's first line: the run has started (no fixed sleep)
        ch = p.stderr.read(1)
        assert ch, f"the run ended before it reported progress: {seen!r}"
        seen += ch
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    err = seen + err
    assert p.returncode == 130 and "Traceback" not in err and len(_errors(err)) == 1, err
    assert _open(out).attrs["complete"] == 0


def engine_factory(effects, params, options, **run):
    from mesofoam.lattice.effects import build_effects
    from mesofoam.lattice.config import RunConfig
    from mesofoam.lattice.engine import Engine

    return Engine(RunConfig(**run), params, build_effects(effects, options))


def test_engine_wall_time_cadence_and_resume_in_process(tmp_path):
    """Checkpoints by wall time land at arbitrary block boundaries: resuming from any is exact."""
    kw = dict(L=16, n_events=6000, sigma=0.05, seed=3, series_points=50, event_table_every=7)
    eff = ["coarsening_events", "stress_bias", "elastic_interactions", "yielding"]
    params = dict(options={"elastic_interactions": {"fft_backend": "numpy"}})
    from mesofoam.lattice.params import LatticeParams
    p = LatticeParams(G=0.42, c=1.25, lambda_mean=0.3, chi=8.0, sigma_y=0.12)
    ref = engine_factory(eff, params=p, **params, **kw).run()
    ck = tmp_path / "e.ck"
    e = engine_factory(eff, params=p, **params, **kw)
    c = RunControl(ck, every_seconds=1e-9, kind="lattice", fingerprint=e.fingerprint())
    e.run(c)
    assert c.saved > 50 and ref.attrs["yield_events"] > 0
    # resume from the last checkpoint and from a mid-run one
    for cut in (None, 3000):
        if cut is not None:
            e = engine_factory(eff, params=p, **params, **kw)
            c = RunControl(ck, every=cut, kind="lattice", fingerprint=e.fingerprint())
            os.unlink(ck)
            c.stop_requested = False
            e.run(_StopAt(c, cut))
        e2 = engine_factory(eff, params=p, **params, **kw)
        c2 = RunControl(ck, every=10 ** 9, kind="lattice", fingerprint=e2.fingerprint())
        got = e2.run(c2)
        assert c2.resumed_from is not None
        for k in ("complete", "events_done"):
            got.attrs.pop(k)
        xr.testing.assert_identical(ref, got)


class _StopAt:
    """A control that stops once ``count`` events are done (after checkpointing)."""

    def __init__(self, control, count):
        self.c, self.count = control, count

    def load(self):
        return self.c.load()

    def step(self, count, state_fn):
        self.c.step(count, state_fn)
        return count >= self.count


def test_checkpoint_of_another_run_is_refused(lattice_ref, tmp_path, capsys):
    scene, _ = lattice_ref
    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = ["lattice", str(scene), "--out", str(out), "--checkpoint", str(ck), "--checkpoint-every", "50000"]
    assert main(args) == 0
    assert main(args[:-4] + ["--seed", "5"] + args[-4:]) == 2
    assert "belongs to another run" in capsys.readouterr().err
    ck.write_bytes(b"garbage")
    before = out.read_bytes()
    assert main(args) == 2
    assert "cannot read checkpoint" in capsys.readouterr().err and out.read_bytes() == before
    assert main(["lattice", str(scene), "--out", str(out), "--checkpoint-every", "5"]) == 2
    assert main(["lattice", str(scene), "--out", str(out), "--checkpoint", str(ck)]) == 2


# ----------------------------------------------------------------------------------- bubble scale
@pytest.fixture(scope="module")
def creep_ref(tmp_path_factory):
    d = tmp_path_factory.mktemp("creep")
    fe = d / "f.fe"
    assert main(["foam", "generate", "--bubbles", "30", "--seed", "3", "--out", str(fe)]) == 0
    assert main(["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "12",
                 "--out", str(d / "ref.nc")]) == 0
    return fe, _open(d / "ref.nc")


@pytest.mark.parametrize("writes", [2, 7])
def test_creep_killed_and_resumed_is_identical(creep_ref, tmp_path, writes):
    fe, ref = creep_ref
    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = ["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "12", "--out", str(out),
            "--checkpoint", str(ck), "--checkpoint-every", "4"]
    rc, _ = _run_until(args, ck, writes=writes)
    assert rc == -signal.SIGKILL and not out.exists()
    assert main(args) == 0
    got = _open(out)
    assert ref.sizes["t1"] > 10
    xr.testing.assert_identical(ref, got)


def test_creep_ctrl_c_partial_then_resume(creep_ref, tmp_path):
    fe, ref = creep_ref
    out, ck = tmp_path / "out.nc", tmp_path / "run.ck"
    args = ["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "12", "--out", str(out),
            "--checkpoint", str(ck), "--checkpoint-every", "4"]
    rc, err = _run_until(args, ck, writes=3, sig=signal.SIGINT)
    assert rc == 130 and "Traceback" not in err and "complete = 0" in err.strip().splitlines()[-1], err
    part = _open(out)
    assert part.attrs["complete"] == 0 and part.bubbles.values[-1] > 12
    assert main(args) == 0
    xr.testing.assert_identical(ref, _open(out))
