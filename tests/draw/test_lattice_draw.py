"""Lattice field maps: the maps show the stored snapshot, the marks are the window's events, a movie has
one frame per snapshot, and `mesofoam lattice SCENE --out` still runs a scene."""
import numpy as np
from PIL import Image

from mesofoam.cli import main
from mesofoam.core.drawing import new_figure
from mesofoam.core.io import read_dataset
from mesofoam.lattice.draw import MAX_EVENTS, FieldPicture, window_events


def test_maps_are_the_stored_field_and_marks_the_windows_events(lattice_run):
    ds = read_dataset(lattice_run)
    n = ds.sizes["snapshot"]
    fig = new_figure(8, 4)
    pic = FieldPicture(fig, ds, list(range(n)), max_events=10_000)
    for k in range(n):
        pic.show(k)
        np.testing.assert_array_equal(pic.images[0].get_array(), ds.field_s2.values[k])
        np.testing.assert_array_equal(pic.images[1].get_array(), ds.field_s1.values[k])
        t = ds.event_time.values
        lo = ds.snapshot_time.values[k - 1] if k else -np.inf
        inside = np.flatnonzero((t > lo) & (t <= ds.snapshot_time.values[k]))
        assert len(inside) == 1500  # every = 1500 events, all recorded
        segs = pic.marks[0].get_segments()
        centres = np.array([s.mean(axis=0) for s in segs])
        np.testing.assert_allclose(centres, np.stack([ds.event_x.values[inside], ds.event_y.values[inside]], 1))
        ang = np.array([np.arctan2(*(s[1] - s[0])[::-1]) for s in segs])
        np.testing.assert_allclose(np.cos(2 * ang), np.cos(2 * ds.alpha.values[inside]), atol=1e-9)
    rows, total = window_events(ds, n - 1, MAX_EVENTS)
    assert total == 1500 and len(rows) == MAX_EVENTS and rows[-1] == inside[-1]
    # s2 lives at the corners (x + 1/2, y + 1/2), s1 at the site centres
    assert pic.images[0].get_extent()[0] == 0.0 and pic.images[1].get_extent()[0] == -0.5


def test_cli_draws_a_map_and_a_movie_of_k_snapshots(lattice_run, tmp_path, capsys):
    assert main(["lattice", "draw", str(lattice_run), "--out", str(tmp_path / "field.png")]) == 0
    assert (tmp_path / "field.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["lattice", "draw", str(lattice_run), "--animate", "--out", str(tmp_path / "field.gif"),
                 "--dpi", "30"]) == 0
    with Image.open(tmp_path / "field.gif") as im:
        assert im.n_frames == read_dataset(lattice_run).sizes["snapshot"] == 4
    assert "4 frames with Pillow" in capsys.readouterr().out


def test_lattice_scene_runs_are_unchanged():
    """`mesofoam lattice SCENE --out X` still runs a scene (tests/lattice/test_cli.py runs it); only a
    first word `draw` is the drawing action."""
    from mesofoam.cli import build_parser
    from mesofoam.commands import lattice

    args = build_parser().parse_args(["lattice", "scene.toml", "--out", "x.nc", "--seed", "2"])
    assert (args.func, args.scene, args.out, args.seed) == (lattice.run, "scene.toml", "x.nc", 2)
    args = build_parser().parse_args(["lattice", "draw", "x.nc", "--out", "f.png", "--snapshot", "1"])
    assert (args.func, args.file, args.out, args.snapshot) == (lattice.draw, "x.nc", "f.png", 1)
