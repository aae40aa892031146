"""The T1 strain steps checked against Surface Evolver (issue #14).

    mesofoam study evolver-t1 --bubbles 150 --t1s 24 --seed 1 --out out/evolver-t1

A creep run (``mesofoam.calibrate.creep.creep``) of a relaxed Voronoi foam at imposed stress σ is
stopped after K single T1s (alone in their event: no cascade, not after a T2, nothing swapped back,
and the run's foam after the event differs from the one before by exactly that neighbour swap). For
each of them, two states at the SAME box strain γ_pre (U2 = γ x1):

* before: the run's equilibrium just before the T1 (σ12 = σ);
* after: that equilibrium with the T1 done (``topology.t1``, new film 1.5 l_c), relaxed at fixed strain
  γ_pre and fixed topology (``equilibrium.solve``, mode "strain", tol 1e-12).

Both are written as Evolver datafiles (``write_datafile``: STRING, TORUS_FILLED, QUADRATIC,
circular-arc length and area methods, so the films are exact arcs; PERIODS fixed, so Evolver keeps the
strain) and relaxed by ``evolver-nox-d`` with :data:`EVOLVER_COMMANDS`: conjugate-gradient ``g`` steps
until the energy stalls, then Newton (``hessian_seek``, then ``hessian``), with no ``t1_edgeswap``:
Evolver changes no topology. Evolver starts from states that are not ours: the before state with
every vertex displaced by seeded noise of ``jitter`` (1e-3 sqrt<A>), the after state straight from the
T1 (unrelaxed, new film 1.5 l_c). Evolver's σ12 is Eq. 5 evaluated on its dump: the arcs through
Evolver's own vertices and midpoints (not its pressures), σ12 = (T/A) Σ ∫ t1 t2 dl (the pressure term
is isotropic). Checked per state: Evolver kept every film between the same two bodies, reversed no
film, has no negative Hessian eigenvalue (``eigenprobe``; ``ritz`` gives the lowest one past the two
translations), and its arcs' curvatures equal its pressure jumps. During the relaxation Evolver keeps vertex 1 fixed: the two
translations of the torus are zero modes that make its Hessian singular, and with them free its Newton
steps once stalled at a vertex force of 1e-5 (Δσ off by 2e-6 relative) while the energy agreed to 6e-15.

Compared: σ_before, σ_after and Δσ = σ_after − σ_before from both codes, and δγ_implied = −Δσ/G
(G = ``shear_modulus`` of the after state at γ_pre) against the δγ the run recorded at imposed stress
(the exact nonlinear jump; δγ_trapezoid = −2Δσ/(G_after(γ_pre) + G_post(γ_post)) takes the modulus'
change along the jump into account to second order).

Units: T = 1, <A>_0 = 1; lengths sqrt<A>_0, stress T/sqrt<A>_0, time 1/(κT).
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mesofoam.calibrate.creep import creep
from mesofoam.calibrate.foam.arcs import arc_geometry, stress_integrals
from mesofoam.calibrate.foam.equilibrium import INERTIA_MAX_UNKNOWNS, is_stable, shear_modulus, solve
from mesofoam.calibrate.foam.evolver_io import read_evolver, write_datafile
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.geometry import energy, film_curvatures, stress_tensor
from mesofoam.calibrate.foam.network import Foam
from mesofoam.calibrate.foam.topology import t1
from mesofoam.core.errors import MesofoamError

EVOLVER = "evolver-nox-d"
#: imposed stress of the default run, T/sqrt<A>_0: 0.25 σ_y with σ_y = 0.23-0.24 (docs/creep.md)
DEFAULT_STRESS = 0.06

#: Evolver commands: relax at fixed PERIODS without T1s, then report (read by ``read "mf_relax.cmd"``)
EVOLVER_COMMANDS = r"""// mesofoam study evolver-t1: relax at fixed periods (fixed box strain), no topological change.
// Vertex 1 is pinned (the torus' two translations, zero modes, make Evolver's Hessian singular and its
// Newton steps stall at vertex forces ~1e-5); mf_unpin frees it before the dump.
// Conjugate-gradient g steps until 50 steps change the energy by less than 1e-11 of it, then Newton:
// hessian_seek until the energy stops changing (1e-15), then three plain hessian steps.
mf_relax := {
   local eold, enew, kk;
   quiet on;
   fix vertex[1];
   conj_grad on;
   enew := total_energy; kk := 0;
   do { eold := enew; g 50; enew := total_energy; kk += 1 } while (abs(eold - enew) > 1e-11*enew and kk < 200);
   mf_gsteps := 50*kk;
   kk := 0;
   do { eold := enew; hessian_seek; enew := total_energy; kk += 1 } while (abs(eold - enew) > 1e-15*enew and kk < 20);
   mf_seeks := kk;
   hessian; hessian; hessian;
   quiet off;
   printf "MF ENERGY %.17g\n", total_energy;
   printf "MF STEPS %d %d\n", mf_gsteps, mf_seeks;
   printf "MF MAXDA %.6e\n", max(body, abs(volume-target));
   printf "MF COUNTS %d %d %d\n", vertex_count, edge_count, body_count;
}
mf_unpin := { unfix vertex[1] }
"""
#: Hessian eigenvalues below this count as negative (the two translations sit at |λ| < 1e-9, the softest
#: genuine mode of these foams at ~1e-2)
EIGEN_NEGATIVE = -1e-7


@dataclass
class Capture:
    """One single T1 of the run: the equilibrium before, the run's equilibrium after, its record."""

    pre: Foam
    post: Foam
    record: object  # coarsen.T1Record
    index: int  # position in run.t1s


class _Enough(Exception):
    pass


def _pairs(foam: Foam) -> set:
    """Neighbour pairs of bubble labels (one per film)."""
    return {frozenset(p) for p in foam.bubble_id[foam.edge_bubbles()].tolist()}


def capture_t1s(bubbles: int, seed: int, sigma: float, count: int, lc: float = 0.05, log=None):
    """Creep a relaxed Voronoi foam at σ12 = ``sigma`` and keep its first ``count`` single T1s.

    Returns (captures, skipped): ``skipped`` counts the T1 events left out, by reason.
    """
    foam = voronoi_foam(bubbles, seed, areas="voronoi")
    caps: list[Capture] = []
    skipped = {"not_single": 0, "swapped_back": 0, "other_topology": 0}
    last = {}

    def hook(run):
        kind = run.series[-1].kind
        if kind == "t1" and last:
            new = run.t1s[last["n_t1"]:]
            if len(new) != 1 or new[0].group_size != 1 or new[0].after_t2:
                skipped["not_single"] += 1
            elif run.records.reverted != last["reverted"]:
                skipped["swapped_back"] += 1
            else:
                rec, pre = new[0], last["foam"]
                gained, lost = _pairs(run.foam) - _pairs(pre), _pairs(pre) - _pairs(run.foam)
                if lost != {frozenset(rec.bubble_ids[:2])} or gained != {frozenset(rec.bubble_ids[2:])}:
                    skipped["other_topology"] += 1
                else:
                    caps.append(Capture(pre, run.foam.copy(), rec, len(run.t1s) - 1))
                    if log:
                        log(f"T1 {len(caps)}/{count} at t = {rec.time:.4f} ({run.foam.n_bubbles} bubbles, "
                            f"delta_gamma = {rec.delta_gamma:+.3e})")
                    if len(caps) >= count:
                        raise _Enough
        elif kind == "t2" and len(run.t1s) > last.get("n_t1", 0):
            skipped["not_single"] += 1
        last.update(foam=run.foam.copy(), n_t1=len(run.t1s), reverted=run.records.reverted)

    try:
        creep(foam, sigma, max(3, bubbles // 5), lc=lc, progress=hook)
    except _Enough:
        pass
    return caps, skipped


def t1_after(pre: Foam, record, lc: float = 0.05) -> Foam:
    """``pre`` with the recorded T1 done (films between the two losing bubbles swapped), unrelaxed."""
    index = {int(b): i for i, b in enumerate(pre.bubble_id)}
    a, b = index[record.bubble_ids[0]], index[record.bubble_ids[1]]
    eb = pre.edge_bubbles()
    film = np.flatnonzero(((eb[:, 0] == a) & (eb[:, 1] == b)) | ((eb[:, 0] == b) & (eb[:, 1] == a)))
    if len(film) != 1:
        raise ValueError(f"bubbles {record.bubble_ids[:2]} share {len(film)} films, not 1")
    after = pre.copy()
    t1(after, int(film[0]), 1.5 * lc)
    return after


def _reversed_films(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.sum(np.einsum("ij,ij->i", a, b) <= 0))


def _circle_curvatures(chords: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """Signed curvature (> 0: bulging right of the chord) of the circle through 0, ``mid``, ``chords``."""
    cross = mid[:, 0] * chords[:, 1] - mid[:, 1] * chords[:, 0]
    return 2 * cross / (np.linalg.norm(mid, axis=1) * np.linalg.norm(chords - mid, axis=1)
                        * np.linalg.norm(chords, axis=1))


@dataclass
class EvolverState:
    """A foam relaxed by Evolver, measured from its dump (units T = 1, sqrt<A>)."""

    sigma12: float  # Eq. 5 on the arcs through Evolver's vertices and midpoints
    sigma12_pressures: float  # the same with arcs of curvature Δp from Evolver's pressures
    energy: float  # Evolver's total_energy (its circular-arc lengths)
    max_force: float  # largest |Σ t| at a vertex, arcs through Evolver's midpoints
    max_area_error: float  # Evolver's max |volume − target|
    curvature_mismatch: float  # max |κ through the midpoint − Δp| over films
    negative_eigenvalues: int  # Hessian eigenvalues < EIGEN_NEGATIVE (eigenprobe)
    lowest_eigenvalue: float  # the lowest past the two translations (ritz, vertex 1 free again)
    topology_kept: bool  # every edge between the same two bodies, same counts
    reversed_films: int  # films whose chord turned by more than 90° from the start
    gsteps: int
    newton_steps: int
    wall_time: float
    foam: Foam


def relax_in_evolver(foam: Foam, folder: Path, name: str, evolver: str = EVOLVER,
                     timeout: float = 600.0) -> EvolverState:
    """Write ``foam`` as ``folder/name.fe``, relax it in Evolver at its box strain (no T1s), read the dump."""
    start = foam.copy()
    start.bubble_id = np.arange(1, foam.n_bubbles + 1)  # Evolver body k is bubble k − 1
    fe = write_datafile(start, folder / f"{name}.fe")
    cmd = folder / "mf_relax.cmd"
    cmd.write_text(EVOLVER_COMMANDS)
    dmp = folder / f"{name}.dmp"
    stdin = "\n".join([f'read "{cmd.name}"', "mf_relax", "mf_unpin", f"eigenprobe {EIGEN_NEGATIVE!r}",
                       "ritz(-0.01, 3)", f'dump "{dmp.name}"', "q", "q"]) + "\n"
    t0 = time.perf_counter()
    out = subprocess.run([evolver, "-x", fe.name], input=stdin, capture_output=True, text=True,
                         timeout=timeout, cwd=folder).stdout
    wall = time.perf_counter() - t0
    (folder / f"{name}.log").write_text(out)

    def grab(pattern, cast=float):
        m = re.search(pattern, out, re.M)
        if m is None:
            raise MesofoamError(f"Evolver on {fe}: no '{pattern}' in its output (see {name}.log)")
        return [cast(x) for x in m.groups()]

    (e_ev,) = grab(r"^MF ENERGY (\S+)")
    gsteps, seeks = grab(r"^MF STEPS (\d+) (\d+)", int)
    (maxda,) = grab(r"^MF MAXDA (\S+)")
    (neg,) = grab(r"Eigencounts:\s+(\d+) <", int)
    ritz = [float(x) for x in re.findall(r"^\s*\d+\.\s+([-+0-9.eE]+)\s*$", out, re.M)]
    ef = read_evolver(dmp)
    f = ef.foam
    chords = f.chords()
    geo = arc_geometry(chords, _circle_curvatures(chords, ef.midpoint))
    force = np.zeros((f.n_vertices, 2))
    np.add.at(force, f.edges[:, 0], geo.t_tail)
    np.add.at(force, f.edges[:, 1], geo.t_head)
    # topology: Evolver edge k (datafile film k − 1) still between the same two bodies
    same = (f.n_vertices, f.n_films, f.n_bubbles) == (start.n_vertices, start.n_films, start.n_bubbles)
    if same:
        body_pairs = f.bubble_id[f.edge_bubbles()]
        want = start.bubble_id[start.edge_bubbles()][ef.film_id - 1]
        same = bool(np.all(np.sort(body_pairs, axis=1) == np.sort(want, axis=1)))
    rev = _reversed_films(chords, start.chords()[ef.film_id - 1]) if same else -1
    return EvolverState(
        sigma12=float(stress_integrals(geo).sum(axis=0)[0, 1] / f.box.area),
        sigma12_pressures=float(stress_tensor(f)[0, 1]), energy=e_ev, max_force=float(np.abs(force).max()),
        max_area_error=maxda, curvature_mismatch=float(np.abs(2 * np.sin(geo.beta) / geo.L - film_curvatures(f)).max()),
        negative_eigenvalues=neg, lowest_eigenvalue=sorted(ritz)[2] if len(ritz) == 3 else math.nan,
        topology_kept=same, reversed_films=rev, gsteps=gsteps, newton_steps=seeks, wall_time=wall, foam=f)


def _jitter(foam: Foam, amplitude: float, seed: int) -> Foam:
    f = foam.copy()
    f.pos = f.pos + amplitude * np.random.default_rng(seed).standard_normal(f.pos.shape)
    return f


def check_one(cap: Capture, folder: Path, k: int, jitter: float = 1e-3, lc: float = 0.05,
              evolver: str = EVOLVER) -> dict:
    """Both codes on one T1 (see the module docstring): one row of the result."""
    pre, rec = cap.pre, cap.record
    raw = t1_after(pre, rec, lc)
    after = raw.copy()
    info = solve(after, "strain", tol=1e-12, raise_on_fail=False)
    small = 2 * after.n_vertices + after.n_bubbles <= INERTIA_MAX_UNKNOWNS
    s_pre, s_aft = float(stress_tensor(pre)[0, 1]), float(stress_tensor(after)[0, 1])
    G, G_post = shear_modulus(after), shear_modulus(cap.post)
    ev_pre = relax_in_evolver(_jitter(pre, jitter, k), folder, f"t1_{k:03d}_before", evolver)
    ev_aft = relax_in_evolver(raw, folder, f"t1_{k:03d}_after", evolver)
    d_mf, d_ev = s_aft - s_pre, ev_aft.sigma12 - ev_pre.sigma12
    dg_lin, dg_trap = -d_ev / G, -2 * d_ev / (G + G_post)
    rel = lambda a, b: abs(a - b) / abs(b)  # noqa: E731
    return dict(
        t1_index=cap.index, time=rec.time, bubbles=pre.n_bubbles, box_strain=pre.box.gamma,
        lambda_=rec.length, alpha=rec.alpha,
        sigma_before_mesofoam=s_pre, sigma_before_evolver=ev_pre.sigma12,
        sigma_after_mesofoam=s_aft, sigma_after_evolver=ev_aft.sigma12,
        dsigma_mesofoam=d_mf, dsigma_evolver=d_ev, rel_diff_dsigma=rel(d_ev, d_mf),
        rel_diff_sigma_before=rel(ev_pre.sigma12, s_pre), rel_diff_sigma_after=rel(ev_aft.sigma12, s_aft),
        sigma_pressure_arcs_diff=max(abs(ev_pre.sigma12_pressures - ev_pre.sigma12),
                                     abs(ev_aft.sigma12_pressures - ev_aft.sigma12)),
        shear_modulus=G, shear_modulus_before=rec.shear_modulus, shear_modulus_post=G_post,
        delta_gamma_implied=dg_lin, delta_gamma_trapezoid=dg_trap, delta_gamma_recorded=rec.delta_gamma,
        rel_diff_delta_gamma=rel(dg_lin, rec.delta_gamma), rel_diff_delta_gamma_trapezoid=rel(dg_trap, rec.delta_gamma),
        rel_diff_energy_before=rel(ev_pre.energy, energy(pre)), rel_diff_energy_after=rel(ev_aft.energy, energy(after)),
        mesofoam_converged=int(info.converged), mesofoam_reversed_films=_reversed_films(after.chords(), raw.chords()),
        mesofoam_stable=int(is_stable(after)) if small else -1,
        **{f"evolver_{key}_{s}": getattr(st, key) for s, st in (("before", ev_pre), ("after", ev_aft))
           for key in ("max_force", "max_area_error", "curvature_mismatch", "negative_eigenvalues",
                       "lowest_eigenvalue", "reversed_films", "gsteps", "newton_steps", "wall_time")},
        evolver_topology_kept=int(ev_pre.topology_kept and ev_aft.topology_kept),
    )


#: (units, long name) of every variable of the Dataset
VARIABLES = {
    "t1_index": ("1", "index of the T1 in the creep run's T1 table"),
    "time": ("1/(kappa T)", "coarsening time of the T1"),
    "bubbles": ("1", "bubbles in the foam"),
    "box_strain": ("1", "box strain gamma_pre of both states (U2 = gamma x1, after any re-map)"),
    "lambda_": ("sqrt(<A>_0)", "length of the new film after the run's relaxation at imposed stress"),
    "alpha": ("rad", "angle of the new film from x1"),
    "sigma_before_mesofoam": ("T/sqrt(<A>_0)", "sigma12 of the run's equilibrium just before the T1"),
    "sigma_before_evolver": ("T/sqrt(<A>_0)", "sigma12 (Eq. 5, arcs through Evolver's midpoints) of the before state relaxed by Evolver"),
    "sigma_after_mesofoam": ("T/sqrt(<A>_0)", "sigma12 after the T1, relaxed by mesofoam at fixed strain gamma_pre"),
    "sigma_after_evolver": ("T/sqrt(<A>_0)", "sigma12 after the T1, relaxed by Evolver at fixed strain gamma_pre"),
    "dsigma_mesofoam": ("T/sqrt(<A>_0)", "stress jump of the T1 at fixed strain, mesofoam"),
    "dsigma_evolver": ("T/sqrt(<A>_0)", "stress jump of the T1 at fixed strain, Evolver"),
    "rel_diff_dsigma": ("1", "|dsigma_evolver - dsigma_mesofoam| / |dsigma_mesofoam|"),
    "rel_diff_sigma_before": ("1", "|sigma_before_evolver - sigma_before_mesofoam| / |sigma_before_mesofoam|"),
    "rel_diff_sigma_after": ("1", "|sigma_after_evolver - sigma_after_mesofoam| / |sigma_after_mesofoam|"),
    "sigma_pressure_arcs_diff": ("T/sqrt(<A>_0)", "largest |Evolver sigma12 from arcs of its pressures - from arcs through its midpoints| of the two states"),
    "shear_modulus": ("T/sqrt(<A>_0)", "tangent shear modulus G of the after state at gamma_pre"),
    "shear_modulus_before": ("T/sqrt(<A>_0)", "tangent G just before the T1 (the run's record)"),
    "shear_modulus_post": ("T/sqrt(<A>_0)", "tangent G of the run's equilibrium after the T1 at imposed stress"),
    "delta_gamma_implied": ("1", "-dsigma_evolver / shear_modulus"),
    "delta_gamma_trapezoid": ("1", "-2 dsigma_evolver / (shear_modulus + shear_modulus_post)"),
    "delta_gamma_recorded": ("1", "strain jump of the T1 at imposed stress recorded by the creep run"),
    "rel_diff_delta_gamma": ("1", "|delta_gamma_implied - delta_gamma_recorded| / |delta_gamma_recorded|"),
    "rel_diff_delta_gamma_trapezoid": ("1", "|delta_gamma_trapezoid - delta_gamma_recorded| / |delta_gamma_recorded|"),
    "rel_diff_energy_before": ("1", "relative difference of the total film length, Evolver against mesofoam, before"),
    "rel_diff_energy_after": ("1", "relative difference of the total film length, Evolver against mesofoam, after"),
    "mesofoam_converged": ("1", "1 if mesofoam's fixed-strain solve of the after state reached 1e-12"),
    "mesofoam_reversed_films": ("1", "films of the after state whose chord reversed during mesofoam's relaxation"),
    "mesofoam_stable": ("1", "1 if mesofoam's after state is a minimum (KKT inertia), -1 if not checked"),
    "evolver_topology_kept": ("1", "1 if Evolver kept every film between the same two bodies in both states"),
}
for _s in ("before", "after"):
    VARIABLES.update({
        f"evolver_max_force_{_s}": ("T", f"largest vertex force of Evolver's relaxed {_s} state (arcs through its midpoints)"),
        f"evolver_max_area_error_{_s}": ("<A>_0", f"Evolver's largest |area - target|, {_s}"),
        f"evolver_curvature_mismatch_{_s}": ("1/sqrt(<A>_0)", f"largest |curvature through the midpoint - pressure jump| over films, {_s}"),
        f"evolver_negative_eigenvalues_{_s}": ("1", f"Evolver Hessian eigenvalues below {EIGEN_NEGATIVE:g}, {_s}"),
        f"evolver_lowest_eigenvalue_{_s}": ("T/<A>_0", f"lowest Evolver Hessian eigenvalue past the translations past the two translations, {_s}"),
        f"evolver_reversed_films_{_s}": ("1", f"films whose chord reversed in Evolver's relaxation, {_s}"),
        f"evolver_gsteps_{_s}": ("1", f"Evolver conjugate-gradient g steps, {_s}"),
        f"evolver_newton_steps_{_s}": ("1", f"Evolver hessian_seek steps, {_s}"),
        f"evolver_wall_time_{_s}": ("s", f"Evolver wall time, {_s}"),
    })


def run_check(bubbles: int = 150, t1s: int = 24, seed: int = 1, sigma: float = DEFAULT_STRESS, *,
              lc: float = 0.05, jitter: float = 1e-3, folder=None, log=None, evolver: str = EVOLVER) -> xr.Dataset:
    """The check of the module docstring on ``t1s`` single T1s of one creep run; one row per T1.

    ``folder`` keeps Evolver's datafiles, dumps and logs (a temporary folder if None).
    """
    exe = shutil.which(evolver)
    if exe is None:
        raise MesofoamError(f"{evolver} not found: install Surface Evolver (Debian package evolver-nox, "
                            ".ci/install-evolver)")
    version = subprocess.run([exe, "-x"], input="q\nq\n", capture_output=True, text=True, timeout=60).stdout
    version = (re.findall(r"Surface Evolver Version[^\n]*", version) or ["unknown"])[0].strip()
    t0 = time.perf_counter()
    caps, skipped = capture_t1s(bubbles, seed, sigma, t1s, lc, log)
    t_creep = time.perf_counter() - t0
    if log:
        log(f"creep: {len(caps)} single T1s in {t_creep:.1f} s; Evolver on each")
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(tmp) if folder is None else Path(folder)
        where.mkdir(parents=True, exist_ok=True)
        rows = []
        for k, cap in enumerate(caps):
            rows.append(check_one(cap, where, k, jitter, lc, exe))
            r = rows[-1]
            if log:
                log(f"T1 {k + 1}/{len(caps)}: dsigma {r['dsigma_mesofoam']:+.6e} (mesofoam), "
                    f"{r['dsigma_evolver']:+.6e} (Evolver), rel. diff {r['rel_diff_dsigma']:.1e}; Evolver "
                    f"{r['evolver_wall_time_before'] + r['evolver_wall_time_after']:.1f} s")
    data = {name: ("t1", np.array([r[name] for r in rows]), {"units": u, "long_name": ln})
            for name, (u, ln) in VARIABLES.items()}
    attrs = dict(bubbles=bubbles, seed=seed, imposed_stress=sigma, lc=lc, jitter=jitter, evolver=version,
                 creep_wall_time=t_creep, evolver_commands=EVOLVER_COMMANDS,
                 **{f"skipped_{k}": v for k, v in skipped.items()})
    return xr.Dataset(data, attrs=attrs)


def summary(ds: xr.Dataset) -> dict:
    """Max and median of the relative differences (plain floats)."""
    out = {}
    for v in ("rel_diff_dsigma", "rel_diff_sigma_before", "rel_diff_sigma_after", "rel_diff_delta_gamma",
              "rel_diff_delta_gamma_trapezoid"):
        x = ds[v].values
        out[v] = (float(np.max(x)), float(np.median(x))) if x.size else (math.nan, math.nan)
    return out


def table(ds: xr.Dataset) -> str:
    """Markdown: one row per T1, then the max and median relative differences."""
    head = ("| # | t | N | σ before: mesofoam | Evolver | σ after (γ_pre): mesofoam | Evolver | Δσ mesofoam "
            "| Δσ Evolver | rel. diff Δσ | G | δγ = −Δσ/G | δγ recorded | rel. diff | trapezoid rel. diff "
            "| Evolver s |")
    lines = [head, "|" + " ---: |" * head.count(" | ") + " ---: |"]
    for i in range(ds.sizes.get("t1", 0)):
        r = {k: ds[k].values[i] for k in ds.data_vars}
        lines.append(
            f"| {int(r['t1_index'])} | {r['time']:.4f} | {int(r['bubbles'])} | {r['sigma_before_mesofoam']:.10f} "
            f"| {r['sigma_before_evolver']:.10f} | {r['sigma_after_mesofoam']:.10f} | {r['sigma_after_evolver']:.10f} "
            f"| {r['dsigma_mesofoam']:+.9e} | {r['dsigma_evolver']:+.9e} | {r['rel_diff_dsigma']:.1e} "
            f"| {r['shear_modulus']:.4f} | {r['delta_gamma_implied']:+.5e} | {r['delta_gamma_recorded']:+.5e} "
            f"| {r['rel_diff_delta_gamma']:.1e} | {r['rel_diff_delta_gamma_trapezoid']:.1e} "
            f"| {r['evolver_wall_time_before'] + r['evolver_wall_time_after']:.1f} |")
    s = summary(ds)
    lines += ["", "| relative difference | max | median |", "| --- | ---: | ---: |"]
    names = {"rel_diff_dsigma": "Δσ, Evolver vs mesofoam", "rel_diff_sigma_before": "σ before",
             "rel_diff_sigma_after": "σ after", "rel_diff_delta_gamma": "δγ = −Δσ/G vs recorded δγ",
             "rel_diff_delta_gamma_trapezoid": "δγ trapezoid vs recorded δγ"}
    lines += [f"| {names[k]} | {mx:.1e} | {md:.1e} |" for k, (mx, md) in s.items()]
    checks = (f"Evolver kept the topology in {int(ds.evolver_topology_kept.sum())}/{ds.sizes['t1']} T1s; "
              f"negative Hessian eigenvalues: {int(ds.evolver_negative_eigenvalues_before.sum() + ds.evolver_negative_eigenvalues_after.sum())}; "
              f"largest Evolver vertex force {float(max(ds.evolver_max_force_before.max(), ds.evolver_max_force_after.max())):.1e}; "
              f"lowest Evolver Hessian eigenvalue past the translations {float(min(ds.evolver_lowest_eigenvalue_before.min(), ds.evolver_lowest_eigenvalue_after.min())):.3g}"
              if ds.sizes.get("t1", 0) else "no T1s")
    return "\n".join(lines + ["", checks, ""])
