"""``mesofoam study accuracy``: a tiny lattice-only study writes the Dataset, table and plot, and the
exact knob (flush interval) comes out exact."""
import xarray as xr

from mesofoam.cli import main

TINY = """
[accuracy.lattice]
L = 16
n_events = 3000
sites_per_bubble = [1.0, 4.0]
kernel = ["fd"]
precision = ["float64"]
flush_every = [8, 128]
cutoff = [2, 0]
cutoff_L = 32
cutoff_flush_every = 256
events_per_step = [64, 0]
"""


def test_tiny_lattice_study(tmp_path):
    scene = tmp_path / "acc.toml"
    scene.write_text(TINY)
    assert main(["study", "accuracy", str(scene), "--scale", "lattice", "--out", str(tmp_path / "o")]) == 0
    ds = xr.open_dataset(tmp_path / "o" / "accuracy.nc")
    flush = ds.where(ds.knob == "flush_every", drop=True)
    assert float(flush.error.max()) < 1e-12 and float(flush.error_3.max()) == 0
    assert (tmp_path / "o" / "accuracy.png").stat().st_size > 1000
    assert "| flush_every | 8 |" in (tmp_path / "o" / "accuracy.md").read_text()
    assert set(ds.knob.values) == {"sites_per_bubble", "kernel", "precision", "flush_every", "cutoff",
                                   "events_per_step"}


def test_unknown_study_key_is_named(tmp_path, capsys):
    scene = tmp_path / "acc.toml"
    scene.write_text("[accuracy.lattice]\nflsh_every = [8]\n")
    assert main(["study", "accuracy", str(scene), "--out", str(tmp_path / "o")]) == 2
    assert "unknown key 'flsh_every'" in capsys.readouterr().err
