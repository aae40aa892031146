"""Start-up of every command, through the CLI a user types: seconds from the process start to the first
line the command writes (its first line of work), median of ``--repeat`` runs, beside the time of a
bare ``python -c pass`` and ``import numpy`` in the same run.

    .venv/bin/python -m benchmarks.bench_startup [--repeat 5]

Each command is stopped once it has written its first line; the output goes to a temporary folder.
"""
from __future__ import annotations

import argparse
import os
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOAM = ROOT / "tests" / "data" / "evolver" / "voronoi_N400_s777.fe"


def first_line(cmd, cwd) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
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
    p.kill()
    p.communicate()
    return dt, text.decode(errors="replace").strip().splitlines()[0][:70] if text.strip() else ""


def commands(tmp: Path) -> dict:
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
        "mesofoam study accuracy": exe + ["study", "accuracy", "--out", str(tmp / "acc")],
        "mesofoam foam generate": exe + ["foam", "generate", "--bubbles", "400", "--out", str(tmp / "f.fe")],
        "mesofoam foam relax": exe + ["foam", "relax", str(FOAM), "--out", str(tmp / "r.nc")],
        "mesofoam foam creep": exe + ["foam", "creep", str(FOAM), "--stress", "0.01", "--until-bubbles", "390",
                                      "--out", str(tmp / "c.nc")],
        "mesofoam foam shear": exe + ["foam", "shear", str(FOAM), "--max-strain", "0.1", "--out", str(tmp / "s.nc")],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="mesofoam-startup-"))
    try:
        print(f"load average {os.getloadavg()[0]:.2f}; median of {args.repeat} runs\n")
        print("| command | first line after (s) | its first line |\n| --- | ---: | --- |")
        for name, cmd in commands(tmp).items():
            times, line = [], ""
            for _ in range(args.repeat):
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
