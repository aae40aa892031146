"""Quasistatic coarsening by gas diffusion, with T1s and T2s, at imposed strain or imposed stress.

Physics (T = 1, κ the film permeability): gas crosses every film at a rate proportional to its length
and to the pressure difference, dA_i/dt = −κ Σ_j (p_i − p_j) l_ij. With exact circular-arc films at
equilibrium this *is* von Neumann's law, dA_i/dt = (π/3) κ (n_i − 6): between topological changes
every area is linear in time, so the target areas are advanced exactly, A_i(t + dt) = A_i(t) +
(π/3) κ (n_i − 6) dt, and the foam is re-solved (quasistatic: at equilibrium at every step).

Units: lengths in sqrt<A>_0 (the mean area of the foam as given, normally 1), time in <A>_0/(κ T),
stress in T/sqrt<A>_0.

Stepping. At an equilibrium, one linear-response solve (the Jacobian of the equilibrium equations,
the same one Newton uses) gives the rate of every film length and of the strain. The step is the
largest that (a) lets no shrinking film pass below ``theta * lc`` (so a collapsing film lands between
``theta * lc`` and ``lc`` and is found there), (b) stops exactly when a shrinking 2- or 3-sided bubble
reaches the T2 area ``a_min``, (c) changes no shrinking bubble's area by more than
``max_area_change`` of itself, (d) is at most ``dt_max``. The linear response also predicts the new
state, so Newton starts close. A step whose solve fails is halved.

Events, found at an equilibrium (before a step):

* T2 when a bubble of 2 or 3 sides has target area ≤ ``a_min``, or one of its films is below ``lc`` and
  shrinking (a 3-sided bubble's film is never T1'd: the bubble is vanishing).
* T1 on the shortest film below ``lc`` that shrinks (or has length 0), between two bubbles of more
  than three sides (one per event, each with its own strain jump: others due follow at once); the new film has length ``t1_factor * lc`` (longer when the same four bubbles swap again:
  ping-pong guard). Then ``relax`` settles the foam, doing any T1 the first one triggers (a cascade).

The strain jump of an event is measured at imposed stress from the equilibrium just before to the
equilibrium just after, so it contains no coarsening strain. Cells are re-mapped
(``remap.remap_box``) when |γ| passes 1/2; ``strain`` is the accumulated strain.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mesofoam.core.errors import ConvergenceError, YieldError

from . import linsolve
from .equilibrium import EquilibriumProblem, order_after_removal, shear_modulus, solve
from .geometry import stress_tensor
from .invariants import check_invariants
from .network import SHEAR_DERIVATIVE as _DS, Foam, signed_chords
from .patch import STEP_EXTRA, STEP_RINGS, STEP_SHARE
from .records import Event, Records, SeriesPoint, T1Recorder, T2Record
# the T1 loop without relax()'s continuations: events here are small, local and already at equilibrium
# before, so continuation only costs time
from .relax import relax_topology
from .remap import remap_box, wrap_points
from .topology import TopologyError, t1, t1_bubbles, t2



def von_neumann_rates(foam: Foam, kappa: float = 1.0) -> np.ndarray:
    """dA_i/dt = (π/3) κ T (n_i − 6) for every bubble (T = 1), units <A>_0 per unit time."""
    return kappa * np.pi / 3.0 * (foam.sides() - 6.0)


@dataclass
class Response:
    """First-order response of an equilibrium to the coarsening rates (per unit time)."""

    dX: np.ndarray  # d(unknowns)/dt, full (un-reduced) vector of EquilibriumProblem
    L: np.ndarray  # (E,) chord lengths now
    film_rate: np.ndarray  # (E,) dL/dt of the chord lengths
    gamma_rate: float  # dγ/dt (0 at imposed strain)
    area_rate: np.ndarray  # (F,) imposed dA/dt
    factor: object = None  # the factorised Jacobian at the equilibrium (reused by the next solve)
    J: object = None  # the (reduced) Jacobian at the equilibrium, of the problem's mode


#: relative accuracy of a linear response solved by GMRES with an earlier factorisation (the baseline), and
#: the fast solvers' (the step placement it sets moves by less than 1e-8 of a step: the same run)
RESPONSE_RTOL, RESPONSE_RTOL_FAST = 1e-10, 1e-8


def _gmres(fast, J, b, factor):
    """J x = b by GMRES preconditioned with ``factor``: ``fast``, by ``linsolve.gmres`` (compiled, as every
    fast run is) to RESPONSE_RTOL_FAST; else by the baseline's ``linsolve.krylov`` to RESPONSE_RTOL."""
    if fast:
        return linsolve.gmres(J, b, factor, rtol=RESPONSE_RTOL_FAST, compiled=True)
    return linsolve.krylov(J, b, factor, rtol=RESPONSE_RTOL)


def linear_response(prob: EquilibriumProblem, rates: np.ndarray, factor=None, fast: bool = False,
                    order=None) -> Response:
    """Rates of change of the equilibrium when the target areas move at ``rates`` (one sparse LU).

    Differentiating R(X, A0) = 0 in time: J dX/dt = −∂R/∂t, and the area rows are A(X) − A0, so
    ∂R/∂t = −dA0/dt on them and zero elsewhere. The rows and columns of the gauge are dropped as in
    Newton (Σ rates = 0 makes the dropped area equation consistent).

    ``factor``, the factorised Jacobian of an earlier equilibrium of the same topology: J dX/dt = b is
    then solved by GMRES preconditioned with it (a few triangular solves after a coarsening step; to
    ``RESPONSE_RTOL_FAST`` by :func:`linsolve.gmres` if ``fast``, else to ``RESPONSE_RTOL`` by the
    baseline's :func:`linsolve.krylov`), and factorised afresh only if GMRES does not converge within
    ``linsolve.KRYLOV_MAXITER`` iterations (``fast``: by supernodes, in ``order`` if given).
    """
    foam = prob.foam
    J, c, geo = prob.jacobian_now()
    V, F = prob.V, prob.F
    rhs = np.zeros(prob.n)
    rhs[2 * V: 2 * V + F] = rates
    dX = np.zeros(prob.n)
    sol = None
    if factor is not None and factor.A.shape == J.shape:
        sol, _ = _gmres(fast, J, rhs[prob.keep], factor)
    if sol is None:
        factor = linsolve.factorize(J, prob.border if fast else None, fast, linsolve.order_of(factor, order))
        sol = factor.solve(rhs[prob.keep])
    if sol is None:
        raise ConvergenceError("singular equilibrium Jacobian in the linear response")
    dX[prob.keep] = sol
    dpos = dX[: 2 * V].reshape(V, 2)
    dgamma = float(dX[-1]) if prob.mode == "stress" else 0.0
    dc = dpos[foam.edges[:, 1]] - dpos[foam.edges[:, 0]]
    if dgamma:
        dc = dc + dgamma * (foam.shift @ (_DS @ foam.box.H0).T)
    L = geo.L
    film_rate = np.einsum("ij,ij->i", c, dc) / np.where(L > 0, L, 1.0)
    return Response(dX, L, film_rate, dgamma, rates, factor, J)


#: how a run solves. "fast": compiled residual and Jacobian, ``SolveOptions.fast`` Newton–Krylov
#: (docs/foam.md); "baseline": the algorithm before issue #12 (numpy assembly, linsolve.krylov), the
#: benchmarks' reference; "follow_t1": "fast", with the relaxation after a T1 preconditioned by the anchor
#: of the topology before, updated to the T1 by a low-rank (Woodbury) correction (``linsolve.follow``)
#: instead of a fresh factorisation — measured slower (docs/benchmarks.md, "Creep": the anchor is stale
#: everywhere, not only at the T1), kept as the measured alternative. The same run every way (steps,
#: events, T1s, event times and strain).
SOLVERS = ("fast", "baseline", "follow_t1")


@dataclass(frozen=True)
class CoarseningParams:
    """The fixed parameters of a run (see the module docstring). Lengths in sqrt<A>_0, areas in <A>_0.

    lc: T1 threshold; a_min: T2 area; kappa: film permeability; theta: a shrinking film lands above
    θ lc; t1_factor: new film length × lc; t1_retry: shorter new films (× lc) tried when the relaxation
    after a T1 fails; max_area_change: largest relative area loss of a shrinking bubble in a step;
    dt_max: largest step; tol: equilibrium tolerance; max_strain_change: yield when one step or event
    moves γ more; remap_limit: re-map the cell past |γ| = this; check: check_invariants after every event
    (tests); solver: one of :data:`SOLVERS`.
    """

    lc: float = 0.05
    a_min: float = 1e-3
    kappa: float = 1.0
    theta: float = 0.5
    t1_factor: float = 1.5
    t1_retry: tuple = (1.0, 0.6)
    max_area_change: float = 0.5
    dt_max: float = 0.05
    tol: float = 1e-11
    max_strain_change: float = 0.5
    remap_limit: float = 0.5
    check: bool = False
    solver: str = "fast"

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, not {self.solver!r}")
        for name in ("lc", "a_min", "kappa", "dt_max", "tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not 0 < self.theta < 1:
            raise ValueError(f"theta must be in (0, 1), got {self.theta}")


@dataclass
class RunState:
    """Where a run is (plain scalars, and the ping-pong counts): time (<A>_0/(κT)), the strain of the
    re-maps so far, steps taken, event groups begun, T1s done (reverted ones included), and how often
    each quadruple of bubbles (a frozenset of four bubble ids) was swapped."""

    time: float = 0.0
    strain_offset: float = 0.0
    steps: int = 0
    groups: int = 0
    t1_count: int = 0
    flips: dict = field(default_factory=dict)


class Linearisation:
    """The cache of a run at its present topology: the equilibrium problem, the linear response of the
    present equilibrium, and the anchor — the last fresh factorisation at this topology, the
    preconditioner of later solves; and ``order``, the LDLᵀ ordering of the run's last fresh
    factorisation (fast path: ``ldl.Order``), handed on to the next topology's (a T1 keeps the
    unknowns). Only the anchor, the ordering and the Jacobian the problem remembers of the present state
    (``EquilibriumProblem.remember``) are kept in a checkpoint (``__getstate__``: the anchor as its matrix,
    factorised again on loading in its ordering: the same factors; the Jacobian handed to the problem
    built after loading), so a resumed run repeats the uninterrupted one exactly."""

    def __init__(self):
        self.prob: EquilibriumProblem | None = None
        self.resp: Response | None = None
        self.anchor = None
        self.order = None
        self.known = None  # a remembered Jacobian from a checkpoint, for the next problem

    def invalidate(self) -> None:
        """After a change of topology or box: nothing cached is valid (the ordering is handed on)."""
        self.prob = self.resp = self.anchor = self.known = None

    def adopt(self, factor) -> None:
        """``factor`` is the anchor now; its ordering, if it has one, the run's."""
        self.anchor = factor
        self.order = linsolve.order_of(factor, self.order)

    def __getstate__(self):
        known = self.prob._known if self.prob is not None else self.known
        return {"anchor": self.anchor, "order": self.order, "known": known}

    def __setstate__(self, state):
        self.__init__()
        self.anchor, self.order, self.known = state["anchor"], state.get("order"), state.get("known")


class Coarsening:
    """A quasistatic coarsening run on ``foam`` (edited in place); see the module docstring.

    mode ``"strain"``: the box strain is fixed; ``"stress"``: σ12 = ``sigma`` (T/sqrt<A>_0) at every
    step, the strain follows. ``params`` (:class:`CoarseningParams`, or its fields as keywords);
    ``shear_modulus``: G of the starting foam if known (T/sqrt<A>_0, for the records). ``observers``:
    objects with ``before_event(run, kind)`` and ``after_event(run, event)`` (:class:`records.Event`),
    called around every T1 and T2 event, and ``after_step(run)``, called by :meth:`run` after every
    step or event (before its ``progress``); default a :class:`records.T1Recorder` (the T1 table),
    ``()`` records no T1.
    """

    def __init__(self, foam: Foam, mode: str = "stress", sigma: float = 0.0, params: CoarseningParams | None = None,
                 *, shear_modulus: float = float("nan"), observers=None, **param_kw):
        if mode not in ("strain", "stress"):
            raise ValueError(f"mode must be 'strain' or 'stress', not {mode!r}")
        self.foam = foam
        self.mode = mode
        self.sigma = sigma
        self.params = CoarseningParams(**param_kw) if params is None else params
        self.shear_modulus = shear_modulus
        self.observers = (T1Recorder(),) if observers is None else tuple(observers)
        self.state = RunState()
        self.records = Records()
        self.lin = Linearisation()

    # --- state ----------------------------------------------------------------------------------
    @property
    def strain(self) -> float:
        """Accumulated simple-shear strain (re-maps included)."""
        return self.state.strain_offset + self.foam.box.gamma

    @property
    def time(self) -> float:
        return self.state.time

    @property
    def steps(self) -> int:
        return self.state.steps

    @property
    def t1s(self) -> list:
        return self.records.t1s

    @property
    def t2s(self) -> list:
        return self.records.t2s

    @property
    def series(self) -> list:
        return self.records.series

    def start(self) -> "Coarsening":
        """Bring the foam to equilibrium (with T1s) at the run's mode and record the first point."""
        self._fix_degenerate()
        self._relax()
        self._remap()
        self._point("start")
        return self

    def run(self, until_bubbles: int, max_time: float = np.inf, progress=None) -> "Coarsening":
        """Advance until at most ``until_bubbles`` bubbles remain (or ``max_time``)."""
        if not self.series:
            self.start()
        while self.foam.n_bubbles > until_bubbles and self.time < max_time:
            self.advance()
            for obs in self.observers:
                obs.after_step(self)
            if progress is not None:
                progress(self)
        return self

    # --- one event or step ------------------------------------------------------------------------
    def advance(self) -> str:
        """Do the events due now, or else one coarsening step. Returns "t2", "t1" or "step"."""
        resp = self.response()
        b = self.t2_due(resp)
        cand = self.t1_due(resp) if b is None else []
        del resp  # an event's relaxation frees the present topology's factors before it makes its own (but
        # follow_t1's, whose anchor it updates)
        if b is not None:
            self._do_t2(b)
            return "t2"
        if cand and self._do_t1(cand):
            return "t1"
        self._step(self.response())
        return "step"

    def problem(self) -> EquilibriumProblem:
        """The equilibrium problem at the present topology (cached)."""
        if self.lin.prob is None:
            self.lin.prob = EquilibriumProblem(self.foam, self.mode, self.sigma, compiled=self._fast)
            self.lin.prob._known, self.lin.known = self.lin.known, None  # (from a checkpoint, if any)
        return self.lin.prob

    def response(self) -> Response:
        """The linear response of the present equilibrium to the coarsening rates (cached)."""
        lin = self.lin
        if lin.resp is None:
            lin.resp = linear_response(self.problem(), von_neumann_rates(self.foam, self.params.kappa),
                                       factor=lin.anchor, fast=self._fast, order=lin.order)
            lin.adopt(lin.resp.factor)
        return lin.resp

    def modulus(self) -> float:
        """Tangent shear modulus G of the foam now (T/sqrt<A>_0): 1 / (J_s⁻¹)_γγ of the imposed-stress
        Jacobian J_s (the Schur complement G = d − cᵀJ⁻¹b of ``equilibrium.shear_modulus``), by GMRES with
        the factorisation in hand on the Jacobian of this state's linear response, when there are both."""
        a, r = self.lin.anchor, self.lin.resp
        if self.mode == "stress" and a is not None and r is not None and a.A.shape == r.J.shape:
            J = r.J  # the imposed-stress Jacobian of this state, from its linear response
            e = np.zeros(J.shape[0])
            e[-1] = 1.0
            x, _ = _gmres(self._fast, J, e, a)
            if x is not None and x[-1] > 0:
                return float(1.0 / x[-1])
        return self.modulus_of(self.foam)

    def modulus_of(self, foam: Foam) -> float:
        """The exact tangent shear modulus of an equilibrium ``foam`` (a fresh solve; T/sqrt<A>_0)."""
        return shear_modulus(foam, self._fast)

    @property
    def _fast(self) -> bool:
        return self.params.solver != "baseline"

    # --- events -----------------------------------------------------------------------------------
    def t2_due(self, resp: Response):
        """The bubble due for a T2 now (the smallest), or None."""
        f, p = self.foam, self.params
        n = f.sides()
        few = n <= 3
        if not few.any():
            return None
        e, _ = _loop_films(f)
        owner = f.loop_owner()
        short = (resp.L[e] < p.lc) & ((resp.film_rate[e] < 0) | (resp.L[e] < 1e-9))
        has_short = np.bincount(owner[short], minlength=f.n_bubbles) > 0
        due = few & ((f.target_area <= p.a_min) | has_short)
        if not due.any():
            return None
        cand = np.flatnonzero(due)
        return int(cand[np.argmin(f.target_area[cand])])

    def t1_due(self, resp: Response) -> list[int]:
        """Films due for a T1 now, shortest first."""
        f = self.foam
        short = (resp.L < self.params.lc) & ((resp.film_rate < 0) | (resp.L < 1e-9))
        if not short.any():
            return []
        eb = f.edge_bubbles()
        n = f.sides()
        cand = np.flatnonzero(short & (n[eb[:, 0]] > 3) & (n[eb[:, 1]] > 3))
        return [int(e) for e in cand[np.argsort(resp.L[cand])]]

    def _before_event(self, kind: str):
        """The state just before an event (foam copy, accumulated strain, stress); observers told."""
        pre = self.foam.copy()
        for obs in self.observers:
            obs.before_event(self, kind)
        return pre, self.strain, self._stress_now()

    def _finish_event(self, kind: str, pre: Foam, t1s: list, g0: float, s0: float, group: int,
                      after_t2: bool) -> None:
        self.state.t1_count += len(t1s)
        ev = Event(kind, pre, t1s, g0, s0, group, after_t2)
        for obs in self.observers:
            obs.after_event(self, ev)
        if self.params.check:
            check_invariants(self.foam, area_tol=1e-9)
        self._remap()
        self._point(kind)

    def _do_t2(self, b: int) -> None:
        f = self.foam
        pre, g0, s0 = self._before_event("t2")
        x = wrap_points(f, _bubble_centre(f, b))[0]
        rec = dict(time=self.time, x=float(x[0]), y=float(x[1]), area=float(f.target_area[b]),
                   sides=int(f.sides()[b]), bubble_id=int(f.bubble_id[b]), stress=s0)
        V, F, dead = f.n_vertices, f.n_bubbles, []
        t2(f, b, dead)
        if self.lin.order is not None:  # the fast path's ordering, of the unknowns that remain, handed on
            self.lin.order = order_after_removal(self.lin.order, V, F, dead, b, self.mode == "stress")
        res = self._relax()
        group = self._next_group()
        self.records.t2s.append(T2Record(delta_gamma=self.strain - g0, n_t1=len(res.t1s), group=group, **rec))
        self._finish_event("t2", pre, res.t1s, g0, s0, group, after_t2=True)

    def _do_t1(self, cand: list[int]) -> bool:
        """T1 on the first candidate that allows one, then relax. If the relaxation fails, the T1 is
        tried again from the state before with a shorter new film (``t1_retry`` factors of lc)."""
        f, p = self.foam, self.params
        pre, g0, s0 = self._before_event("t1")
        # follow_t1: the anchor updated to the T1 (``linsolve.follow``)
        anchor = self.lin.anchor if self.params.solver == "follow_t1" else None
        for e in cand:
            try:
                L, R, P, Q, *_ = t1_bubbles(f, e)
            except TopologyError:
                continue
            quad = frozenset(int(f.bubble_id[k]) for k in (L, R, P, Q))
            nflip = self.state.flips.get(quad, 0)
            lengths = [p.t1_factor * p.lc * 1.5 ** min(nflip, 6)] + [k * p.lc for k in p.t1_retry]
            err = None
            for new_length in lengths:
                trial = pre.copy()
                try:
                    done = t1(trial, e, new_length)
                except TopologyError:
                    break
                try:
                    res = self._relax(trial, anchor)
                except ConvergenceError as exc:
                    err = exc
                    continue
                _adopt(f, trial)
                if self.lin.prob is not None:
                    self.lin.prob.foam = f  # the trial's problem, now of the run's foam (the same arrays)
                self.state.flips[quad] = nflip + 1
                # one T1 per event, so each has its own strain jump; others due follow at once
                self._finish_event("t1", pre, [done] + res.t1s, g0, s0, self._next_group(), after_t2=False)
                return True
            if err is not None:
                raise ConvergenceError(f"relaxation after a T1 on film {e} at t = {self.time:.6g} failed "
                                       f"for new film lengths {', '.join(f'{x:.3g}' for x in lengths)}: {err}")
        return False

    def _next_group(self) -> int:
        self.state.groups += 1
        return self.state.groups - 1

    # --- a coarsening step ------------------------------------------------------------------------
    def _dt(self, resp: Response) -> tuple[float, list[int]]:
        """The step (module docstring) and the bubbles where the foam's response to it is least linear: those
        of what limits it — the shrinking film's two, or the shrinking bubble; none at ``dt_max`` — and the
        ``patch.STEP_EXTRA`` shrinking bubbles that lose the largest shares of their areas in it, beyond
        ``patch.STEP_SHARE``. The fast path relaxes their patch first (``NewtonSolver.patch_steps``)."""
        f, p = self.foam, self.params
        rates = resp.area_rate
        dt, centre = p.dt_max, []
        shrink = np.flatnonzero(rates < 0)
        if len(shrink):
            t = p.max_area_change * f.target_area[shrink] / -rates[shrink]
            i = int(np.argmin(t))
            if t[i] < dt:
                dt, centre = float(t[i]), [int(shrink[i])]
        few = shrink[f.sides()[shrink] <= 3]
        if len(few):
            t = (f.target_area[few] - p.a_min) / -rates[few]
            i = int(np.argmin(t))
            if t[i] < dt:
                dt, centre = float(t[i]), [int(few[i])]
        down = np.flatnonzero(resp.film_rate < 0)
        if len(down):
            L = resp.L[down]
            t = np.where(L > p.lc, L - p.theta * p.lc, 0.5 * L) / -resp.film_rate[down]
            i = int(np.argmin(t))
            if t[i] < dt:
                dt, centre = float(t[i]), [int(b) for b in self.problem().eb[down[i]]]
        if len(shrink):  # the first-order prediction's error grows as the square of a bubble's area change
            lost, area = dt * -rates[shrink], f.target_area[shrink]
            much = lost > STEP_SHARE * area  # and at most STEP_EXTRA of them: a patch small enough to solve
            most = shrink[much][np.argsort(-lost[much] / area[much], kind="stable")[:STEP_EXTRA]]
            centre = sorted(set(centre).union(int(b) for b in most))
        return max(dt, 0.0), centre

    def _step(self, resp: Response) -> None:
        f, p = self.foam, self.params
        prob = self.problem()
        dt, centre = self._dt(resp)
        if dt <= 0:
            raise ConvergenceError(f"coarsening step of zero length at t = {self.time:.6g}")
        saved = (f.pos.copy(), f.pressure.copy(), f.box.gamma, f.target_area.copy())
        c_old = f.chords()
        X0 = prob.pack()
        for _ in range(30):
            f.target_area = saved[3] + dt * resp.area_rate
            prob.store(X0 + dt * resp.dX)
            c_pred = f.chords()
            if np.any(np.einsum("ij,ij->i", c_pred, c_old) <= 0.25 * np.einsum("ij,ij->i", c_old, c_old)):
                prob.store(X0)  # the prediction shortens a film too much: start from the old state
            info = solve(f, self.mode, self.sigma, tol=p.tol, prob=prob, raise_on_fail=False, factor=resp.factor,
                         compiled=self._fast, fast=self._fast, upset=centre, rings=STEP_RINGS)
            ok = info.converged and np.all(np.einsum("ij,ij->i", f.chords(), c_old) > 0)
            if ok and abs(f.box.gamma - saved[2]) > p.max_strain_change:
                raise YieldError(
                    f"imposed shear stress {self.sigma:g} T/sqrt<A>: the strain jumped by "
                    f"{f.box.gamma - saved[2]:+.3f} in one coarsening step at t = {self.time:.6g} "
                    "(the stress must stay below the yield stress)")
            if ok:
                break
            f.pos, f.pressure, f.box.gamma = saved[0].copy(), saved[1].copy(), saved[2]
            dt *= 0.5
        else:
            f.target_area = saved[3]
            raise ConvergenceError(f"coarsening step failed to converge at t = {self.time:.6g} (dt {dt:.2e})")
        self.state.time += dt
        self.state.steps += 1
        self.lin.resp = None
        self._remap()
        self._point("step")

    # --- helpers ------------------------------------------------------------------------------
    def _relax(self, foam: Foam | None = None, factor=None):
        p = self.params
        # (by the baseline's Newton rules on every path: ``relax_topology``; the fast path keeps its compiled
        # kernels and LDLᵀ.) Nothing cached is valid after it: dropped first, so that the present topology's problem and
        # factors (≈ 60 MiB at 5 000 bubbles) are not alive beside the new topology's
        self.lin.invalidate()
        res = relax_topology(self.foam if foam is None else foam, self.mode, self.sigma, lc=p.lc, tol=p.tol,
                             t1_factor=p.t1_factor, max_strain_change=p.max_strain_change,
                             compiled=self._fast, ldl=self._fast, factor=factor,
                             order=self.lin.order if self._fast else None)
        # the last factorisation of the relaxation (at the new topology, close to the new equilibrium)
        # preconditions the linear response that follows, and its problem is the one of the new topology
        # (``_adopt`` hands it the run's foam when the relaxation ran on a trial copy)
        self.lin.adopt(res.info.factor)
        self.lin.prob = res.info.prob if self._fast else None  # (the baseline builds its own, as before)
        return res

    def _remap(self) -> None:
        d = remap_box(self.foam, self.params.remap_limit)
        if d:
            self.state.strain_offset += d
            self.lin.invalidate()

    def _stress_now(self) -> float:
        return float(self.sigma) if self.mode == "stress" else _shear_stress(self.foam, self._fast)

    def _point(self, kind: str) -> None:
        f = self.foam
        eb = self.lin.prob.eb if self._fast and self.lin.prob is not None else None
        self.records.series.append(SeriesPoint(self.time, self.strain, f.n_bubbles, f.box.area / f.n_bubbles,
                                               _shear_stress(f, self._fast, eb), kind))

    def _fix_degenerate(self) -> None:
        """Films of zero length (4-fold vertices) have no direction: swap them before any solve."""
        f = self.foam
        for _ in range(f.n_films):
            L = np.hypot(*f.chords().T)
            zero = np.flatnonzero(L < 1e-12 * np.sqrt(f.box.area))
            if not len(zero):
                return
            e = int(zero[0])
            try:
                t1(f, e, self.params.t1_factor * self.params.lc)
            except TopologyError:
                eb = f.edge_bubbles()[e]
                b = int(eb[np.argmin(f.sides()[eb])])
                t2(f, b)
            self.lin.invalidate()


def _shear_stress(foam: Foam, compiled: bool = False, eb: np.ndarray | None = None) -> float:
    """σ12 (T/√⟨A⟩) of Eq. 5: the pressure term is isotropic, so it is left out (a third of the cost);
    ``compiled``: by ``kernels.shear_stress`` (the same sum, to round-off), with the films' bubbles ``eb``
    if known (``foam.edge_bubbles()``)."""
    if compiled:
        from . import kernels

        eb = foam.edge_bubbles() if eb is None else eb
        return float(kernels.shear_stress(np.ascontiguousarray(foam.pos), foam.pressure, foam.box.H, foam.edges,
                                          foam.shift, eb, foam.box.area))
    return float(stress_tensor(foam, pressure_term=False)[0, 1])


def _adopt(foam: Foam, other: Foam) -> None:
    """Make ``foam`` (in place, so references to it stay valid) the state of ``other``."""
    for k, v in vars(other).items():
        setattr(foam, k, v)


def _loop_films(foam: Foam):
    s = foam.loops
    return np.where(s >= 0, s, ~s), s >= 0


def _bubble_centre(foam: Foam, b: int) -> np.ndarray:
    """Mean of a bubble's vertices, unwrapped around its loop (a point inside small convex bubbles)."""
    sc = signed_chords(foam)[foam.ptr[b]:foam.ptr[b + 1]]
    s = foam.loops[foam.ptr[b]]
    e = s if s >= 0 else ~s
    start = foam.pos[foam.edges[e, 0]] if s >= 0 else foam.pos[foam.edges[e, 1]]
    pts = start + np.cumsum(sc, axis=0) - sc
    return pts.mean(axis=0)
