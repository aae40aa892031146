"""Coarsening as dynamics: von Neumann's law from the film network, runs with invariants after every event."""
import numpy as np
import pytest

from mesofoam.calibrate.foam.coarsen import Coarsening, linear_response, von_neumann_rates
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem
from mesofoam.calibrate.foam.geometry import area_rates, bubble_areas, film_lengths
from mesofoam.calibrate.foam.invariants import check_invariants


def _quiet_stretch(c, n_points):
    """Consecutive equilibria without a topological change: (times, solved areas, network rates, sides)."""
    c.start()
    while True:
        ts, As, rs = [], [], []
        sides = c.foam.sides().copy()
        ids = c.foam.bubble_id.copy()
        ts.append(c.time)
        As.append(bubble_areas(c.foam))
        rs.append(area_rates(c.foam))
        while len(ts) < n_points:
            kind = c.advance()
            if kind != "step" or not np.array_equal(c.foam.bubble_id, ids) \
                    or not np.array_equal(c.foam.sides(), sides):
                break
            ts.append(c.time)
            As.append(bubble_areas(c.foam))
            rs.append(area_rates(c.foam))
        if len(ts) == n_points:
            return np.array(ts), np.array(As), np.array(rs), sides


@pytest.mark.parametrize("mode,sigma", [("strain", 0.0), ("stress", 0.0), ("stress", 0.05)])
def test_von_neumann_law_as_dynamics(foams, mode, sigma):
    """Between topological changes every solved area is linear in time with slope (π/3)(n − 6), and
    the gas flux −Σ_j (p_i − p_j) l_ij of the relaxed films equals it at every step, to 1e-8."""
    f = foams.relaxed(40, 2)
    c = Coarsening(f, mode=mode, sigma=sigma, dt_max=0.01, tol=1e-12)
    t, A, r, n = _quiet_stretch(c, 5)
    vn = np.pi / 3 * (n - 6)
    assert np.ptp(t) > 0.01
    # the network's own gas flux (pressures and arc lengths of the solved films), at every step
    assert np.abs(r - vn).max() < 1e-8
    # the solved areas (exact arc areas of the equilibria), between every pair of steps
    slopes = (A[1:] - A[:-1]) / np.diff(t)[:, None]
    assert np.abs(slopes - vn).max() < 1e-8
    # and the films moved: this is a real motion of the network, not a frozen state
    assert np.abs(np.diff(A, axis=0)).max() > 1e-3


def test_linear_response_predicts_film_rates(foams):
    """dL/dt of the chords from one linear solve matches the change over a small solved step."""
    f = foams.relaxed(40, 3)
    c = Coarsening(f, mode="stress", sigma=0.02, dt_max=1e-4, tol=1e-12)
    c.start()
    prob = EquilibriumProblem(f, "stress", 0.02)
    resp = linear_response(prob, von_neumann_rates(f))
    L0, g0, t0 = np.hypot(*f.chords().T), c.strain, c.time
    assert c.advance() == "step"
    dt = c.time - t0
    L1 = np.hypot(*f.chords().T)
    # first order in dt: the error is O(dt^2) relative to the rates
    assert np.abs((L1 - L0) / dt - resp.film_rate).max() < 1e-3 * np.abs(resp.film_rate).max()
    assert (c.strain - g0) / dt == pytest.approx(resp.gamma_rate, rel=1e-3, abs=1e-8)


def _run_checked(c, until):
    """Run, checking the invariants and finiteness after every event and step."""
    c.start()
    kinds = []
    while c.foam.n_bubbles > until:
        kinds.append(c.advance())
        f = c.foam
        assert np.all(np.isfinite(f.pos)) and np.all(np.isfinite(f.pressure)) and np.isfinite(f.box.gamma)
        if kinds[-1] == "step":
            check_invariants(f, area_tol=1e-9)
    return kinds


@pytest.mark.parametrize("mode,n", [("stress", 100), ("strain", 60)])
def test_coarsening_to_20(foams, mode, n):
    f = foams.relaxed(n, 1)
    c = Coarsening(f, mode=mode, sigma=0.0, check=True)
    kinds = _run_checked(c, 20)
    assert c.foam.n_bubbles == 20
    assert len(c.t2s) == n - 20 and kinds.count("t2") == n - 20
    assert len(c.t1s) > (n - 20) / 2
    assert all(r.sides in (2, 3) for r in c.t2s)
    # a T1 never takes a side from a bubble of 3 sides (a vanishing triangle)
    assert all(min(r.sides_before[:2]) >= 4 for r in c.t1s)
    # each T1 moved one side from the two losing bubbles to the two gaining ones (or a cascade more)
    sb, sa = np.array([r.sides_before for r in c.t1s]), np.array([r.sides_after for r in c.t1s])
    single = np.array([r.group_size == 1 and not r.after_t2 for r in c.t1s])
    np.testing.assert_array_equal((sa - sb)[single], np.tile([-1, -1, 1, 1], (single.sum(), 1)))
    # time, mean area: monotone; mean area = cell area / N
    t = np.array([p.time for p in c.series])
    assert np.all(np.diff(t) >= 0)
    ma = np.array([p.mean_area for p in c.series])
    nb = np.array([p.bubbles for p in c.series])
    np.testing.assert_allclose(ma * nb, f.box.area, rtol=1e-12)
    # new films after relaxation are longer than the T1 threshold (no film left to flip back)
    assert min(r.length for r in c.t1s) > c.params.lc
    if mode == "strain":
        assert c.strain == 0.0


def test_no_film_passes_below_theta_lc_in_a_step(foams):
    """The step bound: a shrinking film lands between theta*lc and lc, where it is swapped."""
    f = foams.relaxed(60, 4)
    c = Coarsening(f, mode="stress", sigma=0.0)
    c.start()
    shortest = []
    for _ in range(150):
        L_before = np.hypot(*f.chords().T)
        kind = c.advance()
        if kind == "step" and len(L_before) == f.n_films:
            L = np.hypot(*f.chords().T)
            crossed = (L_before > c.params.lc) & (L < c.params.lc)
            if crossed.any():
                shortest.append(L[crossed].min())
    assert len(shortest) > 5
    # linear prediction lands them at theta*lc = 0.025: allow the second-order error of the step
    assert min(shortest) > 0.5 * c.params.theta * c.params.lc


@pytest.mark.slow
@pytest.mark.parametrize("frac", [0.0, 0.25, -0.25])
def test_coarsening_400_to_40_at_imposed_stress(foams, frac):
    """The issue's run: 400 bubbles to 40 at σ = 0 and ±0.25 σ_y, invariants after every event."""
    from mesofoam.calibrate.creep import creep
    from mesofoam.calibrate.shear import strain_ramp

    f = foams.relaxed(400, 1)
    sy = strain_ramp(f.copy(), 1.0, 0.02).sigma_y if frac else 0.0
    run = creep(f, frac * sy, 40, check=True)
    assert run.foam.n_bubbles == 40 and len(run.t2s) == 360
    check_invariants(run.foam, area_tol=1e-9)
    np.testing.assert_allclose([p.stress for p in run.series], frac * sy, atol=1e-9)
