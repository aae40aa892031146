"""The multiscale pipeline: calibrate → lattice → analysis, each stage one function over a validated
:class:`~mesofoam.scene.Scene`, writing into one output folder:

    OUT/calibration.nc          the calibration (stage ``calibrate``, if the scene has [calibrate])
    OUT/calibrate_runs/KEY/     its strain ramps and creep runs, one netCDF each; KEY is the calibration's
                                key (``CalibrateConfig.key``), so a re-run with the same settings resumes
    OUT/lattice.nc              the lattice run (time series, event table, snapshots)
    OUT/analysis.nc             creep rate ± error, Eq. 7, J(t), event statistics, Q(r)
    OUT/figures/*.png           calibration figures (``mesofoam.calibrate.figures``) and the lattice's

``mesofoam run`` runs every stage; ``mesofoam calibrate`` the first alone, through the same
:func:`run_calibration` (as the sweeps do). Every file is written atomically (``mesofoam.core.io``).
Progress goes to stderr, results and the Eq. 7 comparison to stdout.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from .core import progress as P
from .core.errors import InputError
from .core.io import provenance, read_dataset, save_figure, write_dataset
from .core.lock import lock
from .core.resources import check_memory
from .lattice.params import Calibration

# Each stage imports its machinery (xarray, scipy, matplotlib, numba) when it runs, after its first line:
# a command writes what it is about to do within 0.5 s (benchmarks/bench_startup.py).


def _log(msg: str, quiet: bool = False):
    if not quiet:
        print(msg, flush=True)


# -------------------------------------------------------------------------------- calibrate stage
def calibration_runs_dir(out: Path, cfg) -> Path:
    """Where the strain ramps and creep runs of the calibration ``cfg`` are kept (resumed from)."""
    return Path(out) / "calibrate_runs" / cfg.key()


def run_calibration(cfg, out: Path, *, runs_dir: Path | None = None, scene=None, client=None,
                    progress: bool = True, quiet: bool = False, command: str = "run") -> Path:
    """One calibration: the ensemble of ``cfg`` (creep runs saved in ``runs_dir``, resumed from there),
    fitted, written atomically to ``out/calibration.nc`` (figures in ``out/figures`` if ``cfg.figures``).

    ``client``: a Dask client (or ``mesofoam.core.parallel.SerialClient``) for the runs; None = a
    LocalCluster of ``cfg.workers`` (or ``cfg.scheduler``). Returns the path of the calibration file."""
    t0 = time.perf_counter()
    out = Path(out)
    runs_dir = calibration_runs_dir(out, cfg) if runs_dir is None else runs_dir
    n_runs = cfg.samples * len(cfg.stress_fractions)
    _log(f"calibrate: {cfg.samples} samples of {cfg.bubbles} bubbles x {len(cfg.stress_fractions)} stresses, "
         f"creep until {cfg.until_bubbles} bubbles, effects {', '.join(cfg.effects)}, seed {cfg.seed}", quiet)
    check_memory(cfg.run_bytes(), f"a calibration of {cfg.bubbles}-bubble foams", copies=cfg.workers)
    from .calibrate import ensemble
    from .calibrate.calibration import build_calibration, summary, write_calibration

    with P.bar("calibrate", n_runs, "runs", enabled=progress) as bar:
        def report(msg: str):
            if msg.startswith("creep "):
                bar.update(1)
            elif msg.startswith("resuming"):
                bar.update(int(msg.split()[1]))
            P.say(f"  {msg}", enabled=progress)

        pooled, info = ensemble.run_ensemble(cfg, client=client, runs_dir=runs_dir,
                                             creep_fn=ensemble.CreepTask(cfg.effects, cfg.options),
                                             progress=report)
    attrs = provenance(scene=scene.text if scene is not None else "",
                       scene_file=scene.path if scene is not None else "", command=command, stage="calibrate",
                       calibration_key=cfg.fitted_key(), **info, **{f"config_{k}": (str(v) if isinstance(v, (tuple, bool)) else v)
                                  for k, v in dataclasses.asdict(cfg).items()})
    ds = build_calibration(pooled, n_boot=cfg.n_boot, seed=cfg.seed, attrs=attrs, age_bins=cfg.age_bins)
    ds.attrs["calibration_wall_time_s"] = time.perf_counter() - t0
    path = write_calibration(ds, out / "calibration.nc")
    if cfg.figures:
        from .calibrate.figures import write_figures

        figs = write_figures(ds, out / "figures")
        _log(f"calibrate: {len(figs)} figures in {out / 'figures'}", quiet)
        _foam_picture(runs_dir, out / "figures", quiet)
    _log("calibration:\n  " + summary(ds).replace("\n", "\n  "), quiet)
    _log(f"calibrate: wrote {path} [{time.perf_counter() - t0:.0f} s]", quiet)
    return path


# ---------------------------------------------------------------------------------- lattice stage
def run_lattice(setup, calibration: Calibration | None = None, *, control=None, progress: bool = False,
                label: str = "lattice"):
    """Run a validated ``[lattice]`` table (``mesofoam.scene.LatticeSetup``), reading ``calibration``
    if given: the Dataset and the wall time (s)."""
    t0 = time.perf_counter()
    engine = setup.engine(calibration)
    with P.bar(label, setup.run.n_events, "events", enabled=progress) as bar:
        ds = engine.run(control, progress=lambda done: bar.update(done - bar.n))
    return ds, time.perf_counter() - t0


def stage_lattice(scene, out: Path, calibration: Path | None = None, *, progress: bool = True,
                  quiet: bool = False):
    """Run the scene's lattice (reading ``calibration`` if given), write ``out/lattice.nc``."""
    cal = Calibration.read(calibration) if calibration is not None else None
    setup = scene.lattice
    c, p = setup.run, setup.params(cal)
    _log(f"lattice: L = {c.L}, {c.n_events} events, sigma = {c.sigma:g} T/sqrt(A) ({c.control} control), "
         f"effects {', '.join(e.name for e in setup.effects)}, seed {c.seed}", quiet)
    _log(f"  material: G = {p.G:.4g}, c = {p.c:.4g}, <lambda> = {p.lambda_mean:.4g}, chi = {p.chi:.4g}, "
         f"R = {p.R:.4g}, sigma_y = {p.sigma_y:.4g}, alpha law {p.alpha_law}"
         + (f" (from {calibration})" if calibration else ""), quiet)
    ds, wall = run_lattice(setup, cal, progress=progress)
    ds.attrs.update(provenance(scene_file=scene.path, scene=scene.text, seed=c.seed, stage="lattice",
                               wall_time_s=round(wall, 3)))
    path = write_dataset(ds, out / "lattice.nc")
    n = int(ds["events"].values[-1])
    _log(f"lattice: {n} events in {wall:.1f} s ({n / max(wall, 1e-9):.3g} events/s) -> {path}", quiet)
    return path, ds


# --------------------------------------------------------------------------------- analysis stage
def lattice_figures(ds, summary, folder: Path) -> list[Path]:
    """Strain against time with Eq. 7, the compliance J(t), and the event statistics (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    t, g = ds.time.values, ds.strain.values
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(t, g, label="lattice")
    g0 = float(ds.attrs["run_sigma"]) / float(ds.attrs["param_G"])
    ax.plot(t, g0 + float(summary.eq7_exact) * t, "--", label="Eq. 7 (first equality)")
    ax.plot(t, g0 + float(summary.eq7_scaling) * t, ":", label=r"$\sigma R \chi T\langle\lambda\rangle/G$")
    ax.set_xlabel(r"time [$1/(\kappa T)$]")
    ax.set_ylabel(r"shear strain $\gamma$")
    ax.set_title(f"creep, L = {ds.attrs['run_L']}, σ = {float(ds.attrs['run_sigma']):g} T/√A")
    ax.legend()
    fig.tight_layout()
    paths.append(save_figure(fig, folder / "creep_strain.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(summary.compliance_time.values, summary.compliance.values)
    ax.set_xlabel(r"time [$1/(\kappa T)$]")
    ax.set_ylabel(r"$J(t) = \gamma(t)/\sigma$ [$\sqrt{A}/T$]")
    ax.set_title("creep compliance")
    fig.tight_layout()
    paths.append(save_figure(fig, folder / "compliance.png"))
    plt.close(fig)

    if "p_plus" in ds and "Q" in summary:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
        a1.plot(ds.time.values[1:], ds.p_plus.values[1:], ".", ms=3)
        a1.axhline(float(summary.p_plus), color="k", lw=0.8)
        a1.set_xlabel(r"time [$1/(\kappa T)$]")
        a1.set_ylabel(r"$P_+$ per series interval")
        a2.errorbar(summary.r.values, summary.Q.values, summary.Q_err.values, fmt="o-")
        a2.axhline(0, color="k", lw=0.8)
        a2.set_xlabel("r [lattice spacings]")
        a2.set_ylabel(r"$Q(r)=\langle \sin 2\alpha_i \sin(2\alpha_j - 4\theta_{ij})\rangle$")
        fig.tight_layout()
        paths.append(save_figure(fig, folder / "events.png"))
        plt.close(fig)
    return paths


def eq7_report(summary, calibration_path: Path | None = None) -> str:
    """The Eq. 7 comparison as text, with numbers."""
    r, e = float(summary.creep_rate), float(summary.creep_rate_err)
    ex, sc = float(summary.eq7_exact), float(summary.eq7_scaling)
    lines = [
        "Eq. 7 (creep rate, per unit coarsening time 1/(kappa T)):",
        f"  measured on the lattice     gamma_dot = {r:.5g} ± {e:.2g}  (t >= {summary.attrs['fit_start']:g} t_end)",
        f"  Eq. 7, first equality       {ex:.5g}  ({summary.attrs['alpha_law']} law; exact in mean field)"
        f"   measured / Eq. 7 = {r / ex:.4f} ± {e / abs(ex):.4f}" if ex else "  Eq. 7 exact: 0 (no bias)",
        f"  Eq. 7, scaling form         sigma R chi T <lambda> / G = {sc:.5g}   (O(1) factor "
        f"{summary.attrs['eq7_factor']:.4g}: pi c/8 for the two_state law, c/pi for halves)",
    ]
    if calibration_path is not None:
        cal = read_dataset(calibration_path)
        if "eq7_factor" in cal:
            lines.append(f"  bubble scale (calibration): creep strain per T1 / Eq. 7 scaling = "
                         f"{float(cal.eq7_factor):.4g} ± {float(cal.eq7_factor_err):.2g}")
    return "\n".join(lines)


def stage_analysis(scene, out: Path, ds, *, calibration: Path | None = None, quiet: bool = False):
    """Creep rate, Eq. 7, J(t), event statistics of the lattice Dataset → ``out/analysis.nc`` (+ figures)."""
    from . import analysis

    a = scene.analysis
    summ = analysis.summary_dataset(ds, start=a.start, batches=a.batches, window=a.correlation_window)
    summ.attrs.update(provenance(scene_file=scene.path, stage="analysis"))
    path = write_dataset(summ, out / "analysis.nc")
    figs = lattice_figures(ds, summ, out / "figures") if a.figures else []
    figs += _field_picture(ds, out / "figures") if a.figures else []
    _log(eq7_report(summ, calibration), quiet)
    if "p_plus" in summ:
        _log(f"events: P+ = {float(summ.p_plus):.4f} ± {float(summ.p_plus_err):.4f}, "
             f"sd of local s2 = {float(summ.local_s2_sd):.3g} T/sqrt(A), same-site memory "
             f"{float(summ.same_site_memory):+.3f}", quiet)
    return path, summ, figs


# ------------------------------------------------------------------ pictures of both scales (#16)
def _foam_picture(runs_dir: Path, folder: Path, quiet: bool) -> None:
    """figures/calibration_foam.png: one calibration foam at its start and end (re-made, ~5 s)."""
    from .calibrate.gallery import calibration_foam_picture

    path = calibration_foam_picture(runs_dir, folder / "calibration_foam.png")
    _log(f"calibrate: drew {path}" if path else "calibrate: no calibration foam picture (no default run)", quiet)


def _field_picture(ds, folder: Path) -> list[Path]:
    """figures/lattice_field.png: the last stress-field snapshot, if the run stored snapshots."""
    from .lattice.draw import draw_field

    return [draw_field(ds, folder / "lattice_field.png")] if "field_s1" in ds else []


# ------------------------------------------------------------------------------------- the whole
def run(scene, out: str | Path | None = None, *, progress: bool = True, quiet: bool = False,
        calibration_fn=None) -> dict:
    """Run every stage the scene has; returns {name: path} of what was written.

    ``calibration_fn(scene, out) -> Path`` replaces the calibration stage (tests use a precomputed file).
    """
    t0 = time.perf_counter()
    out = Path(out if out is not None else scene.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    cal = None
    with lock(out):
        if scene.calibrate is not None:
            fn = calibration_fn or (lambda s, o: run_calibration(s.calibrate, o, scene=s, progress=progress,
                                                                 quiet=quiet))
            cal = written["calibration"] = Path(fn(scene, out))
        if scene.lattice is not None:
            written["lattice"], ds = stage_lattice(scene, out, cal, progress=progress, quiet=quiet)
            written["analysis"], _, figs = stage_analysis(scene, out, ds, calibration=cal, quiet=quiet)
            for f in figs:
                written[f.stem] = f
    _log(f"results in {out.resolve()} [{time.perf_counter() - t0:.0f} s]:", quiet)
    for k, p in written.items():
        _log(f"  {k:<12} {p}", quiet)
    return written


def quick_numbers(summary) -> dict:
    """Plain floats of an analysis Dataset (for tests and tables)."""
    return {k: float(summary[k]) for k in summary.data_vars if summary[k].ndim == 0
            and np.issubdtype(summary[k].dtype, np.number)}
