"""``mesofoam foam generate|relax|creep|shear|draw|animate``: bubble-scale foams (Evolver datafiles in,
Datasets out; pictures and movies of them)."""
from __future__ import annotations

import math
from pathlib import Path

from ..core.errors import InputError, YieldError
from ._args import add_checkpoint_options, finite, interrupted_message, make_control, whole


def register(sub):
    p = sub.add_parser("foam", help="bubble-scale foams: generate, relax, creep, shear, draw, animate")
    fs = p.add_subparsers(dest="foam_command", metavar="ACTION", parser_class=type(p))
    g = fs.add_parser("generate", help="write a periodic Voronoi foam or honeycomb as an Evolver datafile")
    g.add_argument("--bubbles", type=whole(10, 1_000_000, "--bubbles"), default=100, help="number of bubbles (10 to 1e6)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--areas", choices=["equal", "voronoi", "polydisperse"], default="equal")
    g.add_argument("--polydispersity", type=finite, default=0.0, help="std(A)/<A> (polydisperse only)")
    g.add_argument("--honeycomb", action="store_true", help="a regular honeycomb instead (bubbles = nx*nx)")
    g.add_argument("--out", required=True, help="output datafile (.fe)")
    g.set_defaults(func=_generate)
    r = fs.add_parser("relax", help="relax a datafile or dump to exact equilibrium and write a Dataset")
    r.add_argument("file", help="Evolver datafile (.fe) or dump (.dmp)")
    m = r.add_mutually_exclusive_group()
    m.add_argument("--strain", type=finite, default=None, help="imposed box shear strain gamma")
    m.add_argument("--stress", type=finite, default=None, help="imposed shear stress sigma12 (T/sqrt<A>)")
    r.add_argument("--lc", type=finite, default=0.05, help="T1 length threshold (sqrt<A>), default 0.05")
    r.add_argument("--tol", type=finite, default=1e-12, help="residual tolerance, default 1e-12")
    r.add_argument("--out", required=True, help="output netCDF file")
    r.set_defaults(func=_relax)
    c = fs.add_parser("creep", help="coarsen a foam at imposed shear stress (creep) and write the T1 table")
    c.add_argument("file", help="Evolver datafile (.fe) or dump (.dmp); <A> = 1 sets the units")
    s = c.add_mutually_exclusive_group(required=True)
    s.add_argument("--stress", type=finite, default=None, help="imposed shear stress sigma12 (T/sqrt<A>)")
    s.add_argument("--stress-fraction", type=finite, default=None,
                   help="imposed stress as a fraction of the yield stress (measured by a strain ramp first)")
    c.add_argument("--yield-stress", type=finite, default=None,
                   help="use this sigma_y with --stress-fraction instead of measuring it")
    c.add_argument("--until-bubbles", type=int, required=True, help="stop when this many bubbles remain")
    c.add_argument("--lc", type=finite, default=0.05, help="T1 length threshold (sqrt<A>), default 0.05")
    c.add_argument("--t2-area", type=finite, default=1e-3, help="T2 area threshold (<A>), default 1e-3")
    c.add_argument("--out", required=True, help="output netCDF file")
    add_checkpoint_options(c, "coarsening steps and events")
    add_frame_options(c)
    c.set_defaults(func=_creep)
    h = fs.add_parser("shear", help="quasistatic strain ramp: stress-strain curve, G and sigma_y")
    h.add_argument("file", help="Evolver datafile (.fe) or dump (.dmp)")
    h.add_argument("--max-strain", type=finite, required=True, help="strain to shear to (sign = direction)")
    h.add_argument("--step", type=finite, default=0.01, help="strain step, default 0.01")
    h.add_argument("--lc", type=finite, default=0.05, help="T1 length threshold (sqrt<A>), default 0.05")
    h.add_argument("--out", required=True, help="output netCDF file")
    h.set_defaults(func=_shear)
    register_drawing(fs)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _generate(args) -> int:
    what = "a honeycomb" if args.honeycomb else f"a periodic Voronoi foam ({args.areas} areas, seed {args.seed})"
    print(f"generate: {what} of about {args.bubbles} bubbles", flush=True)
    from ..calibrate.foam.evolver_io import write_datafile
    from ..calibrate.foam.generate import honeycomb, voronoi_foam

    if args.honeycomb:
        n = int(round(math.sqrt(args.bubbles)))
        n += n % 2
        foam = honeycomb(n, n)
    else:
        if args.areas != "polydisperse" and args.polydispersity:
            raise InputError("--polydispersity is only allowed with --areas polydisperse")
        if not 0 <= args.polydispersity <= 10:
            raise InputError(f"--polydispersity must be between 0 and 10, got {args.polydispersity}")
        foam = voronoi_foam(args.bubbles, args.seed, areas=args.areas, polydispersity=args.polydispersity)
    write_datafile(foam, args.out)
    print(f"wrote {foam.n_bubbles} bubbles to {args.out}")
    return 0


def load_foam(path):
    """Read an Evolver datafile or dump (by content), with one-line errors."""
    from ..calibrate.foam.evolver_io import read_evolver

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such foam file: {path} (expected an Evolver datafile .fe or dump .dmp)")
    return read_evolver(path).foam


def _relax(args) -> int:
    if not 0 < args.lc < 1:
        raise InputError(f"--lc must be between 0 and 1 (units sqrt<A>), got {args.lc}")
    if not 0 < args.tol < 1e-3:
        raise InputError(f"--tol must be between 0 and 1e-3, got {args.tol}")
    foam = load_foam(args.file)
    mode, sigma = "strain", 0.0
    if args.strain is not None:
        foam.box.gamma = args.strain
    if args.stress is not None:
        mode, sigma = "stress", args.stress
    print(f"relax {args.file}: {foam.n_bubbles} bubbles at imposed {mode}"
          f" {sigma if mode == 'stress' else foam.box.gamma:g}", flush=True)

    from ..calibrate.foam.dataset import foam_attrs, foam_variables
    from ..calibrate.foam.relax import relax
    from ..core.errors import ConvergenceError
    from ..core.io import provenance, write_variables

    try:
        res = relax(foam, mode=mode, sigma=sigma, lc=args.lc, tol=args.tol)
    except ConvergenceError as exc:
        if mode == "stress":
            raise YieldError(f"no quasistatic state at imposed stress {sigma}: {exc}; "
                             "the stress must stay below the foam's yield stress") from None
        raise
    out = foam_variables(foam)
    write_variables(args.out, out, foam_attrs(foam, **provenance(
        source=str(args.file), mode=mode, imposed_stress=sigma, t1_count=len(res.t1s), lc=args.lc, tol=args.tol)))
    print(f"relaxed {foam.n_bubbles} bubbles ({len(res.t1s)} T1s): E/N = {float(out['energy'][1]) / foam.n_bubbles:.10f}, "
          f"sigma12 = {float(out['stress'][1][0, 1]):.3e}; wrote {args.out}")
    return 0


def _check_lc(lc):
    if not 0 < lc < 1:
        raise InputError(f"--lc must be between 0 and 1 (units sqrt<A>), got {lc}")


def _yield_stress(foam, lc):
    from ..calibrate.shear import strain_ramp
    from ..core import progress as P

    P.say("measuring the yield stress: strain ramp to 1.0")
    res = strain_ramp(foam.copy(), 1.0, 0.02, lc=lc)
    P.say(f"sigma_y = {res.sigma_y:.4g} T/sqrt<A> (G = {res.G:.4g})")
    return res.sigma_y


def _creep(args) -> int:
    _check_lc(args.lc)
    if not 0 < args.t2_area < 0.5:
        raise InputError(f"--t2-area must be between 0 and 0.5 (units <A>), got {args.t2_area}")
    foam = load_foam(args.file)
    if not 3 <= args.until_bubbles < foam.n_bubbles:
        raise InputError(f"--until-bubbles must be between 3 and {foam.n_bubbles - 1} "
                         f"(the foam has {foam.n_bubbles}), got {args.until_bubbles}")
    print(f"creep {args.file}: {foam.n_bubbles} bubbles until {args.until_bubbles}", flush=True)
    from ..calibrate.config import run_bytes
    from ..core.resources import check_memory

    check_memory(run_bytes(foam.n_bubbles), f"a creep run of {foam.n_bubbles} bubbles")
    from ..calibrate.creep import check_state, checkpoint_types, creep, creep_dataset, t1_statistics
    from ..core.io import provenance, write_dataset
    from ..core import progress as P
    from ..core.checkpoint import fingerprint, interrupts

    control = make_control(args, "foam creep", fingerprint(
        Path(args.file).read_bytes(), args.stress, args.stress_fraction, args.yield_stress,
        args.until_bubbles, args.lc, args.t2_area), types=checkpoint_types(), expect=check_state)
    saved = control.load()
    effects = creep_effects(args, saved)
    sigma_y = args.yield_stress
    if saved is not None:
        sigma_y = saved["sigma_y"]
        P.say(f"resuming from {args.checkpoint} ({len(saved['run'].series) - 1} steps and events done)")
    if args.stress_fraction is not None:
        if not -1 < args.stress_fraction < 1:
            raise InputError(f"--stress-fraction must be between -1 and 1 (creep needs |sigma| < sigma_y), "
                             f"got {args.stress_fraction}")
        if sigma_y is None:
            sigma_y = _yield_stress(foam, args.lc)
        elif not sigma_y > 0:
            raise InputError(f"--yield-stress must be > 0, got {sigma_y}")
        sigma = args.stress_fraction * sigma_y
    else:
        if sigma_y is not None:
            raise InputError("--yield-stress is only used with --stress-fraction")
        sigma = args.stress

    start = saved["run"].series[0].bubbles if saved is not None else foam.n_bubbles
    with P.bar(f"creep at sigma = {sigma:.4g}", start - args.until_bubbles, "bubbles lost") as bar:
        def progress(run):
            bar.update(start - run.foam.n_bubbles - bar.n)
            bar.set_postfix_str(f"t = {run.time:.4g}, strain = {run.strain:+.4f}, {len(run.t1s)} T1s, "
                                f"{len(run.t2s)} T2s", refresh=False)

        with interrupts(control):
            run = creep(foam, sigma, args.until_bubbles, lc=args.lc, a_min=args.t2_area, progress=progress,
                        control=control, resume=None if saved is None else saved["run"], effects=effects,
                        extra={"sigma_y": sigma_y})
    complete = int(run.foam.n_bubbles <= args.until_bubbles)
    ds = creep_dataset(run, **provenance(source=str(args.file), imposed_stress=sigma,
                                         yield_stress=float("nan") if sigma_y is None else sigma_y,
                                         command="foam creep"), complete=complete)
    if control.resumed_from is not None:
        ds.attrs["resumed_from_steps"] = control.resumed_from
    write_dataset(ds, args.out)
    if not complete:
        interrupted_message(f"{len(run.series) - 1} steps and events ({run.foam.n_bubbles} bubbles, "
                            f"until {args.until_bubbles})", args.out, control)
        return 130
    st = t1_statistics(ds)
    print(f"{ds.sizes['t1']} T1s, {ds.sizes['t2']} T2s over t = {float(ds.time[-1]):.4g}, strain "
          f"{float(ds.strain[-1] - ds.strain[0]):+.4f}; delta_gamma = ({st['slope']:.4g} +- {st['slope_err']:.2g})"
          f" lambda sin 2alpha; wrote {args.out}")
    return 0


def _shear(args) -> int:
    _check_lc(args.lc)
    if not 0 < abs(args.max_strain) <= 20:
        raise InputError(f"--max-strain must be non-zero and at most 20 in size, got {args.max_strain}")
    if not 0 < args.step <= 0.1:
        raise InputError(f"--step must be in (0, 0.1], got {args.step}")
    foam = load_foam(args.file)
    print(f"shear {args.file}: {foam.n_bubbles} bubbles, strain ramp to {args.max_strain:g} in steps of "
          f"{args.step:g}", flush=True)
    from ..calibrate.shear import shear_dataset, strain_ramp
    from ..core import progress as P
    from ..core.io import provenance, write_dataset
    n_steps = int(math.ceil(abs(args.max_strain) / args.step))
    with P.bar("shear", n_steps, "steps") as bar:
        res = strain_ramp(foam, args.max_strain, args.step, lc=args.lc,
                          progress=lambda i, n: bar.update(i - bar.n))
    ds = shear_dataset(res, **provenance(source=str(args.file), command="foam shear", step=args.step, lc=args.lc))
    write_dataset(ds, args.out)
    print(f"G = {res.G:.5g}, sigma_y = {res.sigma_y:.5g} +- {res.sigma_y_err:.2g} T/sqrt<A> "
          f"({int(res.t1s.sum())} T1s); wrote {args.out}")
    return 0


# ------------------------------------------------------------------------ frames and pictures (issue #16)
def add_frame_options(c):
    """``foam creep --frames-every DT``: store foam states along the run."""
    c.add_argument("--frames-every", type=finite, default=None, metavar="DT",
                   help="store the foam every DT time units (1/(kappa T)) in the output, for "
                        "'mesofoam foam animate' (docs/gallery.md)")


def creep_effects(args, saved):
    """The run's effects: the default ones, and ``frames`` with ``--frames-every``; a resumed run has its
    checkpoint's (which must have the same ``--frames-every``)."""
    from ..calibrate.effects import DEFAULT, FramesOptions, build_effects

    if saved is not None:
        old = [e.options.every for e in saved["run"].observers if e.name == "frames"]
        if (old[0] if old else None) != args.frames_every:
            was = f"with --frames-every {old[0]:g}" if old else "without --frames-every"
            raise InputError(f"the checkpoint {args.checkpoint} was made {was}: resume with the same "
                             "--frames-every, or start again without the checkpoint")
        return None
    if args.frames_every is None:
        return build_effects(list(DEFAULT))
    if not args.frames_every > 0:
        raise InputError(f"--frames-every must be a time > 0 (units 1/(kappa T)), got {args.frames_every:g}")
    return build_effects([*DEFAULT, "frames"], (("frames", FramesOptions(args.frames_every)),))


def register_drawing(fs):
    """``foam draw FILE --out PIC`` and ``foam animate RUN.nc --out MOVIE``."""
    d = fs.add_parser("draw", help="draw a foam (.fe, .dmp, relaxed or creep Dataset) as PNG, SVG or PDF")
    d.add_argument("file", help="Evolver datafile or dump, or a foam Dataset (.nc)")
    d.add_argument("--out", required=True, help="picture to write: .png, .svg or .pdf")
    d.add_argument("--color", default="sides", help="colour bubbles by: sides (default), pressure, area")
    d.add_argument("--tile", type=int, default=1, metavar="K", help="draw K x K periodic images (default 1)")
    d.add_argument("--frame", type=int, default=None, help="frame of a creep trajectory (default the last)")
    d.add_argument("--dpi", type=finite, default=150, help="resolution of PNGs (default 150)")
    d.set_defaults(func=_draw)
    a = fs.add_parser("animate", help="movie of a creep run stored with --frames-every (.mp4 or .gif)")
    a.add_argument("file", help="creep Dataset with frames (foam creep --frames-every DT)")
    a.add_argument("--out", required=True, help="movie to write: .mp4 (ffmpeg, else GIF) or .gif")
    a.add_argument("--color", default="sides", help="colour bubbles by: sides (default), pressure, area")
    a.add_argument("--fps", type=finite, default=8, help="frames per second (default 8)")
    a.add_argument("--dpi", type=finite, default=80, help="resolution (default 80)")
    a.set_defaults(func=_animate)


def _check_dpi(dpi):
    if not 10 <= dpi <= 1200:
        raise InputError(f"--dpi must be between 10 and 1200, got {dpi:g}")


def _draw(args) -> int:
    _check_dpi(args.dpi)
    print(f"draw {args.file} -> {args.out}", flush=True)
    from ..calibrate.foam.draw import draw_foam

    path = draw_foam(args.file, args.out, color=args.color, tile=args.tile, frame=args.frame, dpi=args.dpi)
    print(f"wrote {path}")
    return 0


def _animate(args) -> int:
    _check_dpi(args.dpi)
    if not 0.1 <= args.fps <= 120:
        raise InputError(f"--fps must be between 0.1 and 120, got {args.fps:g}")
    print(f"animate {args.file} -> {args.out}", flush=True)
    from ..calibrate.animate import animate_creep
    from ..core.drawing import movie_note

    print(movie_note(args.out, *animate_creep(args.file, args.out, color=args.color, fps=args.fps, dpi=args.dpi)))
    return 0
