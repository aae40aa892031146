"""Creep of a coarsening foam at imposed shear stress (the seed paper's simulation), and its T1 statistics.

A run: relax the foam, load it to σ12 = σ in small stress increments (each an equilibrium at imposed
stress, with T1s: a stress above the yield stress raises :class:`~mesofoam.core.errors.YieldError` here),
then coarsen at imposed stress (``mesofoam.calibrate.foam.coarsen.Coarsening`` in ``"stress"`` mode) until
``until_bubbles`` remain: the default effects of ``mesofoam.calibrate.effects``, which :func:`creep` runs. The box strain follows so that σ12 = σ at every step; the cell is re-mapped
when |γ| > 1/2, and ``strain`` is the accumulated strain.

Units (docs/design.md §3): T = 1, <A>_0 = 1 (lengths sqrt<A>_0, the paper's R0 = sqrt(<A>_0/π)),
time 1/(κ T), stress T/sqrt<A>_0.
"""
from __future__ import annotations

from dataclasses import asdict

import numpy as np
import xarray as xr

from mesofoam.calibrate import effects as effects_
from mesofoam.calibrate.foam import arcs, coarsen, ldl, linsolve, network, records
from mesofoam.calibrate.foam.coarsen import Coarsening
from mesofoam.calibrate.foam.equilibrium import shear_modulus
from mesofoam.calibrate.foam.network import Foam
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.frames import FrameRecorder
from mesofoam.core.errors import YieldError
from mesofoam.core.stats import fold_angle, linfit

#: the four bubbles of a T1 in the ``sides_before`` / ``sides_after`` tables
T1_BUBBLES = ("small", "other", "gain_a", "gain_b")
_KINDS = ("start", "step", "t1", "t2")


class _Stop(Exception):
    """Raised from the progress hook when the run control asks to stop (Ctrl-C)."""


def creep(foam: Foam, sigma: float, until_bubbles: int, *, lc: float = 0.05, a_min: float = 1e-3,
          tol: float = 1e-11, check: bool = False, progress=None,
          control=None, resume: Coarsening | None = None, extra: dict | None = None, effects=None,
          **coarsening) -> Coarsening:
    """A run of the bubble-scale ``effects`` (default ``effects.DEFAULT``: coarsening at imposed stress
    ``sigma`` with T1 records) on ``foam`` (edited in place); returns the run.

    The foam is relaxed, its G measured, the control effect's state prepared (imposed stress: loaded in
    its ``increments`` steps), the run started and evolved by the effects (coarsening: until
    ``until_bubbles`` remain); ``coarsening`` are :class:`CoarseningParams` fields.

    ``control`` (a :class:`mesofoam.core.checkpoint.RunControl`) checkpoints the run at its cadence, counted
    in coarsening steps and events (``len(run.series) - 1``), as ``{"run": run, **extra}``; ``resume``
    is a run loaded from such a checkpoint (``foam`` is then not used). A stop request (Ctrl-C) ends the
    run after the current step with a final checkpoint; the run is then short of ``until_bubbles``.
    The state is written whole, as data (``mesofoam.core.statefile``, the classes of
    :func:`checkpoint_types`), so a resumed run gives the same numbers as the uninterrupted one.
    """
    if resume is not None:
        run = resume
    else:
        effects = effects_.build_effects(list(effects_.DEFAULT)) if effects is None else list(effects)
        mode, sigma = next(c for c in (e.control(sigma) for e in effects) if c is not None)
        relax(foam, "strain", lc=lc, tol=tol)
        G = shear_modulus(foam)
        for e in effects:
            e.prepare(foam, sigma, lc, tol)
        run = Coarsening(foam, mode, sigma, lc=lc, a_min=a_min, tol=tol, check=check, shear_modulus=G,
                         observers=effects, **coarsening)
        run.start()
    hook = progress
    if control is not None:
        def hook(r):
            if progress is not None:
                progress(r)
            if control.step(len(r.series) - 1, lambda: {"run": r, **(extra or {})}):
                raise _Stop
        if control.stop_requested:
            return run
    try:
        for e in run.observers:  # the effects the run was built with (also when resumed)
            e.evolve(run, until_bubbles, hook)
    except _Stop:
        pass
    return run


def checkpoint_types() -> tuple:
    """The classes a creep checkpoint may hold (``{"run": Coarsening, **extra}``), and no other: a
    checkpoint's objects are rebuilt from this list only (``mesofoam.core.statefile``)."""
    return (coarsen.Coarsening, coarsen.CoarseningParams, coarsen.RunState, coarsen.Linearisation, arcs.ArcGeometry,
            linsolve.Factor, ldl.Order, network.Foam, network.Box, records.Records, records.T1Record, records.T2Record,
            records.SeriesPoint, records.T1Recorder, *dict.fromkeys(c.Options for c in effects_.EFFECTS.values()),
            *effects_.EFFECTS.values(), FrameRecorder)


def check_state(state) -> None:
    """A creep checkpoint's state is ``{"run": Coarsening, "sigma_y": float or None}`` with the parts of a
    run, its effects among them (``run.observers``; the frames effect holds its frames) (else TypeError:
    ``RunControl(expect=...)``)."""
    run = state.get("run") if type(state) is dict else None
    parts = {"foam": network.Foam, "params": coarsen.CoarseningParams, "state": coarsen.RunState,
             "records": records.Records, "lin": coarsen.Linearisation, "observers": tuple}
    if not (isinstance(run, Coarsening) and all(isinstance(getattr(run, k, None), c) for k, c in parts.items())
            and set(state) == {"run", "sigma_y"} and isinstance(state["sigma_y"], (float, type(None)))
            and all(isinstance(e, effects_.BubbleEffect) for e in run.observers)
            and all(isinstance(e.recorder, (FrameRecorder, type(None))) for e in run.observers
                    if isinstance(e, effects_.Frames))):
        raise TypeError("not the state of a creep run")


def creep_dataset(run: Coarsening, **attrs) -> xr.Dataset:
    """The run as a Dataset: a time series over ``step``, the T1 table over ``t1``, the T2s over ``t2``,
    attribute ``t1_count`` (T1s done), and each of the run's effects' ``attrs(run)`` and
    ``data_vars(run)`` (``mesofoam.calibrate.effects``); ``attrs`` are added last."""
    s = run.series
    t1 = run.t1s
    t2 = run.t2s

    def col(recs, name, dtype=float):
        return np.array([getattr(r, name) for r in recs], dtype=dtype)

    def v(dim, data, units, long_name, **extra):
        return (dim, data, {"units": units, "long_name": long_name, **extra})

    sb = np.array([r.sides_before for r in t1], np.int32).reshape(len(t1), 4)
    sa = np.array([r.sides_after for r in t1], np.int32).reshape(len(t1), 4)
    ids = np.array([r.bubble_ids for r in t1], np.int64).reshape(len(t1), 4)
    kinds = np.array([_KINDS.index(p.kind) for p in s], np.int8)
    data = {
        "time": v("step", col(s, "time"), "1/(kappa T)", "coarsening time (<A>_0 = 1)"),
        "strain": v("step", col(s, "strain"), "1", "accumulated box shear strain gamma (U2 = gamma x1, re-maps included)"),
        "bubbles": v("step", col(s, "bubbles", np.int32), "1", "number of bubbles"),
        "mean_area": v("step", col(s, "mean_area"), "<A>_0", "mean bubble area"),
        "stress": v("step", col(s, "stress"), "T/sqrt(<A>_0)", "measured shear stress sigma12 (Eq. 5 plus pressure term)"),
        "point_kind": v("step", kinds, "1", "what ended at this point",
                        flag_values=np.arange(len(_KINDS), dtype=np.int8), flag_meanings=" ".join(_KINDS)),
        "t1_time": v("t1", col(t1, "time"), "1/(kappa T)", "time of the T1"),
        "t1_x": v("t1", col(t1, "x"), "sqrt(<A>_0)", "x1 of the new film's chord midpoint (in the cell)"),
        "t1_y": v("t1", col(t1, "y"), "sqrt(<A>_0)", "x2 of the new film's chord midpoint (in the cell)"),
        "lambda": v("t1", col(t1, "length"), "sqrt(<A>_0)", "length of the new film after relaxation (arc length)"),
        "alpha": v("t1", col(t1, "alpha"), "rad", "angle of the new film's chord from the x1 axis, in (-pi/2, pi/2]"),
        "delta_gamma": v("t1", col(t1, "delta_gamma"), "1", "strain jump of the T1 (its event group) at imposed stress"),
        "alpha_b": v("t1", col(t1, "alpha_b"), "rad",
                     "elongation angle of the small bubble just before: principal direction (largest eigenvalue) of its Eq. 5 contribution"),
        "sides_before": (("t1", "t1_bubble"), sb, {"units": "1", "long_name": "sides of the four bubbles before the T1"}),
        "sides_after": (("t1", "t1_bubble"), sa, {"units": "1", "long_name": "sides of the four bubbles after the T1"}),
        "t1_bubble_id": (("t1", "t1_bubble"), ids, {"units": "1", "long_name": "bubble labels of the four bubbles"}),
        "t1_stress": v("t1", col(t1, "stress"), "T/sqrt(<A>_0)", "imposed shear stress at the T1"),
        "t1_group": v("t1", col(t1, "group", np.int32), "1", "event index (T1s of one event share their strain jump)"),
        "t1_group_size": v("t1", col(t1, "group_size", np.int32), "1", "number of T1s in the event"),
        "t1_after_t2": v("t1", col(t1, "after_t2", np.int8), "1", "1 if the T1 came in the relaxation after a T2"),
        "t1_shear_modulus": v("t1", col(t1, "shear_modulus"), "T/sqrt(<A>_0)",
                              "tangent shear modulus G of the foam just before the T1's event (exact linear response)"),
        "t1_stress_core": v("t1", col(t1, "stress_core"), "T/sqrt(<A>_0)",
                            "shear stress sigma12 carried by the four bubbles of the T1 just before its event"),
        "t1_stress_ring": v("t1", col(t1, "stress_ring"), "T/sqrt(<A>_0)",
                            "shear stress sigma12 carried by the neighbours of the four bubbles (the four left out) "
                            "just before the T1's event"),
        "t1_area_core": v("t1", col(t1, "area_core"), "<A>_0", "area of the four bubbles of the T1 just before its event"),
        "t1_area_ring": v("t1", col(t1, "area_ring"), "<A>_0",
                          "area of the neighbours of the four bubbles (the four left out) just before the T1's event"),
        "t2_time": v("t2", col(t2, "time"), "1/(kappa T)", "time of the T2"),
        "t2_x": v("t2", col(t2, "x"), "sqrt(<A>_0)", "x1 of the vanished bubble's centre (in the cell)"),
        "t2_y": v("t2", col(t2, "y"), "sqrt(<A>_0)", "x2 of the vanished bubble's centre (in the cell)"),
        "t2_area": v("t2", col(t2, "area"), "<A>_0", "target area the bubble still had (shared among its neighbours)"),
        "t2_sides": v("t2", col(t2, "sides", np.int32), "1", "sides of the vanished bubble (2 or 3)"),
        "t2_bubble_id": v("t2", col(t2, "bubble_id", np.int64), "1", "label of the vanished bubble"),
        "t2_delta_gamma": v("t2", col(t2, "delta_gamma"), "1", "strain jump of the T2 event at imposed stress"),
        "t2_n_t1": v("t2", col(t2, "n_t1", np.int32), "1", "T1s in the relaxation after the T2"),
        "imposed_stress": ((), float(run.sigma), {"units": "T/sqrt(<A>_0)", "long_name": "imposed shear stress sigma12"}),
        "shear_modulus": ((), float(run.shear_modulus),
                          {"units": "T/sqrt(<A>_0)", "long_name": "linear shear modulus G of the starting foam"}),
    }
    coords = {"t1_bubble": ("t1_bubble", list(T1_BUBBLES),
                            {"long_name": "the two bubbles that lose the film (smaller first), then the two that gain it"})}
    p = run.params
    of_effects, extra = {"t1_count": run.state.t1_count}, {}
    for e in run.observers:
        if isinstance(e, effects_.BubbleEffect):  # a bare Coarsening's observer is a records.T1Recorder
            of_effects.update(e.attrs(run))
            extra.update(e.data_vars(run))
    ds = xr.Dataset(data, coords=coords, attrs={"lc": p.lc, "a_min": p.a_min, "kappa": p.kappa,
                                                "steps": run.steps, "reverted_t1s": run.records.reverted,
                                                **of_effects, **attrs})
    return ds.assign(extra) if extra else ds


def t1_table(datasets) -> xr.Dataset:
    """The T1 tables (variables over ``t1``) of several runs, one after the other (for pooled statistics)."""
    parts = [ds[[v for v in ds.data_vars if "t1" in ds[v].dims]] for ds in datasets]
    return xr.concat(parts, dim="t1")


def t1_statistics(ds: xr.Dataset, single_only: bool = True) -> dict:
    """Figures of the T1 table (the paper's Figs 2–4), from the data, not fitted to the paper.

    With ``single_only`` only T1s alone in their event (not after a T2) enter δγ statistics, since a
    group's strain jump is shared. λ is given in sqrt<A>_0; slopes are also given per R0 = sqrt(<A>_0/π).
    Returns a dict of plain floats (slopes with standard errors).
    """
    lam, alpha, dg = ds["lambda"].values, ds["alpha"].values, ds["delta_gamma"].values
    ab = ds["alpha_b"].values
    sel = np.ones(len(lam), bool)
    if single_only:
        sel = (ds["t1_group_size"].values == 1) & (ds["t1_after_t2"].values == 0)
    out = {"n_t1": int(len(lam)), "n_single": int(sel.sum())}
    s2a = np.sin(2 * alpha)
    nz = sel & (dg != 0)
    out["sign_agreement"] = float(np.mean(np.sign(dg[nz]) == np.sign(s2a[nz]))) if nz.any() else np.nan
    x = lam[sel] * s2a[sel]
    slope, err, icpt, r = linfit(x, dg[sel])
    rt = np.sqrt(np.pi)  # λ/R0 = λ sqrt(π)
    out.update(slope=slope, slope_err=err, intercept=icpt, r=r, slope_R0=slope / rt, slope_R0_err=err / rt)
    a_un = ab + fold_angle(alpha - ab)
    s, e, _, rr = linfit(ab, a_un)
    out.update(alpha_vs_alpha_b_slope=s, alpha_vs_alpha_b_err=e, alpha_vs_alpha_b_r=rr,
               cos2_alpha_minus_alpha_b=float(np.mean(np.cos(2 * (alpha - ab)))))
    sb, sa = ds["sides_before"].values, ds["sides_after"].values
    out["frac_small_4_to_3"] = float(np.mean((sb[:, 0] == 4) & (sa[:, 0] == 3))) if len(sb) else np.nan
    out["frac_any_4_to_3"] = float(np.mean(((sb[:, :2] == 4) & (sa[:, :2] == 3)).any(axis=1))) if len(sb) else np.nan
    out["p_plus"] = float(np.mean(alpha > 0)) if len(alpha) else np.nan
    out["mean_lambda"] = float(lam.mean()) if len(lam) else np.nan
    return out


def records_as_dicts(run: Coarsening):
    """The T1 and T2 records as lists of plain dicts (for tests and quick looks)."""
    return [asdict(r) for r in run.t1s], [asdict(r) for r in run.t2s]
