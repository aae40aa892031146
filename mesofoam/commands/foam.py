"""``mesofoam foam generate|relax``: bubble-scale foams (Evolver datafiles in, Datasets out)."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import InputError, YieldError


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 10 <= v <= 1_000_000:
        raise argparse.ArgumentTypeError(f"--bubbles must be between 10 and 1000000, got {v}")
    return v


def _finite(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def register(sub):
    p = sub.add_parser("foam", help="bubble-scale foams: generate, relax")
    fs = p.add_subparsers(dest="foam_command", metavar="ACTION", parser_class=type(p))
    g = fs.add_parser("generate", help="write a periodic Voronoi foam or honeycomb as an Evolver datafile")
    g.add_argument("--bubbles", type=_positive_int, default=100, help="number of bubbles (10 to 1e6)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--areas", choices=["equal", "voronoi", "polydisperse"], default="equal")
    g.add_argument("--polydispersity", type=_finite, default=0.0, help="std(A)/<A> (polydisperse only)")
    g.add_argument("--honeycomb", action="store_true", help="a regular honeycomb instead (bubbles = nx*nx)")
    g.add_argument("--out", required=True, help="output datafile (.fe)")
    g.set_defaults(func=_generate)
    r = fs.add_parser("relax", help="relax a datafile or dump to exact equilibrium and write a Dataset")
    r.add_argument("file", help="Evolver datafile (.fe) or dump (.dmp)")
    m = r.add_mutually_exclusive_group()
    m.add_argument("--strain", type=_finite, default=None, help="imposed box shear strain gamma")
    m.add_argument("--stress", type=_finite, default=None, help="imposed shear stress sigma12 (T/sqrt<A>)")
    r.add_argument("--lc", type=_finite, default=0.05, help="T1 length threshold (sqrt<A>), default 0.05")
    r.add_argument("--tol", type=_finite, default=1e-12, help="residual tolerance, default 1e-12")
    r.add_argument("--out", required=True, help="output netCDF file")
    r.set_defaults(func=_relax)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _generate(args) -> int:
    from calibrate.foam.evolver_io import write_datafile
    from calibrate.foam.generate import honeycomb, voronoi_foam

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
    from calibrate.foam.evolver_io import read_evolver

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such foam file: {path} (expected an Evolver datafile .fe or dump .dmp)")
    return read_evolver(path).foam


def _relax(args) -> int:
    from calibrate.foam.dataset import foam_dataset
    from calibrate.foam.relax import relax
    from mesofoam.errors import ConvergenceError
    from mesofoam.io import provenance, write_dataset

    foam = load_foam(args.file)
    if not 0 < args.lc < 1:
        raise InputError(f"--lc must be between 0 and 1 (units sqrt<A>), got {args.lc}")
    if not 0 < args.tol < 1e-3:
        raise InputError(f"--tol must be between 0 and 1e-3, got {args.tol}")
    mode, sigma = "strain", 0.0
    if args.strain is not None:
        foam.box.gamma = args.strain
    if args.stress is not None:
        mode, sigma = "stress", args.stress
    try:
        res = relax(foam, mode=mode, sigma=sigma, lc=args.lc, tol=args.tol)
    except ConvergenceError as exc:
        if mode == "stress":
            raise YieldError(f"no quasistatic state at imposed stress {sigma}: {exc}; "
                             "the stress must stay below the foam's yield stress") from None
        raise
    ds = foam_dataset(foam, **provenance(source=str(args.file), mode=mode, imposed_stress=sigma,
                                         t1_count=len(res.t1s), lc=args.lc, tol=args.tol))
    write_dataset(ds, args.out)
    print(f"relaxed {foam.n_bubbles} bubbles ({len(res.t1s)} T1s): E/N = {float(ds.energy) / foam.n_bubbles:.10f}, "
          f"sigma12 = {float(ds.stress[0, 1]):.3e}; wrote {args.out}")
    return 0
