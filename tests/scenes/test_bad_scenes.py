"""Bad scenes: each fails before any work with one line that names the key (exit status 2), and
nothing in the output folder is created or overwritten."""
import pytest

from mesofoam.cli import main

from .conftest import LATTICE

CAL = """
[calibrate]
samples = 2
bubbles = 30
stress_fractions = [0.0, 0.2]
until_bubbles = 20
"""

BAD = {
    "unknown top key": ('nmae = "x"\n' + LATTICE, "unknown key 'nmae'; allowed: name, output, seed"),
    "seed of wrong type": ('seed = "one"\n' + LATTICE, "seed = 'one' is not allowed; expected a whole number >= 0"),
    "bad name": ('name = "a b"\n' + LATTICE, "name = 'a b' is not allowed"),
    "table given as value": ("lattice = 3\n", "lattice must be a table"),
    "nothing to run": ('name = "x"\n', "nothing to run"),
    "not TOML": ("[lattice\nL = 3\n", "not valid TOML"),
    "creep above the yield stress": (LATTICE.replace("sigma = 0.05", "sigma = 0.6"),
                                     "lattice.sigma = 0.6 is not allowed; creep needs |sigma| < sigma_y = 0.5"),
    "sweep point above the yield stress": (LATTICE + '[sweep]\n[sweep.grid]\n"lattice.sigma" = [0.1, 0.5]\n',
                                           "lattice.sigma = 0.5 is not allowed"),
    "lattice L out of range": (LATTICE.replace("L = 16", "L = 2"), "[lattice] L = 2 is not allowed; expected a whole number >= 4"),
    "lattice n_events wrong type": (LATTICE.replace("n_events = 2000", "n_events = 1.5"),
                                    "[lattice] n_events = 1.5 is not allowed; expected a whole number >= 1"),
    "lattice unknown key": (LATTICE.replace("L = 16", "L = 16\nsize = 3"), "[lattice] unknown key 'size'"),
    "unknown lattice effect": (LATTICE.replace('"mean_field"', '"meanfield"'),
                               "unknown lattice effect 'meanfield'; allowed: coarsening_events"),
    "two stress models": (LATTICE.replace('"mean_field"', '"mean_field", "elastic_interactions"'),
                          "name exactly one stress model in effects: mean_field or an elastic_interactions variant"),
    "material out of range": (LATTICE.replace("G = 1.0", "G = -1.0"), "[lattice.material] G = -1.0 is not allowed; expected a number > 0"),
    "material unknown key": (LATTICE.replace("G = 1.0", "shear = 1.0"), "[lattice.material] unknown key 'shear'"),
    "effect option out of range": (LATTICE.replace('"mean_field"]', '"mean_field"]\n[lattice.mean_field]\nblock = 0'),
                                   "[lattice.mean_field] block = 0 is not allowed"),
    "missing calibration file": (LATTICE.replace("L = 16", 'L = 16\ncalibration = "nope.nc"'),
                                 "lattice.calibration = 'nope.nc': no such file"),
    "calibration with [calibrate]": (CAL + LATTICE.replace("L = 16", 'L = 16\ncalibration = "x.nc"'),
                                     "lattice.calibration is not allowed with a [calibrate] table"),
    "calibrate out of range": (CAL.replace("bubbles = 30", "bubbles = 5"), "bubbles = 5 is not allowed"),
    "calibrate unknown key": (CAL + "temperature = 3\n", "[calibrate] unknown key 'temperature'"),
    "unknown bubble effect": (CAL + 'effects = ["coarsening", "imposed_stress", "t1_record"]\n',
                              "unknown bubble-scale effect 't1_record'; allowed: coarsening"),
    "calibration without t1_records": (CAL + 'effects = ["coarsening", "imposed_stress"]\n',
                                       "needs coarsening, imposed_stress, t1_records; missing: t1_records"),
    "both bubble controls": (CAL + 'effects = ["coarsening", "imposed_stress", "imposed_strain", "t1_records"]\n',
                             "name exactly one of imposed_stress, imposed_strain"),
    "bubble effect option out of range": (CAL + 'effects = ["coarsening", "imposed_stress", "t1_records", "frames"]\n'
                                          "[calibrate.frames]\nevery = -1\n",
                                          "[calibrate.frames] every = -1 is not allowed; expected a number > 0"),
    "bubble effect option unknown": (CAL + 'effects = ["coarsening", "imposed_stress", "t1_records", "frames"]\n'
                                     "[calibrate.frames]\nevry = 0.1\n",
                                     "[calibrate.frames] unknown key 'evry'; allowed: every"),
    "bubble effect options of an effect not named": (CAL + "[calibrate.frames]\nevery = 0.1\n",
                                                     "[calibrate.frames] configures an effect that is not in effects"),
    "analysis out of range": (LATTICE + "[analysis]\nstart = 1.5\n", "[analysis] start = 1.5 is not allowed; expected a number in [0, 1)"),
    "analysis unknown key": (LATTICE + "[analysis]\nfit = 1\n", "[analysis] unknown key 'fit'"),
    "analysis without lattice": (CAL + "[analysis]\nstart = 0.5\n", "[analysis] needs a [lattice] table"),
    "sweep grid not lattice or calibrate": (LATTICE + '[sweep]\n[sweep.grid]\n"foam.bubbles" = [1, 2]\n',
                                            "grid key 'foam.bubbles' is not allowed; sweeps vary [lattice] and "
                                            "[calibrate] keys"),
    "sweep calibrate key without [calibrate]": (LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.bubbles" = [30, 40]\n',
                                                "grid key 'calibrate.bubbles' needs a [calibrate] table"),
    "sweep calibrate unknown key": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.temperature" = [1, 2]\n',
                                    "grid key 'calibrate.temperature' is not allowed ([calibrate] has no key "
                                    "'temperature'); calibrate keys a sweep can vary: samples, bubbles,"),
    "sweep calibrate list key": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.stress_fractions" = [[0.1, 0.2]]\n',
                                 "grid key 'calibrate.stress_fractions' is not allowed (a list, fixed by the "
                                 "[calibrate] table)"),
    "sweep calibrate workers": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.workers" = [1, 2]\n',
                                "grid key 'calibrate.workers' is not allowed (a sweep's calibrations run on the "
                                "sweep's Dask cluster (sweep.workers))"),
    "sweep calibrate wrong type": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.bubbles" = [30, 40.5]\n',
                                   "grid point calibrate.bubbles=40.5: [calibrate] bubbles = 40.5 is not allowed; "
                                   "expected a whole number from 10 to 100000"),
    "sweep calibrate out of range": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.bubbles" = [30, 5]\n',
                                     "grid point calibrate.bubbles=5: [calibrate] bubbles = 5 is not allowed"),
    "sweep calibrate bad string": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.areas" = ["equal", "hex"]\n',
                                   "[calibrate] areas = 'hex' is not allowed; expected voronoi | equal | polydisperse"),
    "sweep calibrate points that do not fit": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.until_bubbles" = [10, 30]\n',
                                               "grid point calibrate.until_bubbles=30: [calibrate] until_bubbles = 30 "
                                               "must be below bubbles = 30"),
    "sweep calibrate values not distinct": (CAL + LATTICE + '[sweep]\n[sweep.grid]\n"calibrate.samples" = [2, 2]\n',
                                            "calibrate.samples: values must be distinct scalars"),
    "sweep grid bad value": (LATTICE + '[sweep]\n[sweep.grid]\n"lattice.L" = [16, 3]\n',
                             "grid point lattice.L=3: [lattice] L = 3 is not allowed; expected a whole number >= 4"),
    "sweep grid unknown key": (LATTICE + '[sweep]\n[sweep.grid]\n"lattice.Q" = [1, 2]\n', "[lattice] unknown key 'Q'"),
    "sweep seeds": (LATTICE + '[sweep]\nseeds = 0\n[sweep.grid]\n"lattice.L" = [16]\n', "seeds = 0 is not allowed"),
    "sweep bad model": (LATTICE + '[sweep]\n[sweep.grid]\n"lattice.stress_model" = ["fft"]\n',
                        "expected values from mean_field, elastic_interactions"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_scene_fails_in_one_line(case, scene_file, tmp_path, capsys):
    text, expected = BAD[case]
    out = tmp_path / "out"
    out.mkdir()
    (out / "lattice.nc").write_text("an earlier result")
    path = scene_file(f'output = "{out}"\n' + text if not text.startswith(("nmae", "lattice =", "[lattice\n"))
                      else text)
    for argv in (["run", str(path)], ["sweep", str(path)]):
        status = main(argv)
        cap = capsys.readouterr()
        assert status == 2, (case, argv, cap)
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1, lines
        assert lines[0].startswith("mesofoam: error: ")
        if argv[0] == "run" or "sweep" in case:
            assert expected in lines[0], lines[0]
        assert cap.out == ""
    assert sorted(p.name for p in out.iterdir()) == ["lattice.nc"]
    assert (out / "lattice.nc").read_text() == "an earlier result"


def test_missing_scene_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "no such scene file" in capsys.readouterr().err


def test_sweep_without_sweep_table(scene_file, capsys):
    assert main(["sweep", str(scene_file(LATTICE))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no [sweep] table" in err[0]
