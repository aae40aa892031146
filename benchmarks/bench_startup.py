"""Start-up of every command, through the CLI a user types: seconds from the process start to the first
line the command writes (its first line of work), median of ``--repeat`` runs, beside the time of a
bare ``python -c pass`` and ``import numpy`` in the same run.

    .venv/bin/python -m benchmarks.bench_startup [--repeat 5]

Each command is stopped once it has written its first line (with any workers it started); the output
goes to a temporary folder. Inputs the last commands need (a small calibration for ``predict``, a creep
run with frames for ``foam animate``) are made first, untimed (about 30 s).
"""
from __future__ import annotations

import argparse
import os
import selectors
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOAM = ROOT / "tests" / "data" / "evolver" / "voronoi_N400_s777.fe"


def first_line(cmd, cwd) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    sel = selectors.DefaultSelector()
    sel.register(p.stdout, selectors.EVENT_READ)
    sel.register(p.stderr, selectors.EVENT_READ)
    text = b""
    while not text:
        ready = sel.select(timeout=120)
        if not ready:
            break
        text = os.read(ready[0][0].fileobj.fileno(), 200)
        if not text and p.poll() is not None:
            break
    dt = time.perf_counter() - t0
    try:
        os.killpg(p.pid, signal.SIGKILL)  # the command and any workers it started
    except ProcessLookupError:  # it had already finished
        pass
    p.communicate()
    return dt, text.decode(errors="replace").strip().splitlines()[0][:70] if text.strip() else ""


def inputs(tmp: Path) -> dict:
    """The files some commands read: a calibration (runs/calibration-small.toml) and a creep run with
    frames (untimed)."""
    exe = [sys.executable, "-m", "mesofoam"]
    made = {"calibration": tmp / "in-cal" / "calibration.nc", "frames": tmp / "in-frames.nc"}
    subprocess.run(exe + ["calibrate", str(ROOT / "runs" / "calibration-small.toml"), "--out",
                          str(tmp / "in-cal"), "--no-progress"], check=True, capture_output=True)
    subprocess.run(exe + ["foam", "creep", str(FOAM), "--stress", "0.02", "--until-bubbles", "396",
                          "--frames-every", "0.01", "--out", str(made["frames"])], check=True, capture_output=True)
    return made


def commands(tmp: Path, made: dict) -> dict:
    exe = [sys.executable, "-m", "mesofoam"]
    runs = ROOT / "runs"
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
        "mesofoam --help": exe + ["--help"],
        "mesofoam run": exe + ["run", str(runs / "default.toml"), "--out", str(tmp / "run")],
        "mesofoam calibrate": exe + ["calibrate", str(runs / "calibration-small.toml"), "--out", str(tmp / "cal")],
        "mesofoam lattice": exe + ["lattice", str(runs / "lattice-meanfield.toml"), "--out", str(tmp / "l.nc")],
        "mesofoam sweep": exe + ["sweep", str(runs / "scaling.toml"), "--out", str(tmp / "sw")],
        "mesofoam predict": exe + ["predict", str(made["calibration"]), "--bubbles", "1600", "--stress", "0.05",
                                   "--until-bubbles", "800", "--out", str(tmp / "p.nc")],
        "mesofoam study accuracy": exe + ["study", "accuracy", "--out", str(tmp / "acc")],
        "mesofoam study interactions": exe + ["study", "interactions"],
        "mesofoam study multiscale": exe + ["study", "multiscale", str(runs / "multiscale.toml"), "--out",
                                            str(tmp / "ms")],
        "mesofoam study paper": exe + ["study", "paper", str(runs / "paper-protocol.toml"), "--out", str(tmp / "pp")],
        "mesofoam study evolver-t1": exe + ["study", "evolver-t1", "--out", str(tmp / "ev")],
        "mesofoam foam generate": exe + ["foam", "generate", "--bubbles", "400", "--out", str(tmp / "f.fe")],
        "mesofoam foam relax": exe + ["foam", "relax", str(FOAM), "--out", str(tmp / "r.nc")],
        "mesofoam foam creep": exe + ["foam", "creep", str(FOAM), "--stress", "0.01", "--until-bubbles", "390",
                                      "--out", str(tmp / "c.nc")],
        "mesofoam foam shear": exe + ["foam", "shear", str(FOAM), "--max-strain", "0.1", "--out", str(tmp / "s.nc")],
        "mesofoam foam draw": exe + ["foam", "draw", str(FOAM), "--out", str(tmp / "f.png")],
        "mesofoam foam animate": exe + ["foam", "animate", str(made["frames"]), "--out", str(tmp / "m.gif")],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="mesofoam-startup-"))
    try:
        made = inputs(tmp)
        print(f"load average {os.getloadavg()[0]:.2f}; median of {args.repeat} runs\n")
        print("| command | first line after (s) | its first line |\n| --- | ---: | --- |")
        for name, cmd in commands(tmp, made).items():
            times, line = [], ""
            for i in range(args.repeat):
                cmd = commands(tmp / f"r{i}", made)[name]  # a fresh output folder each time
                dt, line = first_line(cmd, tmp)
                times.append(dt)
            times.sort()
            print(f"| `{name}` | {times[len(times) // 2]:.3f} | {line.replace('|', '/')} |", flush=True)
        print(f"\nload average after: {os.getloadavg()[0]:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
