"""Newton–Krylov (GMRES preconditioned with an earlier factorisation) changes the cost, not the physics:
the same run, event for event, with far fewer factorisations than a fresh one per Newton step."""
import numpy as np
import pytest

from mesofoam.calibrate.foam import linsolve
from mesofoam.calibrate.foam.coarsen import Coarsening
from mesofoam.calibrate.foam.equilibrium import solve


def _counting(monkeypatch):
    calls = {"n": 0}
    real = linsolve.factorize

    def factorize(A, border=None, *args):
        calls["n"] += 1
        return real(A, border, *args)

    monkeypatch.setattr(linsolve, "factorize", factorize)
    return calls


def _run(foams, monkeypatch, krylov: bool, events: int = 12):
    monkeypatch.setattr(linsolve, "KRYLOV", krylov)
    calls = _counting(monkeypatch)
    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    kinds = []
    while sum(k != "step" for k in kinds) < events:
        kinds.append(c.advance())
    return c, kinds, calls["n"]


def test_newton_krylov_run_is_the_fresh_factorisation_run_with_fewer_factorisations(foams, monkeypatch):
    ck, kinds_k, nk = _run(foams, monkeypatch, True)
    cf, kinds_f, nf = _run(foams, monkeypatch, False)
    assert kinds_k == kinds_f  # the same steps and events, in the same order
    assert ck.time == pytest.approx(cf.time, rel=1e-9)
    assert ck.strain == pytest.approx(cf.strain, abs=1e-9)
    np.testing.assert_allclose([r.time for r in ck.t1s], [r.time for r in cf.t1s], rtol=1e-9)
    np.testing.assert_allclose([r.delta_gamma for r in ck.t1s], [r.delta_gamma for r in cf.t1s], atol=1e-9)
    np.testing.assert_allclose(ck.foam.pos, cf.foam.pos, atol=1e-8)
    assert nk <= 0.5 * nf, (nk, nf)


def test_solve_from_an_old_factorisation_reaches_the_same_equilibrium(foams, monkeypatch):
    f = foams.relaxed(80, 6)
    g = f.copy()
    old = f.copy()
    for h in (f, g):
        h.box.gamma += 0.01
    from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem

    prob = EquilibriumProblem(old, "strain")
    F = linsolve.factorize(prob.evaluate(prob.pack(), jacobian=True)[1])
    calls = _counting(monkeypatch)
    a = solve(f, tol=1e-12, factor=F)
    na = calls["n"]
    b = solve(g, tol=1e-12, reuse_factor=False)
    assert a.converged and b.converged
    assert na < calls["n"] - na  # fewer factorisations than fresh Newton
    np.testing.assert_allclose(f.pos, g.pos, atol=1e-10)
    np.testing.assert_allclose(f.pressure, g.pressure, atol=1e-10)


def test_tangent_modulus_from_the_factorisation_in_hand_is_the_schur_complement(foams):
    """G recorded at events: 1/(J_s⁻¹)_γγ by GMRES with the response's factorisation equals
    equilibrium.shear_modulus (d − cᵀJ⁻¹b, a fresh solve) to 1e-9, at imposed stress away from 0."""
    from mesofoam.calibrate.foam.equilibrium import shear_modulus

    c = Coarsening(foams.relaxed(60, 2), mode="stress", sigma=0.04).start()
    c.response()
    assert c.lin.anchor is not None
    assert c.modulus() == pytest.approx(shear_modulus(c.foam), rel=1e-9)
    c.lin.anchor = None  # without one: the fresh solve itself
    assert c.modulus() == pytest.approx(shear_modulus(c.foam), rel=1e-12)


def test_fast_solver_is_the_baseline_run(foams):
    """solver "fast" (compiled kernels, linsolve.gmres, backtracking Newton–Krylov, warm starts) and
    "baseline" (the algorithm before issue #12) from one start: the same steps and events in the same
    order, the same T1s, times, strain and positions."""
    runs = {}
    for solver in ("fast", "baseline"):
        c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03, solver=solver).start()
        kinds = []
        while sum(k != "step" for k in kinds) < 12:
            kinds.append(c.advance())
        runs[solver] = c, kinds
    (cf, kf), (cb, kb) = runs["fast"], runs["baseline"]
    assert kf == kb and [r.bubble_ids for r in cf.t1s] == [r.bubble_ids for r in cb.t1s]
    assert cf.time == pytest.approx(cb.time, rel=1e-9)
    assert cf.strain == pytest.approx(cb.strain, abs=1e-9)
    np.testing.assert_allclose([r.time for r in cf.t1s], [r.time for r in cb.t1s], rtol=1e-9)
    np.testing.assert_allclose([r.shear_modulus for r in cf.t1s], [r.shear_modulus for r in cb.t1s], rtol=1e-8)
    np.testing.assert_allclose(cf.foam.pos, cb.foam.pos, atol=1e-8)


def test_low_rank_updated_anchor_is_the_baseline_run(foams, monkeypatch):
    """With solver "follow_t1" the relaxations after T1s are preconditioned by the anchor of the topology
    before, updated to the T1 by the Woodbury identity (linsolve.follow), instead of a fresh factorisation:
    still the baseline's run (steps, events, T1s, times, strain, moduli), and the update was used."""
    built = {"n": 0}
    real = linsolve.LowRankFactor.__init__

    def init(self, *a):
        built["n"] += 1
        real(self, *a)

    monkeypatch.setattr(linsolve.LowRankFactor, "__init__", init)
    runs = {}
    for solver in ("follow_t1", "baseline"):
        c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03, solver=solver).start()
        kinds = []
        while sum(k == "t1" for k in kinds) < 6:
            kinds.append(c.advance())
        runs[solver] = c, kinds
    (cf, kf), (cb, kb) = runs["follow_t1"], runs["baseline"]
    assert built["n"] >= 6  # one update per T1 at least
    assert kf == kb and [r.bubble_ids for r in cf.t1s] == [r.bubble_ids for r in cb.t1s]
    np.testing.assert_allclose([p.time for p in cf.series], [p.time for p in cb.series], rtol=1e-9)
    np.testing.assert_allclose([p.strain for p in cf.series], [p.strain for p in cb.series], rtol=0, atol=1e-9)
    np.testing.assert_allclose([r.shear_modulus for r in cf.t1s], [r.shear_modulus for r in cb.t1s], rtol=1e-8)


def test_the_problem_of_an_events_relaxation_is_the_runs_next_problem(foams):
    """The fast path keeps the equilibrium problem its relaxation after an event built (its Jacobian
    pattern is made once per topology): after every T1 and T2 it is the run's problem, of the run's foam
    (not of the trial copy the T1 was relaxed on), with the incidence of a problem built afresh, and
    storing a state through it moves the run's foam."""
    from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    seen = set()
    for _ in range(400):
        if len(seen) == 2:
            break
        kind = c.advance()
        if kind == "step":
            continue
        seen.add(kind)
        prob = c.lin.prob
        assert prob is not None and prob.foam is c.foam
        fresh = EquilibriumProblem(c.foam, "stress", 0.03, compiled=True)
        for k in ("eb", "loop_e", "loop_s", "loop_start", "keep"):
            np.testing.assert_array_equal(getattr(prob, k), getattr(fresh, k))
        X = prob.pack()
        X[2] += 1e-9
        prob.store(X)
        assert c.foam.pos[1, 0] == X[2]
        X[2] -= 1e-9
        prob.store(X)
    assert seen == {"t1", "t2"}


def test_an_events_relaxation_starts_with_the_old_topologys_factors_freed(foams, monkeypatch):
    """Peak memory: when a T1's or T2's relaxation starts, the factorisation, linear response and problem of
    the topology before are no longer alive (at 5 000 bubbles ≈ 60 MiB beside the new topology's; the run
    refactorises at the new topology in any case, so they are not used again)."""
    import gc
    import weakref

    from mesofoam.calibrate.foam import coarsen

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    refs = {}
    real = coarsen.relax_topology
    checked = []

    def relax_topology(*a, **k):
        if refs:
            gc.collect()
            alive = [name for name, r in refs.items() if r() is not None]
            assert not alive, f"still alive when the event's relaxation starts: {alive}"
            checked.append(True)
        return real(*a, **k)

    monkeypatch.setattr(coarsen, "relax_topology", relax_topology)
    kinds = set()
    for _ in range(400):
        resp = c.response()  # the present topology's, as advance() makes it
        refs.clear()
        refs.update(anchor=weakref.ref(c.lin.anchor), response=weakref.ref(resp), problem=weakref.ref(c.lin.prob))
        del resp
        kind = c.advance()
        if kind != "step":
            kinds.add(kind)
        if kinds == {"t1", "t2"}:
            break
    assert kinds == {"t1", "t2"} and len(checked) >= 2


def test_the_equilibriums_jacobian_comes_from_its_last_newton_iterate_and_only_while_the_state_is_its(foams):
    """The fast path evaluates the Jacobian with the residual at a line search's full step; the one of a
    solve's last iterate is the equilibrium's, which the linear response then uses instead of evaluating it
    again: equal to the one evaluated afresh at the stored state (to round-off: the store shifts the
    pressures by their mean), every response of a run served from it after every step and event, and a
    state moved since is evaluated afresh."""
    from mesofoam.calibrate.foam import coarsen

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    served = {"t1": 0, "t2": 0, "step": 0}
    for _ in range(400):
        kind = c.advance()
        prob = c.lin.prob
        J, cc, geo = prob.jacobian_now()
        assert prob._known is not None
        hit = J is prob._known[5]
        served[kind] += hit
        if hit:
            _, Jf, cf, geof, _ = prob.evaluate(prob.pack(), jacobian=True)
            scale = np.abs(Jf.data).max()
            assert abs(J - Jf).max() <= 1e-12 * scale
            np.testing.assert_array_equal(cc, cf)  # chords: positions only, not pressures
            np.testing.assert_allclose(geo.beta, geof.beta, rtol=0, atol=1e-13)
        if all(served.values()):
            break
    assert all(served.values()), served
    # a moved state is not the remembered one
    X = prob.pack()
    X[2] += 1e-7
    prob.store(X)
    J2, _, _ = prob.jacobian_now()
    assert J2 is not prob._known[5]
    assert abs(J2 - prob.evaluate(prob.pack(), jacobian=True)[1]).max() == 0
    # nor is a foam whose positions were changed in place
    prob.remember(J2, *prob.jacobian_now()[1:])
    c.foam.pos[3, 1] += 1e-7
    assert prob.jacobian_now()[0] is not J2
    # the linear response after a step evaluates nothing: it reads the remembered Jacobian
    c.lin.invalidate()
    c.advance()
    while c.advance() != "step":
        pass
    prob = c.lin.prob
    calls = []
    real = prob.evaluate
    prob.evaluate = lambda *a, **k: calls.append(1) or real(*a, **k)
    coarsen.linear_response(prob, coarsen.von_neumann_rates(c.foam), factor=c.lin.anchor, fast=True)
    assert calls == []
