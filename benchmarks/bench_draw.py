"""Drawing benchmarks (issue #16 targets), reported with the machine's load (never timed unit tests).

    .venv/bin/python -m benchmarks.bench_draw            # relaxed 10 000-bubble foam (~3 min to relax)
    .venv/bin/python -m benchmarks.bench_draw --raw      # its raw Voronoi start with von Neumann-like
                                                          # pressures instead (curved films, no relaxing)
    .venv/bin/python -m benchmarks.bench_draw --raw --frames 60   # make bench's quick run (~1 min)

1. A picture of a 10 000-bubble foam (target ≤ 5 s): ``draw_foam`` to PNG, SVG and PDF in this process
   (best of 3 for PNG), and ``mesofoam foam draw relaxed.nc --out foam.png`` end to end in a fresh
   process (start-up, reading the Dataset, drawing, writing).
2. A 200-frame movie of a 400-bubble run (target ≤ 60 s): a 400-bubble creep run recorded at every
   step and event until it has 200 frames, then ``animate_creep`` to GIF (and to mp4 where ffmpeg is
   installed), the writer's own time included.

Prints a Markdown table for docs/benchmarks.md ("Drawing"), wall and CPU seconds: on the shared 2-core
machine the wall time depends on the other jobs, the CPU time much less (on an idle machine the two agree
for this single-threaded work).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mesofoam.calibrate.foam.dataset import foam_dataset
from mesofoam.calibrate.foam.draw import draw_foam, outlines
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.core.io import write_dataset


def load() -> str:
    return os.getloadavg().__repr__()


def big_foam(n: int, raw: bool):
    foam = voronoi_foam(n, 1, areas="voronoi")
    if raw:
        foam.pressure = 0.15 * (6.0 - foam.sides())  # curved films of about a relaxed foam's curvature
        return foam, 0.0
    from mesofoam.calibrate.foam.relax import relax

    t0 = time.perf_counter()
    relax(foam, tol=1e-10)
    return foam, time.perf_counter() - t0


class Clock:
    """Wall and CPU seconds of a block (CPU of this process and of the children it waited for)."""

    def __enter__(self):
        t = os.times()
        self.w, self.c = time.perf_counter(), t.user + t.system + t.children_user + t.children_system
        return self

    def __exit__(self, *exc):
        t = os.times()
        self.wall = time.perf_counter() - self.w
        self.cpu = t.user + t.system + t.children_user + t.children_system - self.c


def bench_picture(foam, folder: Path) -> list[tuple[str, Clock]]:
    rows = []
    best = None
    for _ in range(3):
        with Clock() as c:
            draw_foam(foam, folder / "foam.png")
        best = c if best is None or c.wall < best.wall else best
    rows.append(("draw_foam → PNG (best of 3)", best))
    for suffix in ("svg", "pdf"):
        with Clock() as c:
            draw_foam(foam, folder / f"foam.{suffix}")
        rows.append((f"draw_foam → {suffix.upper()}", c))
    with Clock() as c:
        out = outlines(foam)
    rows.append((f"of which the arc samples ({len(out.points)} points)", c))
    nc = write_dataset(foam_dataset(foam), folder / "relaxed.nc")
    with Clock() as c:
        subprocess.run([sys.executable, "-m", "mesofoam", "foam", "draw", str(nc), "--out", str(folder / "cli.png")],
                       check=True, capture_output=True)
    rows.append(("`mesofoam foam draw relaxed.nc --out foam.png` (fresh process)", c))
    return rows


def bench_movie(n: int, frames: int, folder: Path) -> list[tuple[str, float]]:
    from mesofoam.calibrate.animate import animate_creep
    from mesofoam.calibrate.creep import creep, creep_dataset
    from mesofoam.calibrate.effects import DEFAULT, FramesOptions, build_effects

    effects = build_effects([*DEFAULT, "frames"], (("frames", FramesOptions(1e-12)),))  # every step and event
    state = {}

    class Enough(Exception):
        pass

    def progress(run):
        state["run"] = run
        if len(effects[-1].recorder) >= frames:
            raise Enough

    with Clock() as made:
        try:
            creep(voronoi_foam(n, 2, areas="voronoi"), 0.05, n // 4, progress=progress, effects=effects)
        except Enough:
            pass
    ds = creep_dataset(state["run"])
    rows = [(f"(the creep run {n} → {int(ds.frame_bubbles[-1])} bubbles, {ds.sizes['frame']} frames)", made)]
    for suffix in ("gif", "mp4"):
        with Clock() as c:  # ffmpeg's own CPU time is a child's: counted when it has been waited for
            path, writer, k = animate_creep(ds, folder / f"run.{suffix}")
        if suffix == "mp4" and writer != "ffmpeg":
            break  # no ffmpeg here: the mp4 request was a GIF again
        rows.append((f"animate_creep → {path.suffix[1:].upper()} via {writer} ({k} frames, "
                     f"{path.stat().st_size / 1e6:.1f} MB)", c))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--raw", action="store_true", help="do not relax the 10 000-bubble foam (see above)")
    ap.add_argument("--bubbles", type=int, default=10_000)
    ap.add_argument("--movie-bubbles", type=int, default=400)
    ap.add_argument("--frames", type=int, default=200)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        print(f"load before: {load()}", flush=True)
        foam, relax_s = big_foam(a.bubbles, a.raw)
        what = "raw Voronoi start" if a.raw else f"relaxed ({relax_s:.0f} s)"
        rows = [(f"**{a.bubbles} bubbles, {what}: picture (target ≤ 5 s)**", None)] + bench_picture(foam, folder)
        print(f"load after the picture: {load()}", flush=True)
        rows += [(f"**{a.frames}-frame movie of a {a.movie_bubbles}-bubble run (target ≤ 60 s)**", None)]
        rows += bench_movie(a.movie_bubbles, a.frames, folder)
        print(f"load after the movie: {load()}\n")
    print("| what | wall time | CPU time |\n| --- | --- | --- |")
    for name, c in rows:
        print(f"| {name} | " + ("| |" if c is None else f"{c.wall:.2f} s | {c.cpu:.2f} s |"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
