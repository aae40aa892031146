"""Movies: a run of K frames gives a movie of K frames (GIF through Pillow; mp4 where ffmpeg is
installed), the T1s' new films are the ones highlighted, and `foam animate` says which writer it used."""
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from mesofoam.calibrate.animate import _new_films, animate_creep
from mesofoam.calibrate.foam.draw import outlines
from mesofoam.calibrate.foam.state import foam_from_dataset, n_frames, select_frames
from mesofoam.cli import main
from mesofoam.core.io import read_dataset


def assert_same_foam(a, b):
    for name in ("pos", "edges", "shift", "ptr", "loops", "pressure", "bubble_id"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def gif_frames(path) -> int:
    with Image.open(path) as im:
        return im.n_frames


def test_a_movie_of_k_frames_has_k_frames(creep_frames, tmp_path, capsys):
    path, _, rec = creep_frames
    assert main(["foam", "animate", str(path), "--out", str(tmp_path / "run.gif"), "--dpi", "40"]) == 0
    assert gif_frames(tmp_path / "run.gif") == len(rec) == n_frames(read_dataset(path))
    assert f"{len(rec)} frames with Pillow" in capsys.readouterr().out
    # a movie of part of the run: K frames in, K frames out
    ds = read_dataset(path)
    part = select_frames(ds, 2, 5)
    for k in range(3):
        assert_same_foam(foam_from_dataset(part, k), foam_from_dataset(ds, k + 2))
    written, writer, n = animate_creep(part, tmp_path / "part.gif", dpi=30)
    assert (writer, n, gif_frames(written)) == ("pillow", 3, 3)


@pytest.mark.skipif(shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None, reason="no ffmpeg")
def test_mp4_through_ffmpeg_has_k_frames(creep_frames, tmp_path):
    path, _, rec = creep_frames
    written, writer, n = animate_creep(path, tmp_path / "run.mp4", dpi=40)
    count = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=nb_read_frames", "-of", "csv=p=0", str(written)],
                           capture_output=True, text=True, check=True).stdout
    assert (written.suffix, writer, int(count)) == (".mp4", "ffmpeg", len(rec))


def test_mp4_without_ffmpeg_is_a_gif_and_says_so(creep_frames, tmp_path, monkeypatch, capsys):
    from matplotlib import animation

    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    assert main(["foam", "animate", str(creep_frames[0]), "--out", str(tmp_path / "run.mp4"), "--dpi", "30"]) == 0
    assert "ffmpeg is not installed" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]
    assert gif_frames(tmp_path / "run.gif") == len(creep_frames[2])


def test_highlighted_films_are_the_t1s_new_films(creep_frames):
    """In each frame, every T1 since the previous frame is either drawn as an arc of bubble gain_a whose
    ends are the two vertices gain_a shares with gain_b, or (its film gone since) marked at its place."""
    path, run, _ = creep_frames
    ds = read_dataset(path)
    t1_at = np.concatenate([[0], ds.frame_t1.values])
    drawn = 0
    for k in range(n_frames(ds)):
        foam = foam_from_dataset(ds, k)
        out = outlines(foam)
        rows = np.arange(t1_at[k], t1_at[k + 1])
        arcs, gone = _new_films(foam, out, ds, rows)
        assert len(arcs) + len(gone) == len(rows)
        index = {int(b): i for i, b in enumerate(foam.bubble_id)}
        eb = foam.edge_bubbles()
        for r, arc in arcs.items():
            a, b = (index[int(x)] for x in ds.t1_bubble_id.values[r, 2:])
            shared = np.flatnonzero(((eb[:, 0] == a) & (eb[:, 1] == b)) | ((eb[:, 0] == b) & (eb[:, 1] == a)))
            assert len(shared) >= 1
            poly = out.bubble(a)  # the arc is a piece of gain_a's drawn outline
            for end in (arc[0], arc[-1]):
                assert np.hypot(*(poly - end).T).min() < 1e-12
            drawn += 1
    assert drawn > 0 and ds.sizes["t1"] > 0
