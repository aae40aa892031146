"""The estimators both scales share (mesofoam.estimators), on synthetic event tables with known answers,
and the two readers (bubble T1 table, lattice event table) giving the same events."""
import math

import numpy as np
import pytest
import xarray as xr

from mesofoam import estimators as est


def _events(x, y, alpha, box=(10.0, 10.0), step=None):
    n = len(alpha)
    return est.Events(np.arange(n, dtype=float), np.asarray(x, float), np.asarray(y, float), np.asarray(alpha, float),
                      np.zeros(n) if step is None else np.asarray(step, float), box)


def test_memory_of_places_that_alternate_is_minus_one_and_of_independent_ones_zero():
    rng = np.random.default_rng(1)
    m = 4000  # m places, two events each, the second undoing the first (alpha -> -alpha)
    px, py = rng.random(m) * 100, rng.random(m) * 100
    a = rng.random(m) * np.pi - np.pi / 2
    order = rng.permutation(2 * m)  # interleave in time, the first of each pair always earlier
    x, y, al = np.empty(2 * m), np.empty(2 * m), np.empty(2 * m)
    first, second = np.sort(order[:m]), np.sort(order[m:])
    x[first], y[first], al[first] = px, py, a
    x[second], y[second], al[second] = px, py, -a
    rho, pairs = est.memory(_events(x, y, al, box=(100.0, 100.0)), radius=1e-6)
    assert pairs == m and rho == pytest.approx(-1.0, abs=1e-12)
    # independent orientations at the same places: zero within 4 standard errors
    al2 = rng.random(2 * m) * np.pi - np.pi / 2
    rho, pairs = est.memory(_events(x, y, al2, box=(100.0, 100.0)), radius=1e-6)
    assert abs(rho) < 4 / math.sqrt(pairs)


def test_memory_uses_the_next_event_only_and_the_periodic_box():
    # one place visited three times (+45°, -45°, +45°) across the periodic boundary: pairs (0,1), (1,2)
    ev = _events([9.99, 0.005, 9.995, 5.0], [0.0, 0.0, 0.0, 5.0], [np.pi / 4, -np.pi / 4, np.pi / 4, 0.3])
    rho, pairs = est.memory(ev, radius=0.1)
    assert pairs == 2 and math.isnan(rho)  # below 3 pairs: no number


def test_quadrupole_of_events_that_follow_the_earlier_field():
    """Each event i sits at distance r_k from event i-1 at angle θ, with sin 2α_i = sin(2α_{i-1} − 4θ):
    Q = Var(sin(2α_j − 4θ)) = 1/2 in the bin of r_k, nothing in the other bins (window 1)."""
    rng = np.random.default_rng(2)
    n, r = 20000, 2.0
    x, y, a = np.zeros(n), np.zeros(n), np.zeros(n)
    a[0] = 0.3
    for i in range(1, n):
        th = rng.random() * 2 * np.pi
        x[i], y[i] = x[i - 1] + r * np.cos(th), y[i - 1] + r * np.sin(th)
        target = np.sin(2 * a[i - 1] - 4 * th)
        a[i] = 0.5 * np.arcsin(target) if rng.random() < 0.5 else np.sign(target) * np.pi / 2 - 0.5 * np.arcsin(target)
    ev = _events(x, y, a, box=(1e6, 1e6))
    centres, Q, err = est.quadrupole(ev, window=1)
    k = int(np.digitize(r, est.R_BINS) - 1)
    assert Q[k] == pytest.approx(0.5, abs=5 * err[k] + 0.01)
    assert all(np.isnan(Q[i]) for i in range(len(Q)) if i != k)


def test_quadrupole_is_zero_for_independent_orientations():
    rng = np.random.default_rng(3)
    n = 20000
    ev = _events(rng.random(n) * 50, rng.random(n) * 50, rng.random(n) * np.pi - np.pi / 2, box=(50.0, 50.0))
    _, Q, err = est.quadrupole(ev, window=50)
    ok = np.isfinite(Q)
    assert np.all(np.abs(Q[ok]) < 4 * err[ok] + 1e-3)


def test_p_plus_and_steps():
    ev = _events([0, 1, 2, 3], [0, 0, 0, 0], [0.1, -0.2, 0.3, 0.4], step=[0.1, -0.1, 0.2, 0.2])
    p, e = est.p_plus(ev)
    assert p == 0.75 and e == pytest.approx(math.sqrt(0.75 * 0.25 / 4))
    h = est.step_histogram(ev, np.array([-0.15, 0.0, 0.15, 0.25]))
    assert np.sum(h * np.diff([-0.15, 0.0, 0.15, 0.25])) == pytest.approx(1.0)


def test_the_two_readers_agree():
    """A lattice event table and the same events written as a bubble T1 table give the same Events (in
    √⟨A⟩₀) and the same statistics; the lattice's same-site memory equals a per-site reference."""
    rng = np.random.default_rng(4)
    L, n, site_area = 8, 3000, 4.0
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    alpha = rng.random(n) * np.pi - np.pi / 2
    lat = xr.Dataset({"event_time": ("event", np.sort(rng.random(n))), "event_x": ("event", ix),
                      "event_y": ("event", iy), "alpha": ("event", alpha), "strength": ("event", np.full(n, 0.5))},
                     attrs={"run_L": L, "param_site_area": site_area, "param_G": 0.4})
    a = math.sqrt(site_area)
    amp = 0.5 / (4 * 0.4 * site_area)
    bub = xr.Dataset({"t1_time": ("t1", lat.event_time.values), "t1_x": ("t1", ix * a), "t1_y": ("t1", iy * a),
                      "alpha": ("t1", alpha), "delta_gamma": ("t1", 2 * amp * np.sin(2 * alpha) / L**2),
                      "mean_area": ("step", [1.0]), "bubbles": ("step", [int(L * L * site_area)])})
    e1, e2 = est.from_lattice(lat, unit="physical"), est.from_bubble(bub)
    for f in ("time", "x", "y", "alpha", "step"):
        np.testing.assert_allclose(getattr(e1, f), getattr(e2, f), rtol=1e-14)
    assert e1.box == pytest.approx(e2.box)
    assert est.memory(e1, a / 2) == est.memory(e2, a / 2)
    # reference: successive events at the same site, by sorting on (site, time)
    site = iy * L + ix
    o = np.lexsort((np.arange(n), site))
    same = site[o][1:] == site[o][:-1]
    s = np.sin(2 * alpha)
    ref = np.corrcoef(s[o][1:][same], s[o][:-1][same])[0, 1]
    rho, pairs = est.memory(est.from_lattice(lat), radius=0.5)
    assert pairs == int(same.sum()) and rho == pytest.approx(ref, abs=1e-12)


def _biased_runs(rng, sigmas, b, c, sd, n=3000, runs_per=8):
    """Runs whose events take α > 0 with probability ½(1 + b σ + c (s − σ)), s − σ ~ N(0, sd²)."""
    runs, sig = [], []
    for g in sigmas:
        for _ in range(runs_per):
            d = rng.normal(0.0, sd, n)
            plus = rng.random(n) < 0.5 * (1 + b * g + c * d)
            alpha = np.where(plus, 1.0, -1.0) * rng.uniform(0.05, np.pi / 2 - 0.05, n)
            ev = est.Events(np.arange(n, dtype=float), np.zeros(n), np.zeros(n), alpha, np.zeros(n), (1.0, 1.0), g + d)
            runs.append(ev)
            sig.append(g)
    return runs, np.array(sig)


def test_stress_response_finds_the_global_and_local_susceptibilities():
    """sign(sin 2α) has mean P+ − P− = b σ + c (s − σ): the fit returns b, c and the spread of s − σ
    within 3 standard errors, and the errors are of the size the scatter of independent draws has."""
    rng = np.random.default_rng(4)
    runs, sig = _biased_runs(rng, (-0.06, 0.0, 0.06), b=5.0, c=8.0, sd=0.03)
    sums = np.array([est.stress_sums(ev.alpha, ev.stress, g) for ev, g in zip(runs, sig)])
    r = est.stress_response(sums, sig, n_boot=200)
    assert abs(r["chi_global"] - 5.0) < 3 * r["chi_global_err"] and r["chi_global_err"] < 0.5
    assert abs(r["chi_local"] - 8.0) < 3 * r["chi_local_err"] and r["chi_local_err"] < 1.0
    assert abs(r["intercept"]) < 3 * r["intercept_err"]
    assert r["local_sd"] == pytest.approx(0.03, rel=0.02)
    # no local bias: c is zero within its error; one stress only: no global susceptibility
    runs, sig = _biased_runs(rng, (0.05,), b=5.0, c=0.0, sd=0.03)
    r = est.stress_response(np.array([est.stress_sums(ev.alpha, ev.stress, g) for ev, g in zip(runs, sig)]), sig, n_boot=200)
    assert abs(r["chi_local"]) < 3 * r["chi_local_err"] and math.isnan(r["chi_global"])
    assert r["intercept"] == pytest.approx(0.25, abs=3 * r["intercept_err"])


def test_stress_sums_skip_events_without_a_local_stress():
    ev = _events([0, 0, 0], [0, 0, 0], [0.3, -0.3, 0.2])
    assert est.stress_sums(ev.alpha, ev.stress, 0.1)[0] == 0  # no stress column: NaN, nothing summed
    ev = est.Events(ev.time, ev.x, ev.y, ev.alpha, ev.step, ev.box, np.array([0.2, np.nan, 0.0]))
    np.testing.assert_allclose(est.stress_sums(ev.alpha, ev.stress, 0.1), [2, 0.0, 0.02, 2.0, 0.0], atol=1e-15)
    assert len(ev.select(np.array([True, False, True]))) == 2 and ev.select(slice(1, None)).stress[1] == 0.0


def test_stress_response_of_mean_field_has_no_local_departure():
    """Mean field reads the imposed stress everywhere: s − σ = 0, so only the global χ is fitted."""
    rng = np.random.default_rng(9)
    runs, sig = _biased_runs(rng, (-0.06, 0.06), b=5.0, c=0.0, sd=0.0)
    r = est.stress_response(np.array([est.stress_sums(ev.alpha, ev.stress, g) for ev, g in zip(runs, sig)]), sig,
                            n_boot=100)
    assert r["local_sd"] == 0 and math.isnan(r["chi_local"])
    assert abs(r["chi_global"] - 5.0) < 3 * r["chi_global_err"] and r["chi_global_err"] < 0.5


def _shaped(rng, pm_of_s, n=20000, s_max=0.15):
    """Orientations drawn with P+ − P− = ``pm_of_s``(s) at stresses s uniform in (−s_max, s_max)."""
    s = rng.uniform(-s_max, s_max, n)
    plus = rng.random(n) < 0.5 * (1 + pm_of_s(s))
    return np.where(plus, 1.0, -1.0) * rng.uniform(0.05, np.pi / 2 - 0.05, n), s


def test_bias_shape_recovers_the_shape_and_slope_it_was_drawn_with():
    """Drawn from tanh(6 s) the tanh fit finds χ = 6 within 3 errors and is the likelier shape; drawn from
    the linear rule 5 s it is the other way round; the errors are the scatter of repeated draws."""
    rng = np.random.default_rng(21)
    r = est.bias_shape(*_shaped(rng, lambda s: np.tanh(6 * s)))
    assert abs(r["tanh"]["chi"] - 6.0) < 3 * r["tanh"]["chi_err"] and r["tanh"]["chi_err"] < 0.3
    assert r["tanh"]["loglik"] > r["linear"]["loglik"] + 5
    assert r["linear"]["chi"] < r["tanh"]["chi"]  # a straight line through a curve that turns over is flatter
    r = est.bias_shape(*_shaped(rng, lambda s: 5 * s))
    assert abs(r["linear"]["chi"] - 5.0) < 3 * r["linear"]["chi_err"]
    assert r["linear"]["loglik"] > r["tanh"]["loglik"] + 5
    chis = [est.bias_shape(*_shaped(rng, lambda s: 5 * s, n=5000))["linear"] for _ in range(12)]
    sd = np.std([c["chi"] for c in chis], ddof=1)
    assert 0.6 < np.mean([c["chi_err"] for c in chis]) / sd < 1.6


def test_bias_shape_skips_events_without_a_stress_and_finds_no_bias_in_unbiased_ones():
    rng = np.random.default_rng(5)
    alpha, s = _shaped(rng, lambda s: 0 * s, n=8000)
    s[:100] = np.nan
    r = est.bias_shape(alpha, s)
    for shape in est.BIAS_SHAPES:
        assert abs(r[shape]["chi"]) < 3 * r[shape]["chi_err"]
    # NaN stresses are skipped: the same as the events that have one
    assert est.bias_shape(alpha[100:], s[100:])["tanh"]["loglik"] == pytest.approx(r["tanh"]["loglik"], abs=1e-9)


def _tables(rng, K, n, step, offset_sd=0.0, poisson=False):
    """K runs of independent steps (normal, mean ``step``, sd 1e-3), each with its own offset (sd ``offset_sd``)
    added to all its steps; counts n or Poisson(n)."""
    out = []
    for _ in range(K):
        m = rng.poisson(n) if poisson else n
        s = step + 1e-3 * rng.standard_normal(m) + offset_sd * rng.standard_normal()
        out.append(est.step_sums(_events(np.zeros(m), np.zeros(m), np.zeros(m), step=s)))
    return np.array(out)


def test_step_dispersion_of_independent_steps_is_one_with_uncorrelated_halves():
    # Poisson counts with a mean step as large as the steps' sd: the count's own spread is part of what
    # independent steps give, and the halves (about the pooled mean) do not share the count
    S = _tables(np.random.default_rng(3), 400, 300, 1e-3, poisson=True)
    d = est.step_dispersion(S)
    assert d["ratio_err"] == pytest.approx(1 / math.sqrt(798))
    assert d["ratio"] == pytest.approx(1.0, abs=3 * d["ratio_err"])
    assert abs(d["halves"]) < 3 * d["halves_err"]
    # without the count's term the same runs would look over-dispersed: Var(sum) = n 1e-6 + n (1e-3)^2
    naive = S[:, 1].std(ddof=1) / (math.sqrt(S[:, 0].mean()) * 1e-3)
    assert naive == pytest.approx(math.sqrt(2), abs=4 * d["ratio_err"] * math.sqrt(2))


def test_step_dispersion_of_a_bias_each_run_keeps():
    rng = np.random.default_rng(8)
    # an offset tau per run shared by its n steps (each of variance 1e-6 about it): Var(sum) = n 1e-6 + n^2 tau^2
    # and the pooled step variance is var = 1e-6 + tau^2, so ratio^2 = (n 1e-6 + n^2 tau^2) / (n var)
    n, tau, K = 200, 1e-4, 600
    d = est.step_dispersion(_tables(rng, K, n, 0.0, offset_sd=tau))
    expect = math.sqrt((n * 1e-6 + n**2 * tau**2) / (n * (1e-6 + tau**2)))
    assert expect > 1.6 and d["ratio"] == pytest.approx(expect, abs=4 * expect * d["ratio_err"])
    # the two halves of h = n/2 steps share the offset: corr = h^2 tau^2 / (h 1e-6 + h^2 tau^2) = 1/2 here;
    # compared in Fisher's z, whose error is 1/sqrt(K - 3) at any correlation
    h = n / 2
    rho = h**2 * tau**2 / (h * 1e-6 + h**2 * tau**2)
    assert abs(math.atanh(d["halves"]) - math.atanh(rho)) < 4 * d["halves_err"]


def test_step_dispersion_of_alternating_steps_is_below_one():
    # each run's steps alternate +a, -a (an even count): every sum is 0 whatever a run does, ratio 0
    runs = []
    for k in range(6):
        s = np.tile([1e-3 * (1 + 0.1 * k), -1e-3 * (1 + 0.1 * k)], 50)
        runs.append(est.step_sums(_events(np.zeros(100), np.zeros(100), np.zeros(100), step=s)))
    assert est.step_dispersion(runs)["ratio"] == pytest.approx(0.0, abs=1e-9)


def test_step_dispersion_needs_three_runs_and_four_for_the_halves_and_takes_empty_runs():
    rng = np.random.default_rng(9)
    assert all(math.isnan(v) for v in est.step_dispersion(_tables(rng, 2, 50, 0.0)).values())
    d = est.step_dispersion(_tables(rng, 3, 50, 0.0))
    assert math.isfinite(d["ratio"]) and math.isnan(d["halves"]) and math.isnan(d["halves_err"])
    empty = est.step_sums(_events([], [], [], step=[]))
    assert empty.tolist() == [0.0, 0.0, 0.0, 0.0]
    d = est.step_dispersion(np.vstack([_tables(rng, 5, 50, 0.0), empty]))
    assert math.isfinite(d["ratio"]) and math.isfinite(d["halves"])
