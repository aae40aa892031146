"""A foam state as netCDF variables: the whole :class:`~mesofoam.calibrate.foam.network.Foam`, exactly.

One layout for a single state (the relaxed-foam Dataset, ``dataset.foam_dataset``) and for a trajectory
whose topology changes between frames (``mesofoam.calibrate.frames``). Units: lengths sqrt<A>, pressure
T/sqrt<A>, curvature 1/sqrt<A>, areas <A> (docs/gallery.md, "The foam-state layout").

Single state — dimensions ``vertex`` (V), ``film`` (E), ``bubble`` (F), ``loop_entry`` (Σ sides), ``i``/``j``:

    vertex_position (vertex, i)   float64  vertex positions (any periodic image)
    film_tail, film_head (film)   int32    vertex index of the film's two ends
    film_shift (film, i)          int32    period offset of the head seen from the tail: head image at
                                           vertex_position[head] + H @ film_shift
    film_curvature (film)         float64  (p_left − p_right)/T, derived from the pressures (readers that
                                           draw arcs need nothing else)
    loop_film (loop_entry)        int32    counter-clockwise signed film loops of the bubbles, one after the
                                           other: e ≥ 0 film e tail→head, −e−1 film e head→tail
    sides (bubble)                int32    loop length of each bubble (its loop starts at the sum of the
                                           sides before it)
    pressure, target_area, bubble_id (bubble)
    box_H0 (i, j), box_gamma ()            the cell H = S(γ) H0 (columns a1, a2), S = [[1, 0], [γ, 1]]

Trajectory — the same variables, the per-frame rows of each dimension concatenated frame after frame
(indices are local to their frame), with a ``frame`` dimension for ``box_H0`` (frame, i, j), ``box_gamma``
(frame) and the CF contiguous-ragged-array counts ``frame_vertices``, ``frame_films``, ``frame_bubbles``,
``frame_loop_entries`` (frame; attribute ``sample_dimension``): frame k's rows of a dimension start at the
sum of the counts of the frames before it.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mesofoam.core.errors import InputError
from mesofoam.core.io import read_dataset

from .evolver_io import read_evolver
from .geometry import film_curvatures
from .network import Box, Foam

if TYPE_CHECKING:  # xarray is imported where a Dataset is made: not on `foam relax`'s start-up
    import xarray as xr

#: (dimension, count variable) of the ragged dimensions of a trajectory
RAGGED = {"vertex": "frame_vertices", "film": "frame_films", "bubble": "frame_bubbles",
          "loop_entry": "frame_loop_entries"}
#: the variables of the layout (one state), with their dimensions, units and long names
LAYOUT = {
    "vertex_position": (("vertex", "i"), "sqrt(A)", "vertex position (any periodic image)"),
    "film_tail": (("film",), "1", "vertex index of the film's tail"),
    "film_head": (("film",), "1", "vertex index of the film's head"),
    "film_shift": (("film", "i"), "1", "period offset of the head seen from the tail (head at x_head + H shift)"),
    "film_curvature": (("film",), "1/sqrt(A)",
                       "signed film curvature (p_left - p_right)/T, > 0 bulging right of tail->head"),
    "loop_film": (("loop_entry",), "1", "bubbles' counter-clockwise film loops, concatenated: e >= 0 film e "
                                        "tail->head, -e-1 film e head->tail"),
    "sides": (("bubble",), "1", "number of films of the bubble (its loop length in loop_film)"),
    "pressure": (("bubble",), "T/sqrt(A)", "bubble pressure"),
    "target_area": (("bubble",), "A", "bubble target area"),
    "bubble_id": (("bubble",), "1", "bubble label, kept through T1s, T2s and files"),
    "box_H0": (("i", "j"), "sqrt(A)", "reference periodic cell H0 (columns a1, a2); H = S(box_gamma) H0"),
    "box_gamma": ((), "1", "box simple-shear strain gamma of S = [[1, 0], [gamma, 1]] (U2 = gamma x1)"),
}
_COORDS = {"i": ("i", np.array([1, 2], np.int32), {"long_name": "vector component / matrix row (x1, x2)"}),
           "j": ("j", np.array([1, 2], np.int32), {"long_name": "matrix column (x1, x2)"})}


def state_arrays(foam: Foam) -> dict:
    """The layout's arrays of one state (plain numpy, compact integer types)."""
    return {
        "vertex_position": foam.pos.copy(),
        "film_tail": foam.edges[:, 0].astype(np.int32),
        "film_head": foam.edges[:, 1].astype(np.int32),
        "film_shift": foam.shift.astype(np.int32),
        "film_curvature": film_curvatures(foam),
        "loop_film": foam.loops.astype(np.int32),
        "sides": foam.sides().astype(np.int32),
        "pressure": foam.pressure.copy(),
        "target_area": foam.target_area.copy(),
        "bubble_id": foam.bubble_id.copy(),
        "box_H0": foam.box.H0.copy(),
        "box_gamma": float(foam.box.gamma),
    }


def _var(name, data, dims=None):
    d, units, long_name = LAYOUT[name]
    return (d if dims is None else dims), data, {"units": units, "long_name": long_name}


def state_variables(foam: Foam) -> dict:
    """``{name: (dims, data, attrs)}`` of one state, for ``xr.Dataset`` (with :func:`coords`)."""
    return {k: _var(k, v) for k, v in state_arrays(foam).items()}


def coords() -> dict:
    """The ``i``, ``j`` coordinates the layout's vectors and matrices use."""
    return dict(_COORDS)


def trajectory_dataset(states: list[dict], **frame_vars) -> xr.Dataset:
    """Frames of :func:`state_arrays` as one Dataset (ragged rows concatenated, counts over ``frame``).

    ``frame_vars``: extra ``{name: (data, units, long_name)}`` over ``frame`` (times, strains, ...).
    """
    import xarray as xr

    if not states:
        raise ValueError("a trajectory needs at least one frame")
    data = {}
    for name, (dims, _, _) in LAYOUT.items():
        if dims and dims[0] in RAGGED:
            data[name] = _var(name, np.concatenate([s[name] for s in states]))
        else:
            data[name] = _var(name, np.stack([np.asarray(s[name]) for s in states]), ("frame", *dims))
    for dim, count in RAGGED.items():
        key = next(k for k, (dims, _, _) in LAYOUT.items() if dims and dims[0] == dim)
        data[count] = ("frame", np.array([len(s[key]) for s in states], np.int32),
                       {"units": "1", "long_name": f"rows of dimension {dim} in each frame",
                        "sample_dimension": dim})
    for name, (values, units, long_name) in frame_vars.items():
        data[name] = ("frame", np.asarray(values), {"units": units, "long_name": long_name})
    return xr.Dataset(data, coords=coords())


def has_state(ds: xr.Dataset) -> bool:
    """True if ``ds`` holds a foam state (one, or frames) in this layout."""
    return all(k in ds for k in LAYOUT if k != "film_curvature")


def is_trajectory(ds: xr.Dataset) -> bool:
    """True if ``ds`` holds frames (possibly none), False for a single state."""
    return "frame_vertices" in ds


def n_frames(ds: xr.Dataset) -> int:
    """Frames in ``ds``: 0 for a single state (no ``frame`` dimension) or an empty trajectory."""
    return int(ds.sizes.get("frame", 0)) if is_trajectory(ds) else 0


def select_frames(ds: xr.Dataset, start: int, stop: int) -> xr.Dataset:
    """Frames ``start`` … ``stop − 1`` of a trajectory, as a trajectory (ragged rows cut to match)."""
    nf = n_frames(ds)
    start, stop, _ = slice(start, stop).indices(nf)
    cut = {}
    for dim, count in RAGGED.items():
        c = np.concatenate([[0], np.cumsum(ds[count].values.astype(np.int64))])
        cut[dim] = slice(int(c[start]), int(c[max(stop, start)]))
    return ds.isel(frame=slice(start, stop), **cut)


def foam_from_dataset(ds: xr.Dataset, frame: int | None = None) -> Foam:
    """The Foam of a single-state Dataset, or of frame ``frame`` (negative from the end) of a trajectory.

    Exact: the arrays are the ones written (``state_variables`` then this is the identity). Raises
    InputError naming what is missing or out of range.
    """
    if not has_state(ds):
        missing = [k for k in LAYOUT if k != "film_curvature" and k not in ds]
        raise InputError(f"no foam state in the Dataset (missing {', '.join(missing[:4])}"
                         f"{', ...' if len(missing) > 4 else ''}): expected the foam-state layout of "
                         "docs/gallery.md (a relaxed foam, or a creep run with --frames-every)")
    nf = n_frames(ds)
    if is_trajectory(ds) and nf == 0:
        raise InputError("the trajectory is empty (0 frames): no foam to read")
    if nf == 0:
        if frame not in (None, 0, -1):
            raise InputError(f"the Dataset holds one foam state, not frames: frame {frame} does not exist")
        rows = {dim: slice(None) for dim in RAGGED}
        H0, gamma = ds["box_H0"].values, float(ds["box_gamma"].values)
    else:
        k = nf - 1 if frame is None else int(frame)
        if not -nf <= k < nf:
            raise InputError(f"frame {frame} out of range: the trajectory has {nf} frames (0 to {nf - 1})")
        k %= nf
        rows = {}
        for dim, count in RAGGED.items():
            c = ds[count].values.astype(np.int64)
            start = int(c[:k].sum())
            rows[dim] = slice(start, start + int(c[k]))
        H0, gamma = ds["box_H0"].values[k], float(ds["box_gamma"].values[k])

    def get(name):
        return ds[name].values[rows[LAYOUT[name][0][0]]]

    sides = get("sides").astype(np.int64)
    return Foam(
        box=Box(np.array(H0, dtype=np.float64), gamma),
        pos=get("vertex_position"),
        edges=np.stack([get("film_tail"), get("film_head")], axis=1),
        shift=get("film_shift"),
        ptr=np.concatenate([[0], np.cumsum(sides)]),
        loops=get("loop_film"),
        target_area=get("target_area"),
        pressure=get("pressure"),
        bubble_id=get("bubble_id"),
    )


_NETCDF_MAGIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")


def read_foam(path, frame: int | None = None) -> Foam:
    """The foam in a file the project reads or writes, recognised by content: an Evolver datafile or
    dump (``.fe``, ``.dmp``), or a netCDF Dataset with a foam state (a relaxed foam, a creep run's frame
    ``frame``, default the last). One-line InputError for anything else."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such foam file: {path} (expected an Evolver .fe/.dmp file or a foam Dataset .nc)")
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head.startswith(_NETCDF_MAGIC):
        try:
            return foam_from_dataset(read_dataset(path), frame)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
    if frame is not None:
        raise InputError(f"{path} is an Evolver file with one foam: --frame needs a trajectory (.nc)")
    return read_evolver(path).foam


def as_foam(source, frame: int | None = None) -> Foam:
    """A Foam from a Foam, a foam-state Dataset (frame ``frame``) or a foam file (:func:`read_foam`)."""
    if isinstance(source, Foam):
        return source
    if hasattr(source, "data_vars"):  # an xarray Dataset
        return foam_from_dataset(source, frame)
    return read_foam(source, frame)
