"""Soak test of checkpoints (not CI): a long lattice run killed (SIGKILL) at random moments and resumed
from its checkpoint each time must end with the very Dataset of the uninterrupted run.

    .venv/bin/python -m benchmarks.bench_soak [--events 100000000] [--kills 5] [--L 64] [--model elastic_interactions]

Both runs go through the CLI a user types (``mesofoam lattice SCENE --out X --checkpoint C``), each in its
own process; every kill must find its process still running. The two netCDF files are compared as stored
(``decode_cf=False``): the same variables (time series and event tables), dimensions, dtypes, the bytes
of every value and every attribute, except the two that say how the run went (``RUN_ATTRS``). Prints the
kill times, the resumes, the wall times and the verdict (exit status 1 and the differences if any).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import xarray as xr

RUN_ATTRS = ("wall_time_s", "resumed_from_events")  # how the run went (s, events), not what it computed

SCENE = """
[lattice]
L = {L}
n_events = {n}
sigma = 0.05
seed = 11
series_points = 2000
event_table_every = {every}
effects = ["coarsening_events", "stress_bias", "{model}"]
[lattice.material]
G = 0.42
c = 1.25
lambda_mean = 0.3
chi = 8.3
sigma_y = 0.15
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=100_000_000)
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--L", type=int, default=64)
    ap.add_argument("--model", default="elastic_interactions")
    ap.add_argument("--seed", type=int, default=1, help="of the kill moments")
    args = ap.parse_args(argv)

    d = Path(tempfile.mkdtemp(prefix="mesofoam-soak-"))
    scene = d / "soak.toml"
    scene.write_text(SCENE.format(L=args.L, n=args.events, every=max(1, args.events // 100_000), model=args.model))
    cli = [sys.executable, "-m", "mesofoam", "lattice", str(scene), "--no-progress"]
    print(f"soak: {args.events:.3g} events, L = {args.L}, {args.model}; load {os.getloadavg()[0]:.2f}", flush=True)
    t0 = time.perf_counter()
    subprocess.run(cli + ["--out", str(d / "plain.nc")], check=True, capture_output=True)
    plain_wall = time.perf_counter() - t0
    print(f"soak: uninterrupted run {plain_wall:.0f} s", flush=True)
    rng = np.random.default_rng(args.seed)
    kills = np.sort(rng.uniform(0.05, 0.95, args.kills)) * plain_wall
    ck, out = d / "run.ck", d / "killed.nc"
    run = cli + ["--out", str(out), "--checkpoint", str(ck), "--checkpoint-seconds", str(max(1.0, plain_wall / 50))]
    t0, elapsed = time.perf_counter(), 0.0
    for k, when in enumerate(kills):
        p = subprocess.Popen(run, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        time.sleep(max(0.0, when - elapsed))
        if p.poll() is not None:
            sys.exit(f"soak: the run ended (status {p.returncode}) before kill {k + 1}: {p.stderr.read()[-300:]!r}")
        p.send_signal(signal.SIGKILL)
        p.wait()
        elapsed = when
        print(f"soak: kill {k + 1} at {when:.0f} s of work ({_saved(ck)})", flush=True)
    last = subprocess.run(run, check=True, capture_output=True, text=True)
    resumed = xr.open_dataset(out, decode_cf=False).attrs.get("resumed_from_events")
    print(f"soak: last run resumed from {resumed} events, {last.stdout.strip().splitlines()[-1]}", flush=True)
    diff = differences(d / "plain.nc", out)
    print(f"soak: killed {args.kills} times and resumed, total {time.perf_counter() - t0:.0f} s: "
          + ("IDENTICAL to the uninterrupted run, bit for bit" if not diff
             else "DIFFERENT from the uninterrupted run:\n  " + "\n  ".join(diff)))
    if not diff:
        shutil.rmtree(d)
    else:
        print(f"soak: files kept in {d}")
    return 1 if diff else 0


def differences(path_a: Path, path_b: Path, ignore=RUN_ATTRS) -> list[str]:
    """How two netCDF files differ as stored: variables, dimensions, dtypes, the bytes of the values and
    every attribute (the file's, except ``ignore``, and each variable's). Empty: the same bits."""
    with xr.open_dataset(path_a, decode_cf=False) as a, xr.open_dataset(path_b, decode_cf=False) as b:
        out = []
        if dict(a.sizes) != dict(b.sizes) or set(a.variables) != set(b.variables):
            return [f"dimensions {dict(a.sizes)} / {dict(b.sizes)}, variables {sorted(a.variables)} / {sorted(b.variables)}"]
        for name in sorted(a.variables):
            va, vb = a[name].variable, b[name].variable
            xa, xb = va.values, vb.values
            if va.dims != vb.dims or xa.dtype != xb.dtype or xa.tobytes() != xb.tobytes():
                bad = int(np.sum(xa != xb)) if xa.shape == xb.shape else "all"
                out.append(f"{name}: {bad} of {xa.size} values differ (dims {va.dims} / {vb.dims}, "
                           f"{xa.dtype} / {xb.dtype})")
            if _attrs(va.attrs) != _attrs(vb.attrs):
                out.append(f"{name}: attributes {va.attrs} / {vb.attrs}")
        fa, fb = _attrs(a.attrs, ignore), _attrs(b.attrs, ignore)
        out += [f"attribute {k}: {a.attrs.get(k)!r} / {b.attrs.get(k)!r}" for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)]
        return out


def _attrs(attrs: dict, ignore=()) -> dict:
    """Attributes as comparable bytes (a NaN equals a NaN of the same bits)."""
    return {k: (np.asarray(v).dtype.str, np.asarray(v).tobytes()) for k, v in attrs.items() if k not in ignore}


def _saved(ck: Path) -> str:
    """What the checkpoint holds, from its header (JSON in the zip: data, no pickle)."""
    if not ck.exists():
        return "no checkpoint yet"
    with zipfile.ZipFile(ck) as zf:
        return f"checkpoint at {json.loads(zf.read('header.json'))['count']:,} events"


if __name__ == "__main__":
    sys.exit(main())
