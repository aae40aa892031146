"""Foam states along a coarsening run: :class:`FrameRecorder`, the recorder of the ``frames`` effect
(``mesofoam.calibrate.effects.Frames``, which calls it after every step or event and puts its frames in
the run's Dataset), and the frames as a trajectory Dataset (``mesofoam.calibrate.foam.state``'s layout,
ragged over the frames since the topology changes).

Frames: the first call (after the run's first step or event), then the first call at or after each
multiple of ``every`` (time unit 1/(κT)), and the final state (:meth:`FrameRecorder.finish`). At most one
frame per step or event, so a frame is at most one step (≤ ``dt_max``, 0.05) late.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from mesofoam.calibrate.foam.state import state_arrays, trajectory_dataset
from mesofoam.core.errors import InputError

#: per-frame variables: (units, long name)
FRAME_VARIABLES = {
    "frame_time": ("1/(kappa T)", "coarsening time of the frame"),
    "frame_strain": ("1", "accumulated box shear strain at the frame (re-maps included)"),
    "frame_step": ("1", "index along dimension step of the series point of the frame"),
    "frame_t1": ("1", "T1 records before the frame (rows 0 .. frame_t1 - 1 of dimension t1)"),
    "frame_t2": ("1", "T2 records before the frame (rows 0 .. frame_t2 - 1 of dimension t2)"),
}


class FrameRecorder:
    """Record the foam every ``every`` time units of a run (``every`` > 0, units 1/(κT); ``math.inf``: the
    first and the final state only).

    Call it with the run (``.time``, ``.strain``, ``.foam``, ``.t1s``, ``.t2s``, ``.series``) after every
    step or event; :meth:`finish` adds the final state; :meth:`dataset` gives the frames. Picklable (a
    checkpoint can carry it and a resumed run goes on recording).
    """

    def __init__(self, every: float):
        if not (isinstance(every, (int, float)) and every > 0):  # inf: the first and the final state only
            raise InputError(f"frames: every must be a time > 0 (units 1/(kappa T)), got {every}")
        self.every = float(every)
        self.states: list[dict] = []
        self.info: list[tuple] = []
        self._next = -math.inf

    def __call__(self, run) -> None:
        if run.time >= self._next:
            self.record(run)

    def record(self, run) -> None:
        """Record the run's present state (once per series point)."""
        step = len(run.series) - 1
        if self.info and self.info[-1][2] == step:
            return
        self.states.append(state_arrays(run.foam))
        self.info.append((float(run.time), float(run.strain), step, len(run.t1s), len(run.t2s)))
        self._next = (math.floor(run.time / self.every) + 1) * self.every

    finish = record

    def __len__(self) -> int:
        return len(self.states)

    def dataset(self) -> xr.Dataset:
        """The frames (at least one) as a trajectory Dataset, to merge into the run's Dataset."""
        cols = list(zip(*self.info))
        dtypes = (float, float, np.int32, np.int32, np.int32)
        frame_vars = {name: (np.array(c, dt), *FRAME_VARIABLES[name])
                      for name, c, dt in zip(FRAME_VARIABLES, cols, dtypes)}
        ds = trajectory_dataset(self.states, **frame_vars)
        ds.attrs["frames_every"] = self.every
        return ds

