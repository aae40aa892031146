"""Resources checked before work: memory a run will need against what the machine has available."""
from __future__ import annotations

import os

from .errors import InputError

GiB = 1024.0 ** 3


def available_memory() -> float:
    """Bytes of memory available to new allocations now (Linux ``MemAvailable``; else the physical memory)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def check_memory(estimate: float, what: str, copies: int = 1, limit: float | None = None) -> None:
    """Refuse in one line when ``copies`` runs of ``estimate`` bytes each would not fit (``limit``: the
    bytes available, the machine's by default)."""
    limit = available_memory() if limit is None else limit
    need = estimate * copies
    if need > limit:
        each = f" ({copies} at once, {estimate / GiB:.3g} GiB each)" if copies > 1 else ""
        raise InputError(f"{what} needs about {need / GiB:.3g} GiB of memory{each}; this machine has "
                         f"{limit / GiB:.3g} GiB available: make it smaller")
