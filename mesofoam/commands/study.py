"""``mesofoam study accuracy [SCENE] --out DIR``: error against wall time for every accuracy knob;
``mesofoam study interactions``: what elastic interactions change against mean field;
``mesofoam study evolver-t1 --out DIR``: the T1 stress jumps of a creep run against Surface Evolver;
``mesofoam study paper SCENE --out DIR``: the seed paper's numbers under two protocols, and the scans."""
from __future__ import annotations

import sys

from ._args import finite, out_folder, whole


def register(subparsers):
    p = subparsers.add_parser("study", help="studies across many runs (accuracy against time)")
    ss = p.add_subparsers(dest="study_command", metavar="STUDY", parser_class=type(p))
    a = ss.add_parser("accuracy", help="error of k, chi, the creep rate against wall time, per accuracy knob")
    a.add_argument("scene", nargs="?", default=None,
                   help="TOML file with an [accuracy] table (default: the built-in study, as runs/accuracy.toml)")
    a.add_argument("--out", default="out/accuracy", help="output folder (accuracy.nc, accuracy.md, accuracy.png)")
    a.add_argument("--scale", choices=["both", "bubble", "lattice"], default="both")
    a.set_defaults(func=_accuracy)
    i = ss.add_parser("interactions", help="what elastic interactions change against mean field (docs/lattice.md)")
    i.set_defaults(func=_interactions)
    m = ss.add_parser("multiscale", help="calibrate on small foams, predict larger ones, simulate them (docs/multiscale.md)")
    m.add_argument("scene", help="TOML file with a [multiscale] table (runs/multiscale.toml)")
    m.add_argument("--out", required=True, help="output folder (resumed from what is there)")
    m.set_defaults(func=_multiscale)
    pp = ss.add_parser("paper", help="the seed paper's numbers: default and paper protocol, l_c, interval, units, "
                                     "counting and lambda-reading scans (docs/calibration.md)")
    pp.add_argument("scene", help="TOML file with a [paper] table (runs/paper-protocol.toml)")
    pp.add_argument("--out", required=True, help="output folder (resumed from what is there): paper.nc, paper.md, "
                                                  "figures/, runs/")
    pp.set_defaults(func=_paper)
    e = ss.add_parser("evolver-t1", help="T1 stress jumps of a creep run against Surface Evolver (docs/calibration.md)")
    e.add_argument("--bubbles", type=whole(20, 2000, "--bubbles"), default=150, metavar="N",
                   help="bubbles of the Voronoi foam (default 150)")
    e.add_argument("--t1s", type=whole(1, 1000, "--t1s"), default=24, metavar="K", help="single T1s to check (default 24)")
    e.add_argument("--seed", type=whole(0, name="--seed"), default=1, metavar="S", help="foam seed (default 1)")
    e.add_argument("--stress", type=finite, default=0.06, metavar="SIGMA",
                   help="imposed shear stress, T/sqrt<A> (default 0.06, about 0.25 sigma_y)")
    e.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: evolver_t1.nc, evolver_t1.md, evolver/ (Evolver's files and logs)")
    e.set_defaults(func=_evolver_t1)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def log(text):
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def _accuracy(args) -> int:
    from pathlib import Path

    from ..core.errors import SceneError
    from ..scene import load
    from ..study.settings import AccuracyConfig

    cfg = AccuracyConfig() if args.scene is None else load(args.scene).accuracy
    if cfg is None:
        raise SceneError(f"{args.scene}: no [accuracy] table (see runs/accuracy.toml)")
    log(f"accuracy study ({args.scene or 'built-in settings'}): scales {args.scale}")
    from ..core.io import provenance, write_dataset, write_text
    from ..study.accuracy import plot, run_study, table

    out = Path(args.out)
    scales = ("bubble", "lattice") if args.scale == "both" else (args.scale,)

    ds = run_study(cfg, scales, log=log)
    ds.attrs.update(provenance(scene_file=str(args.scene or "built-in")))
    out.mkdir(parents=True, exist_ok=True)
    write_dataset(ds, out / "accuracy.nc")
    write_text(out / "accuracy.md", table(ds))
    plot(ds, out / "accuracy.png")
    print(f"accuracy study: {ds.sizes['run']} runs, {float(ds.wall_time.sum()):.0f} s of runs -> "
          f"{out}/accuracy.nc, accuracy.md, accuracy.png")
    return 0


def _interactions(args) -> int:
    log("interactions study: mean_field against elastic_interactions, one material at three site areas "
        "(docs/lattice.md)")
    from ..study.interactions import main

    main(log=log)
    return 0


def _multiscale(args) -> int:
    from ..core.errors import SceneError
    from ..scene import load

    scene = load(args.scene)
    if scene.multiscale is None:
        raise SceneError(f"{args.scene}: no [multiscale] table (see runs/multiscale.toml)")
    log(f"multiscale study ({args.scene}) -> {args.out}")
    from ..study.multiscale import run_study, table

    ds = run_study(scene.multiscale, args.out, log=log, scene_text=scene.text)
    print(table(ds))
    return 0


def _paper(args) -> int:
    from ..core.errors import SceneError
    from ..scene import load

    scene = load(args.scene)
    if scene.paper is None:
        raise SceneError(f"{args.scene}: no [paper] table (see runs/paper-protocol.toml)")
    out = out_folder(args.out)
    log(f"paper study ({args.scene}) -> {out}")
    from ..study.paper import markdown, run_study

    a = run_study(scene.paper, out, log=log, scene_text=scene.text)
    print(markdown(scene.paper, a).split("\n## ")[0])
    return 0


def _evolver_t1(args) -> int:
    out = out_folder(args.out)
    log(f"evolver-t1 check: {args.bubbles} bubbles, {args.t1s} single T1s, seed {args.seed}, "
        f"stress {args.stress:g} -> {out}")
    from ..core.io import provenance, write_dataset, write_text
    from ..study.evolver_t1 import run_check, summary, table

    ds = run_check(args.bubbles, args.t1s, args.seed, args.stress, folder=out / "evolver", log=log)
    command = (f"mesofoam study evolver-t1 --bubbles {args.bubbles} --t1s {args.t1s} --seed {args.seed} "
               f"--stress {args.stress:g} --out {args.out}")
    ds.attrs.update(provenance(command=command))
    write_dataset(ds, out / "evolver_t1.nc")
    write_text(out / "evolver_t1.md", f"`{command}`\n\n" + table(ds))
    mx, md = summary(ds)["rel_diff_dsigma"]
    print(f"evolver-t1: {ds.sizes['t1']} T1s, stress jumps agree to {mx:.1e} (max), {md:.1e} (median) "
          f"relative -> {out}/evolver_t1.nc, evolver_t1.md")
    return 0
