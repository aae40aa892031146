"""Soak test of checkpoints (not CI): a long lattice run killed (SIGKILL) at random moments and resumed
from its checkpoint each time must end with the very Dataset of the uninterrupted run.

    .venv/bin/python -m benchmarks.bench_soak [--events 100000000] [--kills 5] [--L 64] [--model elastic_interactions]

Both runs go through the CLI a user types (``mesofoam lattice SCENE --out X --checkpoint C``), each in its
own process. The 5 kill targets are random event counts (5–95 % of the run): each resumed run is killed
at a random moment of the checkpoint interval after its checkpoint passes its target and its own start,
and must still be running then. The two netCDF files are compared as stored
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
    targets = np.sort(rng.uniform(0.05, 0.95, args.kills)) * args.events
    cadence = max(1.0, plain_wall / 50)
    ck, out = d / "run.ck", d / "killed.nc"
    run = cli + ["--out", str(out), "--checkpoint", str(ck), "--checkpoint-seconds", f"{cadence:.3g}"]
    t0 = time.perf_counter()
    for k, target in enumerate(targets):
        start, t_start = _count(ck), time.perf_counter()
        with open(d / f"run-{k + 1}.err", "w") as err:
            p = subprocess.Popen(run, stdout=subprocess.DEVNULL, stderr=err)
            # progress read from the checkpoint's header: past the target, and beyond where this run began
            while (c := _count(ck)) < target or c <= start:
                if p.poll() is not None:
                    sys.exit(f"soak: run {k + 1} ended (status {p.returncode}) before its kill: "
                             f"{(d / f'run-{k + 1}.err').read_text()[-300:]!r}")
                time.sleep(0.2)
            time.sleep(rng.uniform(0.0, cadence))  # a random moment between two checkpoints
            if p.poll() is not None:
                sys.exit(f"soak: run {k + 1} ended (status {p.returncode}) before its kill")
            p.send_signal(signal.SIGKILL)
            p.wait()
        print(f"soak: run {k + 1} resumed from {start:,} events, killed (SIGKILL) after "
              f"{time.perf_counter() - t_start:.0f} s, past the kill target {target:,.0f}: {_saved(ck)}", flush=True)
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


def _count(ck: Path) -> int:
    """Events in the checkpoint, from its header (JSON in the zip: data, no pickle); 0 without one."""
    try:
        with zipfile.ZipFile(ck) as zf:
            return int(json.loads(zf.read("header.json"))["count"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return 0


def _saved(ck: Path) -> str:
    return f"checkpoint at {_count(ck):,} events" if ck.exists() else "no checkpoint yet"


if __name__ == "__main__":
    sys.exit(main())
