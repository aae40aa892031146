"""Checkpoints and graceful interrupts for long runs (lattice and bubble-scale creep).

A :class:`RunControl` is handed to a run loop. At the loop's safe points (the end of a block of events
on the lattice, after every step or event of a coarsening run) the loop calls :meth:`RunControl.step`
with the progress count and a function returning its full state; the control writes a checkpoint when
one is due (every ``every`` counts and/or every ``every_seconds`` of wall time) and says whether the run
must stop (Ctrl-C was pressed: see :func:`interrupts`).

Checkpoint files hold data only (``mesofoam.core.statefile``: a zip of a JSON header, the state as
JSON and its arrays as ``.npy``, read with ``allow_pickle=False``; nothing in a file is executed or
imported), written atomically (``mesofoam.core.io.atomic_path``: a temporary file in the same folder,
fsync, ``os.replace``), so a SIGKILL at any moment leaves either the previous checkpoint or the new one,
never half of one. The state holds the RNG streams (``Generator.bit_generator.state``), the physical
state and every record so far, so a run resumed from it continues with exactly the numbers the
uninterrupted run would have produced. Objects in a state are rebuilt only for the classes the run
names (``types``). The header's ``kind`` and ``fingerprint`` (a hash of everything that defines the run)
must match on resume, and its SHA-256 the payload: a checkpoint of another run, a damaged, truncated or
foreign file, one of another format version or of the old pickle format is refused in one line.
"""
from __future__ import annotations

import contextlib
import hashlib
import signal
import threading
import time
from pathlib import Path

from . import statefile
from .errors import InputError
from .lock import lock


def fingerprint(*parts) -> str:
    """A short hash of the reprs of ``parts`` (whatever defines a run)."""
    return hashlib.sha256("\x1f".join(repr(p) for p in parts).encode()).hexdigest()[:32]


class RunControl:
    """Checkpoint cadence, resume and stop requests for one run.

    ``path``: checkpoint file (None: no checkpoints); ``every``: counts (events or steps) between
    checkpoints (0: none by count); ``every_seconds``: wall seconds between checkpoints (0: none by
    time); ``kind`` and ``fingerprint`` identify the run (checked on resume); ``types``: the classes
    whose objects its state may hold (none: plain data, arrays and numbers only); ``expect(state)``
    raises (KeyError, TypeError, ValueError) for a state that does not fit the run.
    """

    def __init__(self, path=None, every: int = 0, every_seconds: float = 0.0, kind: str = "",
                 fingerprint: str = "", types=(), expect=None):
        if path is not None and not (every > 0 or every_seconds > 0):
            raise InputError("a checkpoint file needs a cadence: --checkpoint-every N (> 0) or "
                             "--checkpoint-seconds S (> 0)")
        if every < 0 or every_seconds < 0:
            raise InputError(f"checkpoint cadence must be >= 0, got {every} counts, {every_seconds} s")
        self.path = None if path is None else Path(path)
        self.every, self.every_seconds = int(every), float(every_seconds)
        self.kind, self.fingerprint, self.types, self.expect = kind, fingerprint, tuple(types), expect
        self.stop_requested = False
        self.saved = 0              # checkpoints written by this process
        self.resumed_from = None    # count of the checkpoint this run resumed from
        self._last_count = 0
        self._last_time = time.monotonic()

    def load(self):
        """The state stored in an existing checkpoint of this run, or None if there is none."""
        if self.path is None or not self.path.exists():
            return None
        header, state = statefile.read(self.path, self.types, check=self._check)
        if self.expect is not None:
            try:
                self.expect(state)
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(f"cannot read checkpoint {self.path}: its state does not fit this {self.kind} "
                                 f"run ({' '.join(str(exc).split())[:100]}); delete it to start afresh") from None
        self.resumed_from = self._last_count = header["count"]
        return state

    def _check(self, header: dict) -> None:
        if header["kind"] != self.kind:
            raise InputError(f"checkpoint {self.path} is of a {header['kind']!r} run, not of this {self.kind!r} "
                             "run; delete it or choose another --checkpoint file")
        if header["fingerprint"] != self.fingerprint:
            raise InputError(f"checkpoint {self.path} belongs to another run (different scene, options "
                             "or seed); delete it to start afresh or choose another --checkpoint file")

    def save(self, count: int, state) -> None:
        header = {"kind": self.kind, "fingerprint": self.fingerprint, "count": int(count)}
        statefile.write(self.path, header, state, self.types)
        self.saved += 1
        self._last_count, self._last_time = count, time.monotonic()

    def step(self, count: int, state_fn) -> bool:
        """At a safe point with ``count`` done: checkpoint if due (or if stopping); True = stop now."""
        if self.path is not None:
            due = (self.every and count - self._last_count >= self.every) or \
                  (self.every_seconds and time.monotonic() - self._last_time >= self.every_seconds)
            if due or (self.stop_requested and count != self._last_count):
                self.save(count, state_fn())
        return self.stop_requested


@contextlib.contextmanager
def interrupts(control: RunControl):
    """While active: the checkpoint file is locked against a second process (``core.lock``); a first
    Ctrl-C (SIGINT) asks ``control`` to stop at its next safe point, a second one raises
    KeyboardInterrupt at once (outside the main thread, signals are left alone)."""
    with contextlib.ExitStack() as stack:
        if control.path is not None:
            stack.enter_context(lock(control.path))
        if threading.current_thread() is not threading.main_thread():
            yield control
            return
        stack.enter_context(_sigint(control))
        yield control


@contextlib.contextmanager
def _sigint(control: RunControl):
    def handler(signum, frame):
        if control.stop_requested:
            raise KeyboardInterrupt
        control.stop_requested = True

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield control
    finally:
        signal.signal(signal.SIGINT, old)
