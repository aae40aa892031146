"""Equilibrium solver: analytic honeycomb values, exact Jacobian, disordered-foam identities, imposed stress."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem, shear_modulus, solve
from mesofoam.calibrate.foam.generate import honeycomb, voronoi_foam
from mesofoam.calibrate.foam.geometry import (
    bubble_areas,
    energy,
    stress_tensor,
    vertex_forces,
    von_neumann_residual,
)
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.relax import relax

E_HEX = np.sqrt(2 * np.sqrt(3))  # energy per bubble of the honeycomb, T sqrt(A)


def test_honeycomb_energy_exact():
    f = honeycomb(6, 6)
    info = solve(f)
    assert info.converged
    assert energy(f) / f.n_bubbles == pytest.approx(E_HEX, rel=1e-10)


@pytest.mark.parametrize("gamma", [0.1, 0.4, 0.8, 1.1])
def test_sheared_honeycomb_energy(gamma):
    f = honeycomb(4, 6)
    f.box.gamma = gamma
    solve(f)
    assert energy(f) / f.n_bubbles == pytest.approx(E_HEX * np.sqrt(1 + gamma**2 / 4), rel=1e-10)
    # and the shear stress of Eq. 5 is τ = G γ / sqrt(1 + γ²/4)
    G = 1 / (2 * np.sqrt(3) * np.sqrt(2 / (3 * np.sqrt(3))))
    assert stress_tensor(f)[0, 1] == pytest.approx(G * gamma / np.sqrt(1 + gamma**2 / 4), rel=1e-9)


def test_honeycomb_shear_modulus():
    l = np.sqrt(2 / (3 * np.sqrt(3)))  # hexagon side for unit area
    G_exact = 1 / (2 * np.sqrt(3) * l)
    assert G_exact == pytest.approx(0.46530, abs=5e-6)
    for f in (honeycomb(4, 6), honeycomb(6, 4, row_axis=1)):
        solve(f)
        assert shear_modulus(f) == pytest.approx(G_exact, rel=1e-6)


def _perturbed(seed):
    f = voronoi_foam(30, seed)
    relax(f)
    rng = np.random.default_rng(seed)
    f.pos += rng.normal(scale=0.02, size=f.pos.shape)
    f.pressure += rng.normal(scale=0.1, size=f.n_bubbles)
    f.box.gamma = 0.05
    return f


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_jacobian_matches_finite_differences(mode):
    f = _perturbed(3)
    prob = EquilibriumProblem(f, mode, sigma=0.02)
    X = prob.pack()
    J = prob.evaluate(X, jacobian=True)[1].toarray()
    idx = np.flatnonzero(prob.keep)
    h = 1e-6
    num = np.empty_like(J)
    for k, i in enumerate(idx):
        e = np.zeros_like(X)
        e[i] = h
        num[:, k] = ((prob.evaluate(X + e)[0] - prob.evaluate(X - e)[0]) / (2 * h))[prob.keep]
    assert np.abs(num - J).max() < 1e-7 * max(1.0, np.abs(J).max())
    if mode == "strain":  # the KKT matrix is the Hessian of the Lagrangian: symmetric
        assert np.abs(J - J.T).max() < 1e-12 * np.abs(J).max()


@pytest.mark.parametrize("n,seed,areas", [(50, 1, "equal"), (120, 7, "voronoi"), (80, 5, "polydisperse")])
def test_relaxed_disordered_foam_identities(n, seed, areas):
    f = voronoi_foam(n, seed, areas=areas, polydispersity=0.5 if areas == "polydisperse" else 0.0)
    relax(f)
    check_invariants(f, area_tol=1e-12)
    # von Neumann identity  Σ_j (p_i − p_j) l_ij = (π/3)(6 − n_i)  for every bubble
    assert np.abs(von_neumann_residual(f)).max() < 1e-9
    assert np.abs(vertex_forces(f)).max() <= 1e-10
    assert np.abs(bubble_areas(f) - f.target_area).max() / f.target_area.min() < 1e-12
    assert abs(f.pressure.mean()) < 1e-12


def test_stress_equals_energy_derivative():
    """Eq. 5 with exact arcs is the derivative of the energy with respect to the box strain."""
    f = voronoi_foam(40, 11)
    relax(f)
    A = f.box.area

    def E(g):
        h = f.copy()
        h.box.gamma = g
        solve(h)
        return energy(h)

    g0, d = 0.03, 1e-4
    f.box.gamma = g0
    solve(f)
    dE = (E(g0 + d) - E(g0 - d)) / (2 * d) / A
    assert stress_tensor(f)[0, 1] == pytest.approx(dE, abs=1e-7)
    # the pressure term is isotropic: σ12 without it (what the creep runs record) is the same number
    assert stress_tensor(f, pressure_term=False)[0, 1] == stress_tensor(f)[0, 1]
    assert stress_tensor(f, pressure_term=False)[0, 0] != stress_tensor(f)[0, 0]


@pytest.mark.parametrize("sigma", [-0.05, 0.0, 0.03])
def test_imposed_stress(sigma):
    f = voronoi_foam(60, 4)
    relax(f)
    gamma0, sigma0 = f.box.gamma, stress_tensor(f)[0, 1]
    res = relax(f, mode="stress", sigma=sigma)
    assert res.info.converged
    assert abs(stress_tensor(f)[0, 1] - sigma) <= 1e-10
    assert np.abs(vertex_forces(f)).max() <= 1e-10
    # the strain found is the one that the imposed-strain solve maps back to the same stress
    g = f.box.gamma
    h = f.copy()
    solve(h, mode="strain")
    assert stress_tensor(h)[0, 1] == pytest.approx(sigma, abs=1e-10)
    # a positive shear modulus: the strain moves the way the stress was pushed
    assert np.sign(g - gamma0) == np.sign(sigma - sigma0)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(12, 150), poly=st.floats(0.0, 1.5))
def test_relaxation_keeps_invariants(seed, n, poly):
    """V − E + F = 0, three films per vertex, closed loops, positive areas, total area: after every T1
    and after relaxation, for random sizes and polydispersities (lognormal std up to 1.5)."""
    f = voronoi_foam(n, seed, areas="polydisperse" if poly > 0 else "equal", polydispersity=poly)
    total = f.target_area.sum()
    seen = []

    def check(foam, res):
        check_invariants(foam, area_tol=1e-11)
        seen.append(res)

    res = relax(f, on_t1=check)
    check_invariants(f, area_tol=1e-11)
    assert len(seen) >= len(res.t1s)  # failed continuation stages are discarded
    assert f.target_area.sum() == pytest.approx(total, rel=1e-13)
    assert res.info.converged
    assert np.abs(bubble_areas(f) - f.target_area).max() < 1e-11


def test_honeycomb_imposed_stress_just_below_yield():
    """τ = G γ / sqrt(1 + γ²/4) up to τ_max = G at the first T1: at τ = 0.97 G the strain is exact."""
    G = 1 / (2 * np.sqrt(3) * np.sqrt(2 / (3 * np.sqrt(3))))
    tau = 0.97 * G
    f = honeycomb(4, 6)
    res = relax(f, mode="stress", sigma=tau)
    assert res.info.converged and not res.t1s
    assert f.box.gamma == pytest.approx(tau / np.sqrt(G**2 - tau**2 / 4), rel=1e-9)
    assert abs(stress_tensor(f)[0, 1] - tau) <= 1e-10


def test_stress_above_yield_is_a_clear_error():
    from mesofoam.core.errors import YieldError

    G = 1 / (2 * np.sqrt(3) * np.sqrt(2 / (3 * np.sqrt(3))))
    f = honeycomb(4, 6)
    with pytest.raises(YieldError, match="what the foam can hold"):
        relax(f, mode="stress", sigma=1.1 * G)


@pytest.mark.parametrize("seed,poly", [(1, 0.0), (2, 0.5), (3, 1.2)])
def test_relaxed_foams_are_minima_not_saddles(seed, poly):
    """−J has exactly F − 1 negative eigenvalues (the area constraints) at a minimum."""
    from mesofoam.calibrate.foam.equilibrium import is_stable, kkt_inertia

    f = voronoi_foam(60, seed, areas="polydisperse" if poly else "equal", polydispersity=poly)
    relax(f)
    assert is_stable(f)
    neg, zero, pos = kkt_inertia(f)
    assert (neg, zero) == (f.n_bubbles - 1, 0)
    assert pos == 2 * f.n_vertices - 2


def test_forced_t1s_relax_without_ping_pong():
    """T1s forced into a honeycomb: the relaxation swaps back what must go back, a bounded number of
    times, and ends at an equilibrium with the invariants."""
    from mesofoam.calibrate.foam.topology import t1

    f = honeycomb(6, 6)
    solve(f)
    for e in (0, 7, 20):  # 7 shares a bubble with 0: its neighbourhood is unstable and swaps back
        t1(f, e, 0.1)
    res = relax(f)
    assert res.info.converged
    assert 1 <= len(res.t1s) <= 3
    check_invariants(f, area_tol=1e-12)
    assert np.abs(vertex_forces(f)).max() < 1e-10
    assert energy(f) / f.n_bubbles > E_HEX  # defects cost energy: above the honeycomb


@pytest.mark.parametrize("mode", ["strain", "stress"])
@pytest.mark.parametrize("curved", [False, True])
def test_compiled_kernels_equal_the_numpy_reference(mode, curved):
    """kernels.evaluate (numba) gives the numpy reference's residual, chords, arcs, areas and Jacobian to
    round-off, for straight films (the small-β series) and curved ones, in a sheared cell."""
    f = voronoi_foam(60, 4, areas="voronoi")
    relax(f, tol=1e-11)
    f.box.gamma = 0.17
    f.pressure = np.zeros(f.n_bubbles) if not curved else \
        f.pressure + np.random.default_rng(2).normal(0.0, 0.2, f.n_bubbles)
    ref = EquilibriumProblem(f, mode, 0.03, compiled=False)
    new = EquilibriumProblem(f, mode, 0.03, compiled=True)
    X = ref.pack()
    for jac in (True, False, True):  # the second Jacobian reuses the compiled pattern
        Ra, Ja, ca, ga, aa = ref.evaluate(X, jacobian=jac)
        Rb, Jb, cb, gb, ab = new.evaluate(X, jacobian=jac)
        np.testing.assert_allclose(Rb, Ra, rtol=0, atol=1e-13)
        np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-14)
        np.testing.assert_allclose(ab, aa, rtol=0, atol=1e-13)
        for k in ("L", "beta", "length", "seg_area", "t_tail", "t_head"):
            np.testing.assert_allclose(getattr(gb, k), getattr(ga, k), rtol=0, atol=1e-13)
        if jac:
            assert Jb.shape == Ja.shape
            assert abs(Jb - Ja).max() <= 1e-13 * abs(Ja).max()
    small = np.mean(np.abs(ga.beta) < 1e-3)  # both branches of the arc formulas are exercised
    assert small < 0.1 if curved else small == 1.0


@pytest.mark.parametrize("curved", [False, True])
def test_compiled_admissibility_and_shear_stress_equal_the_numpy_reference(curved):
    """kernels.admissible decides as EquilibriumProblem.admissible's numpy reference on trial states that
    pass and that fail both ways (an arc too curved to exist, a film turned over), and
    kernels.shear_stress is σ12 of geometry.stress_tensor (without its pressure term) to round-off."""
    from mesofoam.calibrate.foam import coarsen

    f = voronoi_foam(60, 4, areas="voronoi")
    relax(f, tol=1e-11)
    f.box.gamma = 0.17
    f.pressure = np.random.default_rng(2).normal(0.0, 0.2, f.n_bubbles) if curved else np.zeros(f.n_bubbles)
    ref = EquilibriumProblem(f, "stress", 0.03, compiled=False)
    new = EquilibriumProblem(f, "stress", 0.03, compiled=True)
    X = ref.pack()
    c = ref._chords(*ref.unpack(X)[::2])
    L = np.hypot(*c.T)
    e = int(np.argmin(L))
    a, b = f.edges[e]
    rng = np.random.default_rng(5)
    trials = [X + 0.01 * L.min() * rng.normal(size=len(X)) for _ in range(3)]
    turned = X.copy()  # the shortest film's head moved past its tail: the chord turns over
    turned[2 * b: 2 * b + 2] -= 2.0 * c[e]
    bent = X.copy()  # a pressure jump across a film larger than 2 / L: no arc spans it
    pl, pr = ref.eb[int(np.argmax(L))]
    bent[2 * ref.V + pl] += 2.5 / L.max()
    bent[2 * ref.V + pr] -= 2.5 / L.max()
    margin = X.copy()  # an arc that exists (|κ| L = 2 / 1.01 < 2) but not with the 2 % to spare
    pl, pr = ref.eb[int(np.argmax(L))]
    jump = 2.0 / 1.01 / L.max() - (X[2 * ref.V + pl] - X[2 * ref.V + pr])
    margin[2 * ref.V + pl] += 0.5 * jump
    margin[2 * ref.V + pr] -= 0.5 * jump
    decided = []
    for Xt in trials + [turned, bent, margin]:
        want = ref.admissible(Xt, c)
        assert new.admissible(Xt, c) == want
        decided.append(want)
    assert decided == [True, True, True, False, False, False]
    sig = coarsen._shear_stress(f)
    assert abs(coarsen._shear_stress(f, compiled=True) - sig) <= 1e-14 * max(1.0, abs(sig))
    assert abs(coarsen._shear_stress(f, True, new.eb) - sig) <= 1e-14 * max(1.0, abs(sig))
    assert abs(sig) > 1e-3  # the sheared cell carries a stress: the comparison is not of zeros
    # a film of zero length (its head on its tail): no division by its length, as in the numpy reference
    f.pos[b] = f.pos[a] - f.shift[e] @ f.box.H.T
    assert coarsen._shear_stress(f, compiled=True) == pytest.approx(coarsen._shear_stress(f), abs=1e-14)
    for mode in ("strain", "stress"):
        Y = EquilibriumProblem(f, mode, 0.03, compiled=False).pack()
        with np.errstate(invalid="ignore"):  # the reference's stress row is 0/0 there (not compared)
            Ra = EquilibriumProblem(f, mode, 0.03, compiled=False).evaluate(Y)[0]
        Rb = EquilibriumProblem(f, mode, 0.03, compiled=True).evaluate(Y)[0]
        np.testing.assert_allclose(Rb[: 2 * ref.V], Ra[: 2 * ref.V], rtol=0, atol=1e-13)
