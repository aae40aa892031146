"""The calibration's own sampling error, carried into whatever is computed from it: a delete-one jackknife
over its independent foams (Efron & Stein; Efron 1982, ch. 2).

A calibration fits m foams. Calibrating again with foam j left out (all of its creep runs, at every
stress) gives θ_j of any quantity θ computed from a calibration — a lattice prediction, say — and

    s_J² = (m − 1)/m · Σ_j (θ_j − θ̄)²,   θ̄ = mean of the θ_j,

estimates the variance θ has because the calibration saw these m foams and not others. It needs nothing
of θ but its values: every parameter moves together, as the data move them, so their correlations are in.
Where θ is itself noisy (a lattice prediction from finitely many samples), two repetitions with
independent noise remove the noise's share (:func:`standard_error`).

The m left-out calibrations are files ``jackknife/without-###.nc`` beside the calibration (atomic, made
again only when the calibration's key changed), fitted as the calibration itself was.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.io import read_dataset
from .calibration import build_calibration, pool_directory, write_calibration


def left_out_calibrations(runs_dir, out_dir, *, key: str, n_boot: int, seed: int, log=None,
                          age_bins: int = 5) -> list[Path]:
    """The calibration of the runs in ``runs_dir`` made again without each of its foams (module docstring),
    ``key`` the calibration's key (in each file's ``calibration_key``, with the foam left out in
    ``left_out``); returns their paths, foam 0 left out first."""
    runs_dir, out_dir = Path(runs_dir), Path(out_dir)
    m = int(pool_directory(runs_dir).sizes["foam"])
    paths = []
    for j in range(m):
        path = out_dir / f"without-{j:03d}.nc"
        attrs = read_dataset(path).attrs if path.is_file() else {}
        if not (attrs.get("calibration_key") == key and int(attrs.get("left_out", -1)) == j):
            ds = build_calibration(pool_directory(runs_dir, leave_out=j), n_boot=n_boot, seed=seed,
                                   attrs={"calibration_key": key, "left_out": j, "samples_of_full": m},
                                   age_bins=age_bins)
            write_calibration(ds, path)
            if log is not None:
                log(f"  jackknife: calibration without foam {j} ({j + 1}/{m})")
        paths.append(path)
    return paths


def beside(calibration_path) -> list[Path]:
    """The left-out calibrations made for the calibration file ``calibration_path`` (its folder's
    ``jackknife/without-###.nc`` with its ``calibration_key``), foam 0 first; [] if there are none."""
    path = Path(calibration_path)
    key = read_dataset(path).attrs.get("calibration_key")
    found = []
    for p in sorted((path.parent / "jackknife").glob("without-*.nc")):
        attrs = read_dataset(p).attrs
        if key is not None and attrs.get("calibration_key") == key:
            found.append(p)
    m = int(read_dataset(found[0]).attrs.get("samples_of_full", -1)) if found else 0
    return found if len(found) == m else []


def repeat_seed(seed: int) -> int:
    """The lattice seed of the repetition that takes the noise out (:func:`standard_error`'s ``repeat``)."""
    return int(np.random.SeedSequence([int(seed), 2]).generate_state(1)[0])


def standard_error(values, repeat=None) -> float:
    """s_J of the delete-one values θ_j (module docstring); NaN with fewer than two.

    ``repeat``: the same θ_j computed again with independent noise (a lattice prediction with other
    seeds). Noise in each θ_j of variance s² adds about (m − 1)²/m · s² to s_J²; the cross product
    (m − 1)/m · Σ (θ_j − θ̄)(θ'_j − θ̄') has the calibration's part alone as its mean (the two repetitions'
    noises are independent), and is used instead (0 if it comes out negative)."""
    v = np.asarray(values, float)
    m = v.size
    if m < 2:
        return math.nan
    w = v if repeat is None else np.asarray(repeat, float)
    if w.shape != v.shape:
        raise ValueError(f"repeat has {w.size} values for {m}")
    return math.sqrt(max(0.0, (m - 1) / m * float(np.sum((v - v.mean()) * (w - w.mean())))))
