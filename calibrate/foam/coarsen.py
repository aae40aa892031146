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
from .equilibrium import EquilibriumProblem, shear_modulus, solve
from .geometry import bubble_areas, bubble_film_stress, foam_arcs, stress_tensor
from .network import Foam, shear_matrix
try:  # the T1 loop without relax()'s continuations: events here are small, local and already at
    from .relax import relax_topology as _relax  # equilibrium before, so continuation only costs time
except ImportError:  # older relax.py: relax() is the T1 loop itself
    from .relax import relax as _relax
from .remap import remap_box, wrap_points
from .topology import TopologyError, t1, t1_bubbles, t2

_DS = np.array([[0.0, 0.0], [1.0, 0.0]])  # dS/dγ


def von_neumann_rates(foam: Foam, kappa: float = 1.0) -> np.ndarray:
    """dA_i/dt = (π/3) κ T (n_i − 6) for every bubble (T = 1), units <A>_0 per unit time."""
    return kappa * np.pi / 3.0 * (foam.sides() - 6.0)


def fold_angle(a: np.ndarray) -> np.ndarray:
    """An undirected angle folded into (−π/2, π/2]."""
    a = np.asarray(a, dtype=float)
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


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


#: relative accuracy of a linear response solved by GMRES with an earlier factorisation
RESPONSE_RTOL = 1e-10


def linear_response(prob: EquilibriumProblem, rates: np.ndarray, factor=None) -> Response:
    """Rates of change of the equilibrium when the target areas move at ``rates`` (one sparse LU).

    Differentiating R(X, A0) = 0 in time: J dX/dt = −∂R/∂t, and the area rows are A(X) − A0, so
    ∂R/∂t = −dA0/dt on them and zero elsewhere. The rows and columns of the gauge are dropped as in
    Newton (Σ rates = 0 makes the dropped area equation consistent).

    ``factor``, the factorised Jacobian of an earlier equilibrium of the same topology: J dX/dt = b is
    then solved by GMRES preconditioned with it to ``RESPONSE_RTOL`` (a few triangular solves after a
    coarsening step), and factorised afresh only if GMRES does not converge within
    ``linsolve.KRYLOV_MAXITER`` iterations.
    """
    foam = prob.foam
    X = prob.pack()
    _, J, c, geo, _ = prob.evaluate(X, jacobian=True)
    V, F = prob.V, prob.F
    rhs = np.zeros(prob.n)
    rhs[2 * V: 2 * V + F] = rates
    dX = np.zeros(prob.n)
    sol = None
    if factor is not None and factor.A.shape == J.shape:
        sol, _ = linsolve.krylov(J, rhs[prob.keep], factor, rtol=RESPONSE_RTOL)
    if sol is None:
        factor = linsolve.factorize(J)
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


@dataclass
class T1Record:
    """One T1 (units: time <A>_0/(κT), lengths sqrt<A>_0, angles rad in (−π/2, π/2])."""

    time: float
    x: float
    y: float
    length: float  # λ, arc length of the new film after relaxation
    alpha: float  # angle of the new film's chord from x1
    delta_gamma: float  # strain jump of the event (group) at imposed stress
    alpha_b: float  # elongation angle of the small bubble just before
    sides_before: tuple  # (small, other, gain_a, gain_b): the two bubbles losing the film, then the two gaining it
    sides_after: tuple
    stress: float  # σ12 just before (the imposed stress in stress mode)
    group: int  # event index: T1s of one group happened together (simultaneous, cascade or after a T2)
    group_size: int
    after_t2: bool  # part of the relaxation after a T2
    bubble_ids: tuple  # bubble_id of (small, other, gain_a, gain_b)
    shear_modulus: float = float("nan")  # tangent G of the foam just before the event, T/sqrt<A>_0


@dataclass
class T2Record:
    """One T2 (a 2- or 3-sided bubble vanished)."""

    time: float
    x: float
    y: float
    area: float  # target area it had (shared among its neighbours)
    sides: int
    bubble_id: int
    delta_gamma: float  # strain jump of the event (with its T1 cascade) at imposed stress
    n_t1: int  # T1s in the relaxation that followed
    stress: float
    group: int


@dataclass
class SeriesPoint:
    time: float
    strain: float
    bubbles: int
    mean_area: float
    stress: float
    kind: str  # "start", "step", "t1" or "t2"


@dataclass
class Coarsening:
    """A quasistatic coarsening run on ``foam`` (edited in place); see the module docstring.

    mode ``"strain"``: the box strain is fixed; ``"stress"``: σ12 = ``sigma`` (T/sqrt<A>_0) at every
    step, the strain follows. Lengths ``lc`` (T1 threshold), ``a_min`` (T2 area, <A>_0).
    """

    foam: Foam
    mode: str = "stress"
    sigma: float = 0.0
    lc: float = 0.05
    a_min: float = 1e-3
    kappa: float = 1.0
    theta: float = 0.5
    t1_factor: float = 1.5
    t1_retry: tuple = (1.0, 0.6)  # new film lengths (× lc) tried when the relaxation after a T1 fails
    max_area_change: float = 0.5
    dt_max: float = 0.05
    tol: float = 1e-11
    max_strain_change: float = 0.5
    remap_limit: float = 0.5
    check: bool = False  # check_invariants after every event (tests)
    shear_modulus: float = float("nan")  # G of the starting foam, if known (T/sqrt<A>_0), for the records
    time: float = 0.0
    strain_offset: float = 0.0
    t1s: list = field(default_factory=list)
    t2s: list = field(default_factory=list)
    series: list = field(default_factory=list)
    steps: int = 0
    reverted: int = 0
    _flips: dict = field(default_factory=dict)
    _prob: EquilibriumProblem | None = None
    _resp: Response | None = None
    _anchor: object = None  # the last fresh factorisation at this topology: preconditioner of later solves
    _groups: int = 0
    #: T1 records are made (a subclass that only counts T1s sets False: no per-event geometry or modulus)
    records_t1s = True

    def __getstate__(self):
        """Pickle (checkpoints) without the caches: the problem and the response are rebuilt from the
        state, deterministically; the anchor factorisation is pickled as its matrix and factorised again
        on loading (the same factors), so a resumed run repeats the uninterrupted one exactly."""
        state = self.__dict__.copy()
        state["_prob"] = None
        state["_resp"] = None
        return state

    def __post_init__(self):
        if self.mode not in ("strain", "stress"):
            raise ValueError(f"mode must be 'strain' or 'stress', not {self.mode!r}")
        for name in ("lc", "a_min", "kappa", "dt_max", "tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not 0 < self.theta < 1:
            raise ValueError(f"theta must be in (0, 1), got {self.theta}")

    # --- state ----------------------------------------------------------------------------------
    @property
    def strain(self) -> float:
        """Accumulated simple-shear strain (re-maps included)."""
        return self.strain_offset + self.foam.box.gamma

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
            if progress is not None:
                progress(self)
        return self

    # --- one event or step ------------------------------------------------------------------------
    def advance(self) -> str:
        """Do the events due now, or else one coarsening step. Returns "t2", "t1" or "step"."""
        resp = self._response()
        b = self._t2_due(resp)
        if b is not None:
            self._do_t2(b)
            return "t2"
        cand = self._t1_due(resp)
        if cand:
            if self._do_t1(cand):
                return "t1"
            resp = self._response()
        self._step(resp)
        return "step"

    def _problem(self) -> EquilibriumProblem:
        if self._prob is None:
            self._prob = EquilibriumProblem(self.foam, self.mode, self.sigma)
        return self._prob

    def _invalidate(self):
        """After a change of topology or box: nothing cached is valid."""
        self._prob = None
        self._resp = None
        self._anchor = None

    def _response(self) -> Response:
        if self._resp is None:
            self._resp = linear_response(self._problem(), von_neumann_rates(self.foam, self.kappa),
                                         factor=self._anchor)
            self._anchor = self._resp.factor
        return self._resp

    def _modulus(self) -> float:
        """Tangent shear modulus G of the foam now (T/sqrt<A>_0): 1 / (J_s⁻¹)_γγ of the imposed-stress
        Jacobian J_s (the Schur complement G = d − cᵀJ⁻¹b of ``equilibrium.shear_modulus``), by GMRES with
        the factorisation in hand on the Jacobian of this state's linear response, when there are both."""
        a, r = self._anchor, self._resp
        if self.mode == "stress" and a is not None and r is not None and a.A.shape == r.J.shape:
            J = r.J  # the imposed-stress Jacobian of this state, from its linear response
            e = np.zeros(J.shape[0])
            e[-1] = 1.0
            x, _ = linsolve.krylov(J, e, a, rtol=RESPONSE_RTOL)
            if x is not None and x[-1] > 0:
                return float(1.0 / x[-1])
        return shear_modulus(self.foam)

    # --- events -----------------------------------------------------------------------------------
    def _t2_due(self, resp: Response):
        f = self.foam
        n = f.sides()
        few = n <= 3
        if not few.any():
            return None
        e, _ = _loop_films(f)
        owner = f.loop_owner()
        short = (resp.L[e] < self.lc) & ((resp.film_rate[e] < 0) | (resp.L[e] < 1e-9))
        has_short = np.bincount(owner[short], minlength=f.n_bubbles) > 0
        due = few & ((f.target_area <= self.a_min) | has_short)
        if not due.any():
            return None
        cand = np.flatnonzero(due)
        return int(cand[np.argmin(f.target_area[cand])])

    def _t1_due(self, resp: Response) -> list[int]:
        f = self.foam
        short = (resp.L < self.lc) & ((resp.film_rate < 0) | (resp.L < 1e-9))
        if not short.any():
            return []
        eb = f.edge_bubbles()
        n = f.sides()
        cand = np.flatnonzero(short & (n[eb[:, 0]] > 3) & (n[eb[:, 1]] > 3))
        return [int(e) for e in cand[np.argsort(resp.L[cand])]]

    def _do_t2(self, b: int) -> None:
        f = self.foam
        pre = f.copy()
        g_pre = self._modulus() if self.records_t1s else np.nan  # the G this event's δγ answers to
        g0, s0 = self.strain, self._stress_now()
        x = wrap_points(f, _bubble_centre(f, b))[0]
        rec = dict(time=self.time, x=float(x[0]), y=float(x[1]), area=float(f.target_area[b]),
                   sides=int(f.sides()[b]), bubble_id=int(f.bubble_id[b]), stress=s0)
        t2(f, b)
        self._invalidate()
        res = self._relax()
        group = self._next_group()
        self.t2s.append(T2Record(delta_gamma=self.strain - g0, n_t1=len(res.t1s), group=group, **rec))
        self._record_t1s(pre, res.t1s, g0, s0, group, after_t2=True, modulus=g_pre)
        self._after_event("t2")

    def _do_t1(self, cand: list[int]) -> bool:
        """T1 on the first candidate that allows one, then relax. If the relaxation fails, the T1 is
        tried again from the state before with a shorter new film (``t1_retry`` factors of lc)."""
        f = self.foam
        pre = f.copy()
        g_pre = self._modulus() if self.records_t1s else np.nan
        g0, s0 = self.strain, self._stress_now()
        for e in cand:
            try:
                L, R, P, Q, *_ = t1_bubbles(f, e)
            except TopologyError:
                continue
            quad = frozenset(int(f.bubble_id[k]) for k in (L, R, P, Q))
            nflip = self._flips.get(quad, 0)
            lengths = [self.t1_factor * self.lc * 1.5 ** min(nflip, 6)] + [k * self.lc for k in self.t1_retry]
            err = None
            for new_length in lengths:
                trial = pre.copy()
                try:
                    done = t1(trial, e, new_length)
                except TopologyError:
                    break
                try:
                    res = self._relax(trial)
                except ConvergenceError as exc:
                    err = exc
                    continue
                _adopt(f, trial)
                self._flips[quad] = nflip + 1
                # one T1 per event, so each has its own strain jump; others due follow at once
                self._record_t1s(pre, [done] + res.t1s, g0, s0, self._next_group(), after_t2=False,
                                 modulus=g_pre)
                self._after_event("t1")
                return True
            if err is not None:
                raise ConvergenceError(f"relaxation after a T1 on film {e} at t = {self.time:.6g} failed "
                                       f"for new film lengths {', '.join(f'{x:.3g}' for x in lengths)}: {err}")
        return False

    def _record_t1s(self, pre: Foam, results, g0, s0, group, after_t2, modulus=float("nan")):
        """Record the T1s of one event whose net effect survived the relaxation (not swapped back)."""
        if not results:
            return
        f = self.foam
        dgamma = self.strain - g0
        geo = foam_arcs(f)
        sides = f.sides()
        pre_index = {int(k): i for i, k in enumerate(pre.bubble_id)}
        now_index = {int(k): i for i, k in enumerate(f.bubble_id)}
        pre_pairs, post_pairs = _neighbour_pairs(pre), _neighbour_pairs(f)
        pre_area = bubble_areas(pre)
        pre_sides = pre.sides()
        recs, seen = [], set()
        for r in results:
            ids = [int(f.bubble_id[k]) for k in (r.L, r.R, r.P, r.Q)]  # T1s keep bubble indices
            lose, gain = frozenset(ids[:2]), frozenset(ids[2:])
            if any(i not in pre_index for i in ids) or (lose | gain) in seen:
                continue
            if not (lose in pre_pairs and gain not in pre_pairs and gain in post_pairs
                    and lose not in post_pairs):
                self.reverted += 1
                continue
            seen.add(lose | gain)
            iL, iR = pre_index[ids[0]], pre_index[ids[1]]
            small, other = (0, 1) if pre_area[iL] <= pre_area[iR] else (1, 0)
            order = [ids[small], ids[other], ids[2], ids[3]]
            _, v = np.linalg.eigh(bubble_film_stress(pre, pre_index[order[0]]))
            alpha_b = float(fold_angle(np.arctan2(v[1, -1], v[0, -1])))
            film = _film_between(f, now_index[ids[2]], now_index[ids[3]], r.film)
            c = f.chords()[film]
            xw = wrap_points(f, f.pos[f.edges[film, 0]] + 0.5 * c)[0]
            recs.append(T1Record(
                time=self.time, x=float(xw[0]), y=float(xw[1]), length=float(geo.length[film]),
                alpha=float(fold_angle(np.arctan2(c[1], c[0]))), delta_gamma=float(dgamma),
                alpha_b=alpha_b, sides_before=tuple(int(pre_sides[pre_index[i]]) for i in order),
                sides_after=tuple(int(sides[now_index[i]]) for i in order),
                stress=float(s0), group=group, group_size=0, after_t2=after_t2, bubble_ids=tuple(order),
                shear_modulus=float(modulus)))
        for rec in recs:
            rec.group_size = len(recs)
        self.t1s.extend(recs)

    def _next_group(self) -> int:
        self._groups += 1
        return self._groups - 1

    def _after_event(self, kind: str) -> None:
        if self.check:
            from .network import check_invariants

            check_invariants(self.foam, area_tol=1e-9)
        self._remap()
        self._point(kind)

    # --- a coarsening step ------------------------------------------------------------------------
    def _dt(self, resp: Response) -> float:
        f = self.foam
        rates = resp.area_rate
        dt = self.dt_max
        shrink = rates < 0
        if shrink.any():
            dt = min(dt, float(np.min(self.max_area_change * f.target_area[shrink] / -rates[shrink])))
        few = shrink & (f.sides() <= 3)
        if few.any():
            dt = min(dt, float(np.min((f.target_area[few] - self.a_min) / -rates[few])))
        fr = resp.film_rate
        down = fr < 0
        if down.any():
            L = resp.L[down]
            goal = np.where(L > self.lc, L - self.theta * self.lc, 0.5 * L)
            dt = min(dt, float(np.min(goal / -fr[down])))
        return max(dt, 0.0)

    def _step(self, resp: Response) -> None:
        f = self.foam
        prob = self._problem()
        dt = self._dt(resp)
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
            info = solve(f, self.mode, self.sigma, tol=self.tol, prob=prob, raise_on_fail=False,
                         factor=resp.factor)
            ok = info.converged and np.all(np.einsum("ij,ij->i", f.chords(), c_old) > 0)
            if ok and abs(f.box.gamma - saved[2]) > self.max_strain_change:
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
        self.time += dt
        self.steps += 1
        self._resp = None
        self._remap()
        self._point("step")

    # --- helpers ------------------------------------------------------------------------------
    def _relax(self, foam: Foam | None = None):
        try:
            res = _relax(self.foam if foam is None else foam, self.mode, self.sigma, lc=self.lc, tol=self.tol,
                        t1_factor=self.t1_factor, max_strain_change=self.max_strain_change)
        finally:
            self._invalidate()
        # the last factorisation of the relaxation (at the new topology, close to the new equilibrium)
        # preconditions the linear response that follows
        self._anchor = res.info.factor
        return res

    def _remap(self) -> None:
        d = remap_box(self.foam, self.remap_limit)
        if d:
            self.strain_offset += d
            self._invalidate()

    def _stress_now(self) -> float:
        return float(self.sigma) if self.mode == "stress" else float(stress_tensor(self.foam)[0, 1])

    def _point(self, kind: str) -> None:
        f = self.foam
        self.series.append(SeriesPoint(self.time, self.strain, f.n_bubbles, f.box.area / f.n_bubbles,
                                       float(stress_tensor(f)[0, 1]), kind))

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
                t1(f, e, self.t1_factor * self.lc)
            except TopologyError:
                eb = f.edge_bubbles()[e]
                b = int(eb[np.argmin(f.sides()[eb])])
                t2(f, b)
            self._invalidate()


def _adopt(foam: Foam, other: Foam) -> None:
    """Make ``foam`` (in place, so references to it stay valid) the state of ``other``."""
    for k, v in vars(other).items():
        setattr(foam, k, v)


def _loop_films(foam: Foam):
    s = foam.loops
    return np.where(s >= 0, s, ~s), s >= 0


def _neighbour_pairs(foam: Foam) -> set:
    """Unordered pairs of bubble ids that share a film."""
    eb = foam.bubble_id[foam.edge_bubbles()]
    return {frozenset(p) for p in eb.tolist()}


def _film_between(foam: Foam, a: int, b: int, hint: int) -> int:
    """A film between bubbles a and b (``hint`` if it is one)."""
    eb = foam.edge_bubbles()
    if {int(eb[hint, 0]), int(eb[hint, 1])} == {a, b}:
        return int(hint)
    hit = np.flatnonzero(((eb[:, 0] == a) & (eb[:, 1] == b)) | ((eb[:, 0] == b) & (eb[:, 1] == a)))
    return int(hit[0])


def _bubble_centre(foam: Foam, b: int) -> np.ndarray:
    """Mean of a bubble's vertices, unwrapped around its loop (a point inside small convex bubbles)."""
    from .network import signed_chords

    sc = signed_chords(foam)[foam.ptr[b]:foam.ptr[b + 1]]
    s = foam.loops[foam.ptr[b]]
    e = s if s >= 0 else ~s
    start = foam.pos[foam.edges[e, 0]] if s >= 0 else foam.pos[foam.edges[e, 1]]
    pts = start + np.cumsum(sc, axis=0) - sc
    return pts.mean(axis=0)
