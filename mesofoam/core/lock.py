"""One process at a time on an output folder or a checkpoint: a lock file beside it.

    with lock(out_folder):       # OUT/.mesofoam.lock
        ...
    with lock(checkpoint_file):  # CHECKPOINT.lock

The lock file holds the owner's process id, host and start time, and is created exclusively
(``O_CREAT | O_EXCL``). A second process finds it and refuses in one line, naming the owner; a lock left by
a process that no longer runs (killed, crashed) on this host is taken over, with one line saying so.
The lock is removed when the block ends, also on an error or Ctrl-C.
"""
from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path

from .errors import InputError

NAME = ".mesofoam.lock"


def lock_path(target) -> Path:
    """The lock file of an output folder (inside it) or of a file (beside it, ``FILE.lock``)."""
    target = Path(target)
    return target / NAME if target.is_dir() or not target.suffix else target.with_name(target.name + ".lock")


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs: a killed process not yet reaped by its parent (a zombie) does not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it runs
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:  # no /proc (not Linux): os.kill's answer stands
        return True
    return stat[stat.rfind(")") + 2:][:1] not in ("Z", "X")


def _owner(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def lock(target, say=None):
    """Hold the lock of ``target`` for the duration of the block (see the module docstring)."""
    say = say or (lambda m: sys.stderr.write(m + "\n"))
    path = lock_path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            owner = _owner(path)
            if owner and owner.get("host") == me["host"] and not _alive(int(owner.get("pid", -1))):
                say(f"mesofoam: {target}: taking over the lock of process {owner['pid']}, which no longer runs")
                path.unlink(missing_ok=True)
                continue
            who = (f"process {owner['pid']} on {owner['host']} (since {owner['started']})" if owner
                   else "another process")
            raise InputError(f"{target} is in use by {who}; wait for it to finish, or remove {path} if it is "
                             "gone") from None
        with os.fdopen(fd, "w") as fh:
            json.dump(me, fh)
        break
    try:
        yield path
    finally:
        if (_owner(path) or {}).get("pid") == me["pid"]:
            path.unlink(missing_ok=True)
