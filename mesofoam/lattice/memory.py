"""How much memory a lattice run needs, estimated from its configuration before anything is allocated.

Counted (bytes): with a stress field, the field (2 L²), the FFT buffers (2 L² real, 2 L (L/2+1) complex),
the Fourier kernel (4 L (L/2+1)), the real-space kernel table (4 L²) and the temporaries of building the
kernels (~8 L²), all in the field's precision; the records, twice (as recorded, and as the Dataset made
from them at the end or a checkpoint's state): the snapshots (2 L² float32 each), the event table (8
columns of 8 bytes per recorded event) and the time series; the blocks of events in flight. Measured: an
L = 4096 run of 4e4 events with interactions in float64 peaked at 2.1 GiB resident (docs/benchmarks.md);
this estimate gives 2.55 GiB for it. A run whose snapshots and event table dominate stays below it too
(tests/reliability/test_faults.py::test_the_memory_estimate_covers_a_run_whose_records_dominate).
"""
from __future__ import annotations

import math

BLOCK_BYTES = 80  # per event of a block in flight (about ten float64 arrays)


def estimate_bytes(config, effects) -> float:
    """Bytes a run of ``config`` (RunConfig) with ``effects`` will need at its peak."""
    L = config.L
    n = config.n_events
    total = 50e6  # the interpreter, numpy, numba and the rest
    field = [e for e in effects if "field" in e.provides]
    if field:
        item = 4 if getattr(field[0], "precision", "float64") == "float32" else 8
        spec = L * (L // 2 + 1)
        total += item * (2 * L * L + 2 * L * L + 4 * spec + 4 * L * L + 8 * L * L) + 2 * item * 2 * spec
        block = getattr(field[0], "flush_every", 0) or 4 * L  # kernels.blocking: 3L or 4L (a bound)
    else:
        block = getattr(next((e for e in effects if e.role == "stress_model"), None), "block", 65536)
    total += BLOCK_BYTES * min(block, n)
    records = 40 * config.series_points
    for e in effects:
        every = getattr(e, "every", None)
        if e.name == "field_snapshots" and every:
            records += (n // every) * 2 * L * L * 4
    if config.event_table_every:
        records += 64 * math.ceil(n / config.event_table_every)
    return float(total + 2 * records)
