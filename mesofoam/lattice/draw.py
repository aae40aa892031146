"""Maps of the lattice's stored stress field (``field_snapshots``): σ_xy and the other deviatoric component
(σ_xx − σ_yy)/2 side by side, with the events of the snapshot's window marked (the events after the
previous snapshot up to this one, from the event table), and a movie over the snapshots.

Stress in T/sqrt(A); lengths in lattice spacings. On the staggered grid (docs/lattice.md) s1 lives at the
site centres (x, y) and s2 at the corners (x + ½, y + ½): the maps are placed so. An event at site
(x, y) is drawn there as a short bar along its dipole angle α (black: coarsening, green: yield).
The σ_xy map is centred on the mean stress, s1 on 0; both are clipped at the 99.5th percentile of
|deviation| over the snapshots shown (one scale for a whole movie).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.collections import LineCollection

from ..core.drawing import (PICTURE_FORMATS, check_suffix, dataset_of, movie_writer, new_figure, save_figure,
                            write_movie)
from ..core.errors import InputError

#: most events marked on a map (the last of the window)
MAX_EVENTS = 400


def field_dataset(source) -> xr.Dataset:
    """The lattice Dataset of ``source`` (path or Dataset), checked to hold stress-field snapshots."""
    ds, name = dataset_of(source)
    if "field_s1" not in ds or "field_s2" not in ds:
        raise InputError(f"{name} has no stress-field snapshots (field_s1, field_s2): run the lattice with "
                         "the field_snapshots effect ([lattice.field_snapshots] every = N)")
    if ds.sizes["snapshot"] == 0:
        raise InputError(f"{name} has 0 stress-field snapshots: nothing to draw")
    return ds


def snapshot_index(ds: xr.Dataset, snapshot: int | None) -> int:
    n = ds.sizes["snapshot"]
    k = n - 1 if snapshot is None else int(snapshot)
    if not -n <= k < n:
        raise InputError(f"--snapshot {snapshot} out of range: the run has {n} snapshots (0 to {n - 1})")
    return k % n


def window_events(ds: xr.Dataset, k: int, max_events: int = MAX_EVENTS) -> tuple[np.ndarray, int]:
    """Rows of the event table in snapshot k's window (after snapshot k − 1, up to snapshot k): the last
    ``max_events`` of them, and how many the window has (none without an event table)."""
    if "event_time" not in ds:
        return np.zeros(0, np.int64), 0
    t = ds.event_time.values
    t0 = float(ds.snapshot_time.values[k - 1]) if k > 0 else -np.inf
    rows = np.flatnonzero((t > t0) & (t <= float(ds.snapshot_time.values[k])))
    return rows[max(len(rows) - max_events, 0):], len(rows)


def _limits(ds, ks):
    """(centre, half range) of s2 and s1 over snapshots ``ks``."""
    s2, s1 = ds.field_s2.values[ks], ds.field_s1.values[ks]
    c2 = float(ds.attrs.get("run_sigma", np.mean(s2)))
    half = [float(np.percentile(np.abs(a - c), 99.5)) or 1e-12 for a, c in ((s2, c2), (s1, 0.0))]
    return (c2, half[0]), (0.0, half[1])


class FieldPicture:
    """The two maps and the event marks of one figure; :meth:`show` puts snapshot k on them."""

    def __init__(self, fig, ds: xr.Dataset, ks, max_events: int = MAX_EVENTS):
        self.ds, self.max_events = ds, max_events
        L = ds.sizes["x"]
        axes = fig.subplots(1, 2)
        lims = _limits(ds, ks)
        self.images, self.marks = [], []
        for ax, name, shift, (c, h), label in (
                (axes[0], "field_s2", 0.5, lims[0], r"$\sigma_{xy}$"),
                (axes[1], "field_s1", 0.0, lims[1], r"$(\sigma_{xx}-\sigma_{yy})/2$")):
            im = ax.imshow(ds[name].values[ks[0]], origin="lower", cmap="RdBu_r", vmin=c - h, vmax=c + h,
                           extent=(shift - 0.5, L + shift - 0.5, shift - 0.5, L + shift - 0.5),
                           interpolation="nearest")
            fig.colorbar(im, ax=ax, shrink=0.8, label=f"{label} [T/√A]")
            ax.set_xlim(-0.5, L - 0.5)
            ax.set_ylim(-0.5, L - 0.5)
            ax.set_xlabel("x [lattice spacings]")
            ax.set_ylabel("y [lattice spacings]")
            ax.set_title(label + (f" (centred on σ = {c:.3g})" if c else ""), fontsize=10)
            marks = LineCollection([], linewidths=1.2, zorder=3)
            ax.add_collection(marks)
            self.images.append(im)
            self.marks.append(marks)
        self.bar = max(1.5, L / 40)
        self.title = fig.suptitle("", fontsize=10)

    def show(self, k: int) -> None:
        ds = self.ds
        self.images[0].set_data(ds.field_s2.values[k])
        self.images[1].set_data(ds.field_s1.values[k])
        rows, total = window_events(ds, k, self.max_events)
        xy = np.stack([ds.event_x.values[rows], ds.event_y.values[rows]], axis=1).astype(float) if len(rows) \
            else np.zeros((0, 2))
        a = ds.alpha.values[rows] if len(rows) else np.zeros(0)
        half = 0.5 * self.bar * np.stack([np.cos(a), np.sin(a)], axis=1)
        kind = ds.kind.values[rows] if "kind" in ds and len(rows) else np.zeros(len(rows))
        colours = np.where(kind[:, None] == 1, [[0.0, 0.6, 0.0, 1.0]], [[0.0, 0.0, 0.0, 1.0]])
        for marks in self.marks:
            marks.set_segments(np.stack([xy - half, xy + half], axis=1))
            marks.set_color(colours)
        every = int(ds.attrs.get("run_event_table_every", 1) or 1)
        shown = (f"the last {len(rows)} of the window's {total} recorded events marked" if len(rows) < total
                 else f"the window's {total} recorded events marked")
        shown += f" (every {every}th event is recorded)" if every > 1 else ""
        if "event_time" not in ds:
            shown = "no event table in the run"
        self.title.set_text(f"snapshot {k + 1}/{ds.sizes['snapshot']}: t = {float(ds.snapshot_time[k]):.4g}, "
                            f"{int(ds.snapshot_events[k])} events, L = {ds.sizes['x']}; {shown}")


def _figure(dpi):
    return new_figure(11.0, 5.0, dpi=dpi)


def draw_field(source, path, *, snapshot: int | None = None, max_events: int = MAX_EVENTS,
               dpi: float = 120) -> Path:
    """Write the field maps of one snapshot (default the last) of a lattice run as .png, .svg or .pdf."""
    check_suffix(path, PICTURE_FORMATS)
    ds = field_dataset(source)
    k = snapshot_index(ds, snapshot)
    fig = _figure(dpi)
    FieldPicture(fig, ds, [k], max_events).show(k)
    return save_figure(fig, path, dpi=dpi)


def animate_field(source, path, *, max_events: int = MAX_EVENTS, fps: float = 4, dpi: float = 80):
    """Write a movie of the field maps over all snapshots; returns (path written, writer, frames)."""
    movie_writer(path)
    ds = field_dataset(source)
    n = ds.sizes["snapshot"]
    fig = _figure(dpi)
    pic = FieldPicture(fig, ds, list(range(n)), max_events)
    written, writer = write_movie(fig, pic.show, n, Path(path), fps=fps, dpi=dpi)
    return written, writer, n
