"""``mesofoam predict CALIBRATION.nc --bubbles N --stress S --until-bubbles M --out PRED.nc``: the lattice's
prediction of the creep of an N-bubble foam at imposed shear stress S (T/sqrt<A>_0) from N until M bubbles
remain, over K lattice samples (``mesofoam.predict``)."""
from __future__ import annotations

from ..prediction_models import DEFAULT_MODEL, MODELS
from ._args import finite, whole


def register(sub):
    p = sub.add_parser("predict", help="predict the creep of an N-bubble foam from a calibration (lattice)",
                       description=" ".join(__doc__.replace("``", "").split()))
    p.add_argument("calibration", help="calibration.nc (with its ageing laws: mesofoam calibrate)")
    p.add_argument("--bubbles", type=whole(4, 10_000_000, "--bubbles"), required=True, help="bubbles at the start")
    p.add_argument("--stress", type=finite, required=True, help="imposed shear stress, T/sqrt<A>_0 (absolute)")
    p.add_argument("--until-bubbles", type=whole(1, name="--until-bubbles"), required=True,
                   help="predict until this many bubbles remain")
    p.add_argument("--samples", type=whole(2, 100_000, "--samples"), default=24, help="lattice samples (default 24)")
    p.add_argument("--model", choices=list(MODELS), default=DEFAULT_MODEL,
                   help=f"lattice model (mesofoam.prediction_models; default: {DEFAULT_MODEL}, measured in "
                        "docs/multiscale.md)")
    p.add_argument("--seed", type=whole(0, name="--seed"), default=0, help="SeedSequence entropy of the samples")
    p.add_argument("--sites-per-bubble", type=finite, default=1.0,
                   help="lattice resolution (default 1: the model's definition, docs/multiscale.md)")
    p.add_argument("--calibration-error", action="store_true",
                   help="also the error from the calibration's own sampling: its left-out calibrations (mesofoam "
                        "calibrate --jackknife) each predict again, 2 m + 1 predictions for m foams")
    p.add_argument("--out", required=True, help="output netCDF file (written atomically)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=_predict)


def _predict(args) -> int:
    print(f"predict: {args.bubbles} -> {args.until_bubbles} bubbles at sigma = {args.stress:g} T/sqrt(A), "
          f"{args.model}, {args.samples} samples, from {args.calibration}", flush=True)
    import time

    from ..core import progress as P
    from ..core.io import write_dataset
    from ..predict import predict

    t0 = time.perf_counter()
    with P.bar("predict", args.samples, "samples", enabled=not args.no_progress) as bar:
        ds = predict(args.calibration, bubbles=args.bubbles, stress=args.stress, until_bubbles=args.until_bubbles,
                     samples=args.samples, model=args.model, seed=args.seed, sites_per_bubble=args.sites_per_bubble,
                     progress=lambda k: bar.update(k - bar.n), calibration_error=args.calibration_error)
    write_dataset(ds, args.out)
    c = ds.creep_strain
    cal = (f", +- {float(ds.creep_strain_calibration_err[-1]):.2g} from the calibration"
           if "creep_strain_calibration_err" in ds else "")
    print(f"predict: creep strain at t = {float(ds.time[-1]):.4g}: {float(c[-1]):+.4g} +- {float(ds.strain_err[-1]):.2g} "
          f"(sample sd {float(ds.strain_sd[-1]):.2g}){cal} [{time.perf_counter() - t0:.1f} s] -> {args.out}")
    return 0
