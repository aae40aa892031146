"""Figures and animations on disk, for both scales: matplotlib without pyplot (no global backend, no
figure registry), checked output formats, atomic writes through ``core.io.atomic_path`` (a failed or
refused write leaves nothing behind and any earlier file untouched).

Imported by the drawing modules only, which the CLI and the pipeline reach when a drawing runs.
"""
from __future__ import annotations

from pathlib import Path

import xarray as xr
from matplotlib import animation
from matplotlib.animation import FuncAnimation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .errors import InputError
from .io import atomic_path, read_dataset
from .io import save_figure as io_save_figure

PICTURE_FORMATS = (".png", ".svg", ".pdf")
MOVIE_FORMATS = (".mp4", ".gif")


class OffscreenCanvas(FigureCanvasAgg):
    """Agg that ignores ``draw_idle``: nothing is on screen, and every picture or movie frame is drawn by
    the ``savefig`` that writes it (an Agg canvas would otherwise draw each movie frame twice)."""

    def draw_idle(self, *args, **kwargs):
        pass


def new_figure(width: float, height: float, dpi: float = 100, layout: str | None = "constrained"):
    """A matplotlib Figure (size in inches) on an off-screen Agg canvas, constrained layout by default."""
    fig = Figure(figsize=(width, height), dpi=dpi, layout=layout)
    OffscreenCanvas(fig)
    return fig


def dataset_of(source):
    """(Dataset, name for messages) of ``source``: an xarray Dataset, or a path read fully into memory."""
    if isinstance(source, xr.Dataset):
        return source, "the Dataset"
    return read_dataset(source), str(source)


def check_suffix(path, allowed) -> Path:
    """``path`` as a Path if its suffix is one of ``allowed``, else a one-line InputError."""
    path = Path(path)
    if path.suffix.lower() not in allowed:
        raise InputError(f"cannot write {path}: unknown format {path.suffix or '(no suffix)'!r}; "
                         f"allowed: {', '.join(allowed)}")
    return path


def save_figure(fig, path, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` (.png, .svg or .pdf, by suffix) atomically (``core.io.save_figure``)."""
    return io_save_figure(fig, check_suffix(path, PICTURE_FORMATS), dpi=dpi or fig.dpi)


def movie_writer(path) -> tuple[Path, str]:
    """Where a movie asked for at ``path`` goes and with which writer: ``.mp4`` through ffmpeg when it is
    installed, else the same name as ``.gif`` through Pillow; ``.gif`` always through Pillow."""
    path = check_suffix(path, MOVIE_FORMATS)
    if path.suffix.lower() == ".mp4":
        if animation.writers.is_available("ffmpeg"):
            return path, "ffmpeg"
        return path.with_suffix(".gif"), "pillow"
    return path, "pillow"


def save_animation(anim, path, fps: float, dpi: float) -> tuple[Path, str]:
    """Write a matplotlib Animation atomically (see :func:`movie_writer`); returns (path written, writer)."""
    path, kind = movie_writer(path)
    if kind == "ffmpeg":  # h264 in yuv420p needs even frame sizes: pad by one pixel where odd
        writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=[
            "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    with atomic_path(path, suffix=path.suffix) as tmp:
        anim.save(str(tmp), writer=writer, dpi=dpi)
    return path, kind


def write_movie(fig, update, frames: int, path, fps: float, dpi: float) -> tuple[Path, str]:
    """A movie of ``frames`` frames, ``update(k)`` putting frame k on ``fig``: the layout is computed once
    on frame 0 and then fixed (no jitter, no re-layout per frame). Returns (path written, writer)."""
    update(0)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    anim = FuncAnimation(fig, update, frames=frames, blit=False, repeat=False)
    return save_animation(anim, path, fps=fps, dpi=dpi)


def movie_note(asked, written: Path, writer: str, frames: int) -> str:
    """The line a movie command prints: what it wrote and with which writer (and why, for a GIF asked as mp4)."""
    how = "ffmpeg" if writer == "ffmpeg" else "Pillow, as GIF" + (
        "" if str(asked).lower().endswith(".gif") else ": ffmpeg is not installed")
    return f"wrote {written}: {frames} frames with {how}"
