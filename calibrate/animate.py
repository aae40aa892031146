"""A movie of a coarsening (creep) run stored with frames (``foam creep --frames-every DT``): the foam at
every frame, the new film of each T1 since the previous frame highlighted (its α and δγ in the caption),
the T2s since then marked, and strain against time beside it. One colour scale for all frames.

mp4 through ffmpeg where it is installed, GIF through Pillow otherwise (``mesofoam.core.drawing``).
Units: time 1/(κT), lengths sqrt<A>_0, angles in degrees in the caption.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.collections import LineCollection

from mesofoam.calibrate.foam.draw import bubble_values, check_color, colour_scale, outlines, plot_foam
from mesofoam.calibrate.foam.remap import wrap_points
from mesofoam.calibrate.foam.state import foam_from_dataset, has_state, n_frames
from mesofoam.core.drawing import dataset_of, movie_writer, new_figure, write_movie
from mesofoam.core.errors import InputError

#: T1s listed in a frame's caption (the rest counted)
CAPTION_T1S = 3


def trajectory(source) -> xr.Dataset:
    """The creep Dataset of ``source`` (a path or a Dataset), checked to hold at least one frame."""
    ds, name = dataset_of(source)
    if not has_state(ds) or "frame_time" not in ds:
        raise InputError(f"{name} holds no foam frames: write them with 'mesofoam foam creep ... "
                         "--frames-every DT'")
    if n_frames(ds) == 0:
        raise InputError(f"{name} is an empty trajectory (0 frames): nothing to animate")
    return ds


def _new_films(foam, out, ds, rows):
    """The new films of the T1 table rows ``rows`` in ``foam``: {row: arc as drawn (a piece of bubble
    gain_a's outline)}, and the places (t1_x, t1_y) of the T1s whose film is gone since."""
    index = {int(b): i for i, b in enumerate(foam.bubble_id)}
    eb = foam.edge_bubbles()
    arcs, gone = {}, []
    for r in rows:
        a, b = (index.get(int(x)) for x in ds.t1_bubble_id.values[r, 2:])
        entry = None
        if a is not None and b is not None:
            loop = foam.loop(a)
            films = np.where(loop >= 0, loop, ~loop)
            other = np.where(eb[films, 0] == a, eb[films, 1], eb[films, 0])
            hit = np.flatnonzero(other == b)
            entry = int(foam.ptr[a] + hit[0]) if len(hit) else None
        if entry is None:
            gone.append((float(ds.t1_x.values[r]), float(ds.t1_y.values[r])))
        else:
            arcs[int(r)] = out.arc(entry)
    return arcs, gone


def _caption(ds, k, rows, t2_rows, foam) -> str:
    head = (f"t = {float(ds.frame_time[k]):.4g}   strain = {float(ds.frame_strain[k]):+.4f}   "
            f"{foam.n_bubbles} bubbles   frame {k + 1}/{ds.sizes['frame']}")
    parts = [f"{i + 1}: α = {np.degrees(float(ds.alpha[r])):+.0f}°, δγ = {float(ds.delta_gamma[r]):+.2e}"
             for i, r in enumerate(rows[:CAPTION_T1S])]
    more = f" (+{len(rows) - CAPTION_T1S} more)" if len(rows) > CAPTION_T1S else ""
    t1 = f"T1s since last frame: {len(rows)}" + (": " + "; ".join(parts) + more if parts else "")
    return f"{head}\n{t1}   T2s (×): {len(t2_rows)}"


def animate_creep(source, path, *, color: str = "sides", fps: float = 8, dpi: float = 80):
    """Write the movie of a creep run with frames; returns (path written, writer "ffmpeg"/"pillow", frames).

    Bad input (no frames, an unknown colour key or movie format) raises InputError before anything is
    written. ``.mp4`` becomes ``.gif`` (same name) when ffmpeg is not installed.
    """
    movie_writer(path)
    check_color(color)
    ds = trajectory(source)
    nf = n_frames(ds)
    foams = [foam_from_dataset(ds, k) for k in range(nf)]
    outs = [outlines(f) for f in foams]
    values = [bubble_values(f, color) for f in foams]
    scale = colour_scale(color, np.concatenate(values))
    lo = np.min([o.points.min(axis=0) for o in outs], axis=0)
    hi = np.max([o.points.max(axis=0) for o in outs], axis=0)
    t1_at = np.concatenate([[0], ds.frame_t1.values.astype(int)])
    t2_at = np.concatenate([[0], ds.frame_t2.values.astype(int)])

    span = hi - lo
    fig = new_figure(11.0, float(np.clip(6.0 * span[1] / span[0], 3.5, 9.0)) + 0.9, dpi=dpi)
    gs = fig.add_gridspec(1, 2, width_ratios=[1.7, 1.0])
    ax, axs = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    art = plot_foam(foams[0], ax, color=color, scale=scale, outline=outs[0])
    pad = 0.02 * span.max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_axis_off()  # no coordinate ticks (the cell is outlined): their text was a fifth of each frame
    films = LineCollection([], colors="#d6008f", linewidths=3.0, zorder=4)
    ax.add_collection(films)
    t2s = ax.scatter([], [], marker="x", s=70, c="k", linewidths=2.0, zorder=5)
    lost = ax.scatter([], [], marker="o", s=60, facecolors="none", edgecolors="#d6008f", linewidths=2.0, zorder=5)
    text = fig.text(0.01, 0.005, "", fontsize=9, va="bottom", family="monospace")
    labels = [ax.text(0, 0, str(i + 1), fontsize=8, fontweight="bold", ha="center", va="center", zorder=6,
                      visible=False, bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="#d6008f", lw=1.0))
              for i in range(CAPTION_T1S)]  # the caption's first T1s, numbered on the foam
    axs.plot(ds.time.values, ds.strain.values, color="0.75", lw=1)
    past, = axs.plot([], [], color="C0", lw=1.5)
    dot, = axs.plot([], [], "o", color="C3")
    axs.set_xlabel(r"time [$1/(\kappa T)$]")
    axs.set_ylabel(r"accumulated shear strain $\gamma$")
    sigma = float(ds.imposed_stress) if "imposed_stress" in ds else float("nan")
    axs.set_title(f"creep at σ = {sigma:.3g} T/√⟨A⟩₀", fontsize=10)
    fig.get_layout_engine().set(rect=(0, 0.09, 1, 0.91))
    time, strain = ds.time.values, ds.strain.values

    def update(k):
        foam, out = foams[k], outs[k]
        paths = out.paths()
        for pc in art.collections:
            pc.set_paths(paths)
            pc.set_array(values[k])
        corners = np.array([[0, 0], foam.box.H[:, 0], foam.box.H.sum(axis=1), foam.box.H[:, 1], [0, 0]])
        art.cell.set_data(corners[:, 0], corners[:, 1])
        rows = np.arange(t1_at[k], t1_at[k + 1])
        t2_rows = np.arange(t2_at[k], t2_at[k + 1])
        arcs, gone = _new_films(foam, out, ds, rows)
        films.set_segments(list(arcs.values()))
        for i, label in enumerate(labels):  # beside the middle of the film, or at the T1's place if it is gone
            if i < len(rows):
                arc = arcs.get(int(rows[i]))
                label.set_position(arc[len(arc) // 2] if arc is not None else
                                   (float(ds.t1_x.values[rows[i]]), float(ds.t1_y.values[rows[i]])))
            label.set_visible(i < len(rows))
        lost.set_offsets(np.array(gone).reshape(-1, 2))
        x2 = np.stack([ds.t2_x.values[t2_rows], ds.t2_y.values[t2_rows]], axis=1) if len(t2_rows) else np.zeros((0, 2))
        t2s.set_offsets(wrap_points(foam, x2) if len(x2) else x2)
        t = float(ds.frame_time[k])
        upto = time <= t
        past.set_data(time[upto], strain[upto])
        dot.set_data([t], [float(ds.frame_strain[k])])
        ax.set_title(f"{foam.n_bubbles} bubbles", fontsize=10)
        text.set_text(_caption(ds, k, rows, t2_rows, foam))
        return []

    written, writer = write_movie(fig, update, nf, Path(path), fps=fps, dpi=dpi)
    return written, writer, nf
