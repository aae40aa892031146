"""Progress of long runs on stderr, through tqdm (the ecosystem's standard bar).

    with bar("lattice", total=n_events, unit="events") as b:
        b.update(k)

On a terminal the bar redraws in place a few times a second; elsewhere (CI logs, pipes) it writes at
most one line every ``LOG_INTERVAL`` seconds, so logs stay short. ``enabled=False`` prints nothing
(tests, Dask workers). Results go to stdout, never through here.
"""
from __future__ import annotations

import sys

LOG_INTERVAL = 10.0  # s between redraws when stderr is not a terminal


def bar(desc: str, total: float | None = None, unit: str = "it", enabled: bool = True, stream=None):
    """A tqdm bar on ``stream`` (stderr); its first line is written at once (a run's readiness signal)."""
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return tqdm(total=total, desc=desc, unit=f" {unit}" if unit else "", file=stream, disable=not enabled,
                mininterval=0.2 if tty else LOG_INTERVAL, maxinterval=LOG_INTERVAL if tty else 1e9,
                dynamic_ncols=tty, ncols=None if tty else 100, ascii=not tty, leave=True)


def say(msg: str, enabled: bool = True, stream=None) -> None:
    """One line of progress news on stderr (between bars: ``tqdm.write`` keeps a bar intact)."""
    if not enabled:
        return
    from tqdm import tqdm

    tqdm.write(msg, file=sys.stderr if stream is None else stream)
