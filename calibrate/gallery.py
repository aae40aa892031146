"""The calibration's foam picture (``make run``): one creep run of the ensemble, its foam at the start
(after its first step or event) and at the end side by side.

A run made with the ``frames`` effect (``[calibrate] effects = [..., "frames"]``) holds its foams: the
picture is drawn from its first and last frame. Otherwise the run is made again from its stored
``task_spec`` (the ensemble's runs are deterministic in it) with the ``frames`` effect added
(``every = inf``: the first and the final state); the picture says whether the re-run has the stored
run's T1 and T2 counts. Cost: one creep run (about 5 s for 80 → 40 bubbles), none with frames.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mesofoam.calibrate.creep import creep, creep_dataset
from mesofoam.calibrate.effects import DEFAULT, FramesOptions, build_effects
from mesofoam.calibrate.ensemble import make_foam
from mesofoam.calibrate.foam.draw import bubble_values, colour_scale, plot_foam
from mesofoam.calibrate.foam.state import foam_from_dataset
from mesofoam.core.drawing import new_figure, save_figure
from mesofoam.core.io import read_dataset

#: the effects for which ``creep.creep`` is the ensemble's run (``mesofoam.calibrate.ensemble.CreepTask``)
DEFAULT_EFFECTS = ", ".join(DEFAULT)


def _spec(text: str) -> dict:
    spec = json.loads(text)
    seed = spec["seed"]
    spec["seed"] = np.random.SeedSequence(int(seed["entropy"]), spawn_key=tuple(seed["spawn_key"]))
    return spec


def pick_run(runs_dir) -> Path | None:
    """Sample 0's creep run at the highest stress in ``runs_dir`` (None if there is none)."""
    runs = sorted(Path(runs_dir).glob("sample000_stress*.nc"))
    if not runs:
        return None
    return max(runs, key=lambda p: float(read_dataset(p).attrs.get("stress_fraction", 0.0)))


def rerun(path):
    """Make the stored ensemble run ``path`` again with its first and final foam as frames: (stored
    Dataset, the re-run's Dataset); None if the run was made with other bubble-scale effects."""
    ds = read_dataset(path)
    if "task_spec" not in ds.attrs or ds.attrs.get("effects", DEFAULT_EFFECTS) != DEFAULT_EFFECTS:
        return None
    spec = _spec(ds.attrs["task_spec"])
    effects = build_effects([*DEFAULT, "frames"], (("frames", FramesOptions(math.inf)),))
    run = creep(make_foam(spec), float(spec["sigma"]), int(spec["until_bubbles"]), lc=spec["lc"],
                a_min=spec["t2_area"], effects=effects)
    return ds, creep_dataset(run)


def _counts(ds) -> tuple[int, int]:
    return ds.sizes.get("t1", 0), ds.sizes.get("t2", 0)


def calibration_foam_picture(runs_dir, path, color: str = "sides", dpi: float = 110) -> Path | None:
    """Write the start and end foams of one ensemble run (:func:`pick_run`) as one picture: from its own
    frames if it has them, else re-made (:func:`rerun`); None (nothing written) if ``runs_dir`` has no
    run with frames or that can be made again."""
    chosen = pick_run(runs_dir)
    if chosen is None:
        return None
    stored = read_dataset(chosen)
    if "frame_time" in stored:
        traj, check = stored, "its stored frames"
    else:
        made = rerun(chosen)
        if made is None:
            return None
        traj = made[1]
        check = "re-run = stored run" if _counts(traj) == _counts(stored) else (
            "re-run has {} T1s / {} T2s, the stored run {} / {}".format(*_counts(traj), *_counts(stored)))
    foams = [foam_from_dataset(traj, 0), foam_from_dataset(traj, -1)]
    scale = colour_scale(color, np.concatenate([bubble_values(f, color) for f in foams]))
    fig = new_figure(11.0, 5.6, dpi=dpi)
    axes = fig.subplots(1, 2)
    for ax, foam, k, when in zip(axes, foams, (0, -1), ("start", "end")):
        art = plot_foam(foam, ax, color=color, scale=scale, colorbar=False)
        ax.set_title(f"{when}: t = {float(traj.frame_time[k]):.3g}, {foam.n_bubbles} bubbles, "
                     f"strain {float(traj.frame_strain[k]):+.3f}", fontsize=10)
    fig.colorbar(art.collections[0], ax=list(axes), label=scale[2], ticks=scale[3], shrink=0.8)
    n1, n2 = _counts(traj)
    fig.suptitle(f"calibration foam {chosen.stem}: creep at σ = {float(traj.imposed_stress):.3g} T/√⟨A⟩₀, "
                 f"{n1} T1s, {n2} T2s ({check})", fontsize=10)
    return save_figure(fig, path, dpi=dpi)
