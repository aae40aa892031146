"""T1 cascades that depend on the path of the relaxation after a T1 (issue #12, fifteenth round).

A cascade is a film that collapses while the foam relaxes after a T1 (the solve stops when a step would drive
a film shorter than lc through zero, or leaves one below lc/10 and still shrinking). Which films collapse
depends on the path the iterates take, not only on where they end. Three states of 1 600-bubble direct runs at
−0.125 σ_y (tests/data/cascades/README.md), just before such a T1: the baseline collapses one and two more
films at a and b, and at c collapses the first T1's new film again (swapped back) with another. The fast path
relaxed the T1's patch first until the fifteenth round and collapsed none at a and b; until the sixteenth it
relaxed events by its own Newton rules (a forcing term, steps that backtrack) and at c kept the first T1 —
after which the two runs were different runs. It relaxes events by the baseline's rules and without the patch
now, and makes the baseline's cascades, as it does with the patch steps taken out of every solve.
"""
import gzip
import shutil
from pathlib import Path

import pytest

from mesofoam.calibrate.foam import equilibrium, network
from mesofoam.calibrate.foam.coarsen import Coarsening
from mesofoam.core import statefile

DATA = Path(__file__).resolve().parent.parent / "data" / "cascades"


@pytest.fixture(scope="module", params=["a", "b", "c"])
def state(request, tmp_path_factory):
    """{"foam": the foam just after the step that lands on the T1, "sigma": the imposed stress}."""
    path = tmp_path_factory.mktemp("cascade") / f"cascade_{request.param}.state"
    with gzip.open(DATA / f"cascade_{request.param}.state.gz", "rb") as src, open(path, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return statefile.read(path, types=(network.Foam, network.Box))[1]


def _t1s_at_first_instant(state, solver):
    """The T1s (bubble ids) a run from ``state`` makes at its first instant (before its first step)."""
    c = Coarsening(state["foam"].copy(), mode="stress", sigma=state["sigma"], solver=solver).start()
    t0 = c.time
    while c.advance() != "step" and c.time == t0:
        pass
    return [tuple(int(b) for b in r.bubble_ids) for r in c.t1s if r.time == t0]


@pytest.fixture(scope="module")
def baseline(state):
    return _t1s_at_first_instant(state, "baseline")


def test_the_baseline_collapses_more_films_after_the_t1(baseline):
    assert len(baseline) >= 2  # the T1 due, and the films its relaxation collapses on the way


def test_without_patch_steps_the_fast_path_makes_the_baselines_cascade(state, baseline, monkeypatch):
    monkeypatch.setattr(equilibrium.NewtonSolver, "patch_steps", lambda self, red, maxit=0: 0)
    assert _t1s_at_first_instant(state, "fast") == baseline


def test_the_fast_path_makes_the_baselines_cascade(state, baseline):
    fast = _t1s_at_first_instant(state, "fast")
    assert fast[:1] == baseline[:1]  # the T1 due is the same
    assert fast == baseline
