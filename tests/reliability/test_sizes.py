"""Impossible sizes at the bubble scale and in parallel (docs/reliability.md): a creep run larger than the
memory available, a calibration or a sweep whose workers would not fit together, refused in one line
before any work (the lattice's case is ``test_faults.test_impossible_sizes_are_refused_before_work``).
The memory available is made small here (``core.resources.available_memory``)."""
import textwrap

import pytest

from mesofoam.calibrate.config import run_bytes
from mesofoam.cli import main
from mesofoam.core import resources

CALIBRATE = """
name = "cal"
seed = 2
[calibrate]
samples = 2
bubbles = 30
stress_fractions = [-0.25, 0.25]
until_bubbles = 10
figures = false
"""
SWEEP = """
name = "tiny-sweep"
seed = 7
[lattice]
n_events = 1500
sigma = 0.05
effects = ["coarsening_events", "stress_bias", "elastic_interactions"]
[lattice.material]
G = 1.0
c = 1.0
lambda_mean = 0.5
chi = 2.0
R = 1.0
sigma_y = 0.5
site_area = 4.0
[lattice.elastic_interactions]
fft_backend = "numpy"
[sweep]
seeds = 2
[sweep.grid]
"lattice.L" = [8, 16]
"""


def _line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("mesofoam: error: "), err
    return err[0]


def _memory(monkeypatch, nbytes):
    monkeypatch.setattr(resources, "available_memory", lambda: float(nbytes))


def test_a_creep_run_larger_than_memory_is_refused(tmp_path, capsys, monkeypatch):
    fe, out = tmp_path / "f.fe", tmp_path / "o.nc"
    assert main(["foam", "generate", "--bubbles", "30", "--seed", "3", "--out", str(fe)]) == 0
    _memory(monkeypatch, 0.9 * run_bytes(30))
    capsys.readouterr()
    assert main(["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "12", "--out", str(out)]) == 2
    assert "a creep run of 30 bubbles needs about" in _line(capsys) and not out.exists()


def test_a_calibration_whose_workers_would_not_fit_together_is_refused(tmp_path, capsys, monkeypatch):
    scene = tmp_path / "s.toml"
    scene.write_text(textwrap.dedent(CALIBRATE))
    _memory(monkeypatch, 1.5 * run_bytes(30))  # one run fits, two at once do not
    assert main(["calibrate", str(scene), "--out", str(tmp_path / "cal"), "--workers", "2", "--no-progress"]) == 2
    line = _line(capsys)
    assert "a calibration of 30-bubble foams needs about" in line and "(2 at once" in line
    assert not list(tmp_path.glob("cal/**/*.nc"))


def test_a_sweep_whose_workers_would_not_fit_together_is_refused(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    from mesofoam.lattice.memory import estimate_bytes
    from mesofoam.scene import load
    from mesofoam.sweep import tasks

    scene = tmp_path / "s.toml"
    scene.write_text(textwrap.dedent(SWEEP))
    sc = load(scene)
    biggest = max(estimate_bytes(sc.at(t.point).lattice.run, sc.at(t.point).lattice.effects) for t in tasks(sc))
    _memory(monkeypatch, 1.5 * biggest)
    assert main(["sweep", str(scene), "--out", str(tmp_path / "sw"), "--workers", "2", "--no-progress"]) == 2
    line = _line(capsys)
    assert "the sweep's largest task" in line and "(2 at once" in line
    assert not list(tmp_path.glob("sw/**/*.nc"))
