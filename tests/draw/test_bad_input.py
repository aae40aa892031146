"""Bad input to the drawing commands: one line on stderr, exit status 2, nothing written; and the CLI
starts without importing matplotlib."""
import subprocess
import sys

import pytest

from mesofoam.calibrate.foam.dataset import foam_dataset
from mesofoam.calibrate.foam.state import RAGGED, select_frames
from mesofoam.cli import main
from mesofoam.core.io import read_dataset, write_dataset



@pytest.fixture(scope="module")
def inputs(tmp_path_factory, creep_frames, sheared_foam, lattice_run):
    d = tmp_path_factory.mktemp("inputs")
    (d / "notes.txt").write_text("these are notes, not a foam\n")
    (d / "noise.bin").write_bytes(bytes(range(256)) * 4)
    write_dataset(foam_dataset(sheared_foam), d / "relaxed.nc")
    ds = read_dataset(creep_frames[0])
    write_dataset(ds.drop_dims(["frame", *RAGGED]), d / "noframes.nc")  # the run without its frames
    # netCDF stores empty dimensions only as unlimited ones
    select_frames(ds, 0, 0).to_netcdf(d / "empty.nc", unlimited_dims=["frame", *RAGGED])
    return {"dir": d, "creep": str(creep_frames[0]), "lattice": str(lattice_run),
            **{p.stem: str(p) for p in d.iterdir()}}


CASES = [
    (["foam", "draw", "{notes}", "--out", "{out}/a.png"], "notes.txt"),
    (["foam", "draw", "{noise}", "--out", "{out}/a.png"], "noise.bin"),
    (["foam", "draw", "{lattice}", "--out", "{out}/a.png"], "no foam state"),
    (["foam", "draw", "{out}/missing.fe", "--out", "{out}/a.png"], "no such foam file"),
    (["foam", "draw", "{relaxed}", "--color", "temperature", "--out", "{out}/a.png"],
     "unknown colour key 'temperature'; allowed: sides, pressure, area"),
    (["foam", "draw", "{relaxed}", "--out", "{out}/a.jpg"], "allowed: .png, .svg, .pdf"),
    (["foam", "draw", "{relaxed}", "--tile", "0", "--out", "{out}/a.png"], "--tile must be"),
    (["foam", "draw", "{creep}", "--frame", "999", "--out", "{out}/a.png"], "out of range"),
    (["foam", "draw", "{empty}", "--out", "{out}/a.png"], "the trajectory is empty (0 frames)"),
    (["foam", "animate", "{noframes}", "--out", "{out}/a.gif"], "holds no foam frames"),
    (["foam", "animate", "{empty}", "--out", "{out}/a.gif"], "empty trajectory"),
    (["foam", "animate", "{relaxed}", "--out", "{out}/a.gif"], "holds no foam frames"),
    (["foam", "animate", "{creep}", "--color", "temperature", "--out", "{out}/a.gif"], "unknown colour key"),
    (["foam", "animate", "{creep}", "--out", "{out}/a.avi"], "allowed: .mp4, .gif"),
    (["foam", "animate", "{notes}", "--out", "{out}/a.gif"], "cannot read"),
    (["lattice", "draw", "{relaxed}", "--out", "{out}/a.png"], "no stress-field snapshots"),
    (["lattice", "draw", "{lattice}", "--snapshot", "9", "--out", "{out}/a.png"], "out of range"),
    (["lattice", "draw", "{lattice}", "--animate", "--out", "{out}/a.png"], "allowed: .mp4, .gif"),
    (["foam", "creep", "{out}/f.fe", "--stress", "0.01", "--until-bubbles", "15", "--frames-every", "0",
      "--out", "{out}/a.nc"], "--frames-every must be"),
]


@pytest.mark.parametrize("args,message", CASES, ids=[f"{c[0][0]}-{c[0][1]}-{i}" for i, c in enumerate(CASES)])
def test_bad_input_one_line_exit_2_nothing_written(inputs, tmp_path, capsys, args, message):
    (tmp_path / "f.fe").write_text(open(inputs["dir"] / "notes.txt").read())
    if "creep" in args:
        main(["foam", "generate", "--bubbles", "20", "--out", str(tmp_path / "f.fe")])
    before = set(tmp_path.iterdir())
    capsys.readouterr()
    code = main([a.format(out=tmp_path, **inputs) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert set(tmp_path.iterdir()) == before  # nothing written, no temporary file left


def test_the_cli_starts_without_matplotlib_and_bad_input_exits_2(inputs, tmp_path):
    code = "import sys; from mesofoam.cli import build_parser; build_parser(); print('matplotlib' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == "False", r.stderr
    r = subprocess.run([sys.executable, "-m", "mesofoam", "foam", "draw", inputs["notes"], "--out",
                        str(tmp_path / "a.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())
