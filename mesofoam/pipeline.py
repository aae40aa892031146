"""The multiscale pipeline: calibrate → lattice → analysis, each stage one function over a validated
:class:`~mesofoam.scene.Scene`, writing into one output folder:

    OUT/calibration.nc        the calibration (stage ``calibrate``, if the scene has [calibrate])
    OUT/calibrate_runs/KEY/   its creep runs, one netCDF each (a re-run of the same [calibrate] resumes)
    OUT/lattice.nc            the lattice run (time series, event table, snapshots)
    OUT/analysis.nc           creep rate ± error, Eq. 7, J(t), event statistics, Q(r)
    OUT/figures/*.png         calibration figures (mesofoam.calibrate.figures) and the lattice's

Every file is written atomically (``mesofoam.core.io.write_dataset``, PNGs through a temporary file).
Progress bars go to stderr, results and the Eq. 7 comparison to stdout.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .core.errors import InputError
from .core.progress import Progress


def _log(msg: str, quiet: bool = False):
    if not quiet:
        print(msg, flush=True)


# -------------------------------------------------------------------------------- calibrate stage
def stage_calibrate(scene, out: Path, *, progress: bool = True, quiet: bool = False, client=None) -> Path:
    """Run the bubble-scale ensemble of ``scene.calibrate``, fit it, write ``out/calibration.nc``.

    The creep runs are built from the scene's bubble-scale effects (``mesofoam.bubble.CreepTask``); they
    run on Dask (``mesofoam.calibrate.ensemble``). Returns the path of the calibration file.
    """
    cfg = scene.calibrate
    # runs of another configuration must not be resumed from: one folder per configuration
    key = hashlib.sha256(repr((dataclasses.asdict(cfg), scene.bubble_effects)).encode()).hexdigest()[:12]
    return run_calibration(cfg, scene.bubble_effects, out, runs_dir=out / "calibrate_runs" / key, scene=scene,
                           client=client, progress=progress, quiet=quiet)


def run_calibration(cfg, bubble_effects, out: Path, *, runs_dir: Path, scene=None, client=None,
                    progress: bool = True, quiet: bool = False, command: str = "run") -> Path:
    """One calibration: the ensemble of ``cfg`` (creep runs saved in ``runs_dir``, resumed from there),
    fitted, written atomically to ``out/calibration.nc`` (figures in ``out/figures`` if ``cfg.figures``).

    ``client``: a Dask client (or ``mesofoam.calibrate.ensemble.SerialClient``) for the runs; None = a LocalCluster
    of ``cfg.workers`` (or ``cfg.scheduler``). Shared by ``mesofoam run`` and the sweeps.
    """
    from mesofoam.calibrate.calibration import build_calibration, summary, write_calibration
    from mesofoam.calibrate.ensemble import run_ensemble

    from .calibrate.effects import CreepTask
    from .core.io import provenance

    t0 = time.perf_counter()
    n_runs = cfg.samples * len(cfg.stress_fractions)
    _log(f"calibrate: {cfg.samples} samples of {cfg.bubbles} bubbles x {len(cfg.stress_fractions)} stresses, "
         f"creep until {cfg.until_bubbles} bubbles, effects {', '.join(bubble_effects)}", quiet)
    with Progress("calibrate", n_runs, " runs", enabled=progress) as bar:
        def report(msg: str):
            if msg.startswith("creep "):
                bar.update(1)
            elif msg.startswith("resuming"):
                bar.update(int(msg.split()[1]))
            if not progress:
                return
            sys.stderr.write(f"\n  {msg}\n" if bar._tty else f"  {msg}\n")

        pooled, info = run_ensemble(cfg, client=client, runs_dir=runs_dir,
                                    creep_fn=CreepTask(bubble_effects), progress=report)
    attrs = provenance(scene=scene.text if scene is not None else "",
                       scene_file=scene.path if scene is not None else "", command=command, stage="calibrate",
                       **info, **{f"config_{k}": (str(v) if isinstance(v, (tuple, bool)) else v)
                                  for k, v in dataclasses.asdict(cfg).items()})
    ds = build_calibration(pooled, n_boot=cfg.n_boot, seed=cfg.seed, attrs=attrs)
    ds.attrs["calibration_wall_time_s"] = time.perf_counter() - t0
    path = write_calibration(ds, Path(out) / "calibration.nc")
    if cfg.figures:
        try:
            from mesofoam.calibrate.figures import write_figures
        except ImportError:
            write_figures = None
        if write_figures is not None:
            write_figures(ds, Path(out) / "figures")
    _log("calibration:\n  " + summary(ds).replace("\n", "\n  "), quiet)
    _log(f"calibrate: wrote {path} [{time.perf_counter() - t0:.0f} s]", quiet)
    return path


# ---------------------------------------------------------------------------------- lattice stage
def _progress_engine(lscene, bar):
    """The scene's Engine, ticking ``bar`` once per block of drawn events."""
    from .lattice.engine import Engine

    class ProgressEngine(Engine):
        def _draw(self, n, *args, **kw):
            ev = super()._draw(n, *args, **kw)
            bar.update(n)
            return ev

    return ProgressEngine(lscene.config, lscene.params, lscene.effects)


def run_lattice(lscene, *, progress: bool = False, label: str = "lattice"):
    """Run a LatticeScene (``mesofoam.lattice.scene``): the Dataset and the wall time (s)."""
    t0 = time.perf_counter()
    with Progress(label, lscene.config.n_events, " events", enabled=progress) as bar:
        ds = _progress_engine(lscene, bar).run()
    return ds, time.perf_counter() - t0


def stage_lattice(scene, out: Path, calibration: Path | None = None, *, progress: bool = True,
                  quiet: bool = False):
    """Run the scene's lattice (reading ``calibration`` if given), write ``out/lattice.nc``."""
    from .core.io import provenance, write_dataset

    lscene = scene.lattice_scene(calibration)
    c = lscene.config
    p = lscene.params
    _log(f"lattice: L = {c.L}, {c.n_events} events, sigma = {c.sigma:g} T/sqrt(A) ({c.control} control), "
         f"effects {', '.join(e.name for e in lscene.effects)}", quiet)
    _log(f"  material: G = {p.G:.4g}, c = {p.c:.4g}, <lambda> = {p.lambda_mean:.4g}, chi = {p.chi:.4g}, "
         f"R = {p.R:.4g}, sigma_y = {p.sigma_y:.4g}, alpha law {p.alpha_law}"
         + (f" (from {calibration})" if calibration else ""), quiet)
    ds, wall = run_lattice(lscene, progress=progress)
    ds.attrs.update(provenance(scene_file=scene.path, scene=scene.text, seed=c.seed, stage="lattice",
                               wall_time_s=round(wall, 3)))
    path = write_dataset(ds, out / "lattice.nc")
    n = int(ds["events"].values[-1])
    _log(f"lattice: {n} events in {wall:.1f} s ({n / max(wall, 1e-9):.3g} events/s) -> {path}", quiet)
    return path, ds


# --------------------------------------------------------------------------------- analysis stage
def _savefig(fig, path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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
    _savefig(fig, folder / "creep_strain.png")
    paths.append(folder / "creep_strain.png")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(summary.compliance_time.values, summary.compliance.values)
    ax.set_xlabel(r"time [$1/(\kappa T)$]")
    ax.set_ylabel(r"$J(t) = \gamma(t)/\sigma$ [$\sqrt{A}/T$]")
    ax.set_title("creep compliance")
    fig.tight_layout()
    _savefig(fig, folder / "compliance.png")
    paths.append(folder / "compliance.png")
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
        _savefig(fig, folder / "events.png")
        paths.append(folder / "events.png")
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
        from .core.io import read_dataset

        cal = read_dataset(calibration_path)
        if "eq7_factor" in cal:
            lines.append(f"  bubble scale (calibration): creep strain per T1 / Eq. 7 scaling = "
                         f"{float(cal.eq7_factor):.4g} ± {float(cal.eq7_factor_err):.2g}")
    return "\n".join(lines)


def stage_analysis(scene, out: Path, ds, *, calibration: Path | None = None, quiet: bool = False):
    """Creep rate, Eq. 7, J(t), event statistics of the lattice Dataset → ``out/analysis.nc`` (+ figures)."""
    from . import analysis
    from .core.io import provenance, write_dataset

    a = scene.analysis
    summ = analysis.summary_dataset(ds, start=a.start, batches=a.batches, window=a.correlation_window)
    summ.attrs.update(provenance(scene_file=scene.path, stage="analysis"))
    path = write_dataset(summ, out / "analysis.nc")
    figs = lattice_figures(ds, summ, out / "figures") if a.figures else []
    _log(eq7_report(summ, calibration), quiet)
    if "p_plus" in summ:
        _log(f"events: P+ = {float(summ.p_plus):.4f} ± {float(summ.p_plus_err):.4f}, "
             f"sd of local s2 = {float(summ.local_s2_sd):.3g} T/sqrt(A), same-site memory "
             f"{float(summ.same_site_memory):+.3f}", quiet)
    return path, summ, figs


# ------------------------------------------------------------------------------------- the whole
def run(scene, out: str | Path | None = None, *, progress: bool = True, quiet: bool = False,
        calibration_fn=None) -> dict:
    """Run every stage the scene has; returns {name: path} of what was written.

    ``calibration_fn(scene, out) -> Path`` replaces :func:`stage_calibrate` (tests use a precomputed
    calibration file).
    """
    t0 = time.perf_counter()
    out = Path(out if out is not None else scene.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    cal = None
    if scene.calibrate is not None:
        fn = calibration_fn or (lambda s, o: stage_calibrate(s, o, progress=progress, quiet=quiet))
        cal = written["calibration"] = Path(fn(scene, out))
    if scene.lattice_table is not None:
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
