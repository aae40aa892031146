"""The lattice's prediction of the creep of an N-bubble foam, from a calibration made on other foams.

``predict(calibration, bubbles=N, stress=S, until_bubbles=M)`` runs K lattice samples of a box of N
bubble areas (A = ⟨A⟩₀, the calibration's initial mean area) with the calibrated material and its ageing
laws (``lattice.ageing``), at imposed shear stress S (T/√⟨A⟩₀), for as long as the calibrated coarsening
law takes the box from N to M bubbles: ⟨A⟩(t_end) = N/M. The lattice has about one bubble per site
(L = round(√N), site_area = N/L²) unless told otherwise: the resolution at which the model is defined
(docs/multiscale.md measures the others).

The result is a Dataset over ``time`` (1/(κT)): ``bubbles`` (the expected count N/⟨A⟩(t)), ``strain``
(mean over samples of the box shear strain γ(t), the elastic σ/G(0) included), ``creep_strain``
(γ(t) − γ(0)), ``strain_sd`` (sample-to-sample standard deviation), ``strain_err`` (standard error of
the mean), ``compliance`` J(t) = γ(t)/σ; attributes: the model, the effects, the calibration file and its
SHA-256, the seed. Samples are seeded from ``SeedSequence(seed).spawn(K)``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr

from . import estimators as est
from .calibrate import jackknife
from .core.errors import InputError
from .core.io import provenance
from .lattice.config import RunConfig, check_creep_stress
from .lattice.effects import build_effects
from .lattice.engine import Engine
from .lattice.params import Calibration, LatticeParams
from .prediction_models import DEFAULT_MODEL, MODELS, effect_names, effect_options

POINTS = 200  # rows of the time axis


def duration(law, bubbles: int, until_bubbles: int) -> float:
    """The time at which the calibrated ⟨A⟩(t) reaches bubbles/until_bubbles ⟨A⟩₀ (bisection)."""
    target = bubbles / until_bubbles
    lo, hi = 0.0, max(law.time[-1], 1e-9)
    while float(law.mean_area_at(hi)) < target:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(law.mean_area_at(mid)) < target else (lo, mid)
    return 0.5 * (lo + hi)


def predict(calibration, *, bubbles: int, stress: float, until_bubbles: int, samples: int = 24,
            model: str = DEFAULT_MODEL, seed: int = 0, progress=None, events: bool = False,
            sites_per_bubble: float = 1.0, calibration_error: bool = False, t_end: float | None = None):
    """K lattice samples of the creep of an N-bubble foam (module docstring); ``calibration``: a path or a
    :class:`~mesofoam.lattice.params.Calibration`. With ``events``: also the events of each sample up to
    t_end (``mesofoam.estimators.Events``, positions in √⟨A⟩₀), returned as (Dataset, [Events]).

    ``calibration_error``: also the error the calibration's own sampling puts on the mean (its left-out
    calibrations beside it, ``calibrate.jackknife``: ``mesofoam calibrate --jackknife``), each predicting
    again with these seeds and with :func:`~mesofoam.calibrate.jackknife.repeat_seed`'s:
    ``strain_calibration_err``, ``creep_strain_calibration_err`` and ``strain_total_err`` (the sampling
    and calibration errors combined). 2 m + 1 predictions for a calibration of m foams, all to the same
    times. ``t_end``: run to this time (1/(κT)) instead of the calibrated law's time to ``until_bubbles``."""
    cal = calibration if isinstance(calibration, Calibration) else Calibration.read(calibration)
    left_out = _left_out(cal) if calibration_error else []
    if isinstance(cal.ageing, str):
        raise InputError(f"predict: {cal.ageing}")
    if model not in MODELS:
        raise InputError(f"--model {model!r} is not allowed; allowed: {', '.join(MODELS)}")
    if not (isinstance(bubbles, int) and bubbles >= 4):
        raise InputError(f"--bubbles must be a whole number >= 4, got {bubbles!r}")
    if not (isinstance(until_bubbles, int) and 1 <= until_bubbles < bubbles):
        raise InputError(f"--until-bubbles must be a whole number from 1 to {bubbles - 1}, got {until_bubbles!r}")
    if not (isinstance(samples, int) and samples >= 2):
        raise InputError(f"--samples must be a whole number >= 2 (the spread needs two), got {samples!r}")
    if not (isinstance(sites_per_bubble, (int, float)) and 0 < sites_per_bubble <= 1e4):
        raise InputError(f"--sites-per-bubble must be a number in (0, 10000], got {sites_per_bubble!r}")
    L = max(2, int(round(math.sqrt(bubbles * sites_per_bubble))))
    params = LatticeParams.resolve({"site_area": bubbles / L**2}, cal)
    check_creep_stress(stress, params.sigma_y, where="predict", key="--stress")
    if "smooth_recovery" in MODELS[model] and params.smooth_recovery == 0:
        raise InputError(f"predict: {cal.path} has no smooth_recovery (a calibration made before it was "
                         f"measured); make the calibration again (its runs are reused) or use --model mean_field")
    law = params.ageing
    t_end = duration(law, bubbles, until_bubbles) if t_end is None else float(t_end)
    area = float(bubbles)
    expected = law.events_by(area, t_end)
    # past t_end in every sample, but no more than the box can ever make (its bubbles coarsen away)
    n_events = min(int(math.ceil(expected + 6 * math.sqrt(expected) + 10)), int(0.99 * law.total_events(area)))
    options = effect_options(model)
    if "elastic_interactions" in MODELS[model]:  # the same FFT in every process: same seed, same bits
        options.setdefault("elastic_interactions", {}).update(fft_backend="numpy", fft_effort="estimate")
    effects = build_effects(effect_names(model), options)
    times = np.linspace(0.0, t_end, POINTS)
    children = np.random.SeedSequence(seed).spawn(samples)
    curves = np.empty((samples, POINTS))
    tables = []
    short = 0  # samples whose events ran out before t_end (tiny boxes): their strain is held after the last
    for k, child in enumerate(children):
        cfg = RunConfig(L=L, n_events=n_events, sigma=float(stress), seed=int(child.generate_state(1)[0]),
                        series_points=min(n_events, 4000), event_table_every=int(events))
        ds = Engine(cfg, params, effects).run()
        short += float(ds.time.values[-1]) < t_end
        if events:
            ev = est.from_lattice(ds, unit="physical")
            keep = ev.time <= t_end
            tables.append(ev.select(keep))
        curves[k] = np.interp(times, ds.time.values, ds.strain.values)
        if progress is not None:
            progress(k + 1)
    mean, sd = curves.mean(axis=0), curves.std(axis=0, ddof=1)

    def v(data, units, long_name):
        return ("time", data, {"units": units, "long_name": long_name})

    out = xr.Dataset({
        "bubbles": v(area / law.mean_area_at(times), "1", "expected number of bubbles, N <A>_0/<A>(t)"),
        "strain": v(mean, "1", "box shear strain gamma(t), mean over samples (elastic sigma/G(0) included)"),
        "creep_strain": v(mean - mean[0], "1", "creep strain gamma(t) - gamma(0), mean over samples"),
        "strain_sd": v(sd, "1", "sample-to-sample standard deviation of the strain"),
        "strain_err": v(sd / math.sqrt(samples), "1", "standard error of the mean strain"),
        "compliance": v(mean / stress if stress else np.full(POINTS, np.nan), "sqrt(A)/T",
                        "creep compliance J(t) = gamma(t)/sigma"),
        "sample_strain": (("sample", "time"), curves, {"units": "1", "long_name": "strain of each lattice sample"}),
    }, coords={"time": ("time", times, {"units": "time", "long_name": "coarsening time 1/(kappa T)"})})
    out.attrs.update(provenance(
        model=model, effects="; ".join(e.describe() for e in effects), calibration_file=cal.path,
        calibration_sha256=cal.sha256, bubbles=int(bubbles), until_bubbles=int(until_bubbles), stress=float(stress),
        stress_over_sigma_y=float(stress / params.sigma_y), samples=int(samples), seed=int(seed), lattice_L=L,
        site_area=float(params.site_area), t_end=float(t_end), n_events=n_events, samples_short=int(short),
        seeds_note="sample k uses SeedSequence(seed).spawn(samples)[k]"))
    if left_out:
        out = out.assign(**_calibration_error(left_out, bubbles=bubbles, stress=stress, until_bubbles=until_bubbles,
                                              samples=samples, model=model, seed=seed,
                                              sites_per_bubble=sites_per_bubble, t_end=t_end, times=times,
                                              sampling=out.strain_err))
        out.attrs.update(calibration_error=f"delete-one jackknife over the calibration's {len(left_out)} foams, "
                                           "two seed sets (mesofoam.calibrate.jackknife)")
    return (out, tables) if events else out


def _left_out(cal: Calibration) -> list:
    """The left-out calibrations beside ``cal``'s file, or a one-line InputError saying how to make them."""
    paths = jackknife.beside(cal.path)
    if not paths:
        raise InputError(f"--calibration-error needs the calibration made again without each of its foams, in "
                         f"{Path(cal.path).parent / 'jackknife'}: make them with `mesofoam calibrate SCENE --out "
                         f"{Path(cal.path).parent} --jackknife` (its runs are reused)")
    return [Calibration.read(p) for p in paths]


def _calibration_error(left_out: list, *, times, sampling, **kw) -> dict:
    """Per time: the jackknife standard error of the mean strain and creep strain over the left-out
    calibrations (two seed sets, ``jackknife.standard_error``), and the total with the sampling error."""
    reps = {}
    for s in (kw["seed"], jackknife.repeat_seed(kw["seed"])):
        curves = np.array([np.interp(times, p.time.values, p.strain.values)
                           for p in (predict(c, **{**kw, "seed": s}) for c in left_out)])
        reps[s] = curves
    a, b = reps.values()
    strain = np.array([jackknife.standard_error(a[:, i], b[:, i]) for i in range(times.size)])
    creep = np.array([jackknife.standard_error(a[:, i] - a[:, 0], b[:, i] - b[:, 0]) for i in range(times.size)])

    def v(data, long_name):
        return ("time", data, {"units": "1", "long_name": long_name})

    return {"strain_calibration_err": v(strain, "standard error of the mean strain from the calibration's own "
                                                "sampling (jackknife over its foams)"),
            "creep_strain_calibration_err": v(creep, "the same for the creep strain gamma(t) - gamma(0)"),
            "strain_total_err": v(np.hypot(sampling.values, strain), "sampling and calibration errors of the mean "
                                                                     "strain combined")}
