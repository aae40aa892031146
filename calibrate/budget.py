"""The creep strain of bubble-scale runs, accounted for: where Eq. 7's strain comes from.

The strain of a creep run (``mesofoam.calibrate.creep.creep_dataset``) changes only between consecutive
points of its series, and each point says what ended there: a coarsening step (smooth creep between
events), a T1 event or a T2 event. A T1 event is *single* (one T1 alone in its relaxation) or a
*cascade* (the relaxation did more T1s); a T2 event carries the T1s its relaxation did: total =
single_t1 + cascade + t2 + smooth. Beside these parts, the *softening* term σ (1/G_end − 1/G_0): at
imposed stress the elastic strain σ/G grows as the coarsening foam softens (G √⟨A⟩ about constant), and
``plastic`` = total − softening is the strain the foam would keep unloaded. Given the calibrated dipole
strength c, ``dipoles`` = Σ over T1s of c T λ sin 2α / (2 G A) (each T1's own tangent G, A the box area)
is the strain the dipole law gives the T1 steps, and ``rest`` = total − dipoles what it leaves: the
steps carry the softening (docs/multiscale.md, "Softening is in the steps").

Units: strain 1, stress T/√⟨A⟩₀, G T/√⟨A⟩₀.
"""
from __future__ import annotations

import numpy as np

KINDS = ("start", "step", "t1", "t2")
PARTS = ("total", "single_t1", "cascade", "t2", "smooth", "softening", "plastic")
DIPOLE_PARTS = ("dipoles", "rest")  # with a dipole strength c (budget(ds, c))


def budget(ds, c: float | None = None) -> dict:
    """The strain budget of one creep run: {part: strain} for :data:`PARTS` (and :data:`DIPOLE_PARTS`
    with the dipole strength ``c``, 1), plus ``t1s``, ``sigma``, ``G_start``, ``G_end`` (the modulus at
    the end, from the last T1's tangent modulus scaled by √(⟨A⟩ at that T1 / ⟨A⟩ at the end))."""
    kind = ds.point_kind.values
    dg = np.diff(ds.strain.values)
    k = kind[1:]
    event = (k == KINDS.index("t1")) | (k == KINDS.index("t2"))
    groups = np.cumsum(event) - 1  # event points in order are the event groups 0, 1, 2, ...
    size = np.zeros(int(event.sum()), int)
    if ds.sizes.get("t1", 0):
        g, n = np.unique(ds.t1_group.values, return_counts=True)
        ok = g < size.size
        size[g[ok]] = n[ok]
    t1_point = k == KINDS.index("t1")
    single = t1_point & (size[np.clip(groups, 0, None)] <= 1)
    out = {"total": float(ds.strain.values[-1] - ds.strain.values[0]),
           "single_t1": float(dg[single].sum()), "cascade": float(dg[t1_point & ~single].sum()),
           "t2": float(dg[k == KINDS.index("t2")].sum()), "smooth": float(dg[k == KINDS.index("step")].sum())}
    sigma = float(ds.imposed_stress)
    G0 = float(ds.shear_modulus)
    if ds.sizes.get("t1", 0) and "t1_shear_modulus" in ds:
        a_last = float(np.interp(ds.t1_time.values[-1], ds.time.values, ds.mean_area.values))
        G1 = float(ds.t1_shear_modulus.values[-1]) * np.sqrt(a_last / float(ds.mean_area.values[-1]))
    else:
        G1 = np.nan
    out["softening"] = sigma * (1 / G1 - 1 / G0)
    out["plastic"] = out["total"] - out["softening"]
    if c is not None:
        area = float(ds.bubbles.values[0] * ds.mean_area.values[0])
        x = ds["lambda"].values * np.sin(2 * ds.alpha.values)
        out["dipoles"] = float(np.sum(c * x / (2 * ds.t1_shear_modulus.values * area))) if x.size else 0.0
        out["rest"] = out["total"] - out["dipoles"]
    out.update(t1s=int(ds.sizes.get("t1", 0)), sigma=sigma, G_start=G0, G_end=G1)
    return out


def budget_table(runs, samples, c: float | None = None) -> dict:
    """Per imposed stress: the mean over runs of each part with its standard error over samples.
    ``runs``: creep Datasets, ``samples``: the sample label of each, ``c``: as in :func:`budget`."""
    rows = [budget(ds, c) for ds in runs]
    parts = PARTS + (DIPOLE_PARTS if c is not None else ())
    sig = np.array([r["sigma"] for r in rows])
    smp = np.asarray(samples)
    out = {}
    for s in np.unique(np.round(sig, 12)):
        m = np.abs(sig - s) < 1e-9
        entry = {"runs": int(m.sum()), "t1s": float(np.mean([r["t1s"] for r, k in zip(rows, m) if k]))}
        for part in parts:
            v = np.array([r[part] for r, k in zip(rows, m) if k])
            # one value per sample (runs of one sample at one stress are averaged), then over samples
            per = np.array([v[smp[m] == lab].mean() for lab in np.unique(smp[m])])
            entry[part] = float(per.mean())
            entry[f"{part}_err"] = float(per.std(ddof=1) / np.sqrt(per.size)) if per.size > 1 else np.nan
        out[float(s)] = entry
    return out
