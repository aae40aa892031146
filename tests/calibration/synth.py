"""Synthetic creep runs with known parameters, shaped like ``calibrate.creep.creep_dataset``.

Per sample s a foam-to-foam spread of the dipole slope, k_s = k (1 + spread ε_s), so T1s of one sample
are correlated (the reason the fits bootstrap over samples). T1 times: a Poisson process of rate per
area R0 (1 + t/τ)^−β on a cell of area ``n0``; λ gamma-distributed; α from one of the two α laws;
δγ = k_s λ sin 2α + noise; α_B = α + noise (folded); the small bubble 4 → 3 with probability f43.
"""
import numpy as np
import xarray as xr

TRUE = dict(k=0.004, chi=2.0, R0=0.02, tau=5.0, beta=1.5, lam=0.3, G=0.41, f43=0.85)


def alpha_law(rng, n, law, chi, sigma):
    if law == "halves":
        plus = rng.random(n) < 0.5 * (1 + chi * sigma)
        mag = rng.random(n) * np.pi / 2
        return np.where(plus, mag, -mag)
    a0 = rng.random(n) * np.pi / 2
    keep = rng.random(n) < 0.5 * (1 + (np.pi * chi / 2) * sigma * np.sin(2 * a0))
    return np.where(keep, a0, a0 - np.pi / 2)


def fold(a):
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


def creep_run(rng, sigma, *, law="halves", n0=100, duration=40.0, k=TRUE["k"], chi=TRUE["chi"], R0=TRUE["R0"],
              tau=TRUE["tau"], beta=TRUE["beta"], lam=TRUE["lam"], G=TRUE["G"], f43=TRUE["f43"], noise=2e-4,
              corrupt=0.1, ab_noise=0.05, g_decay=0.0):
    """One synthetic creep Dataset at imposed stress ``sigma`` with slope ``k`` (already per sample).

    ``g_decay`` > 0: the foam's modulus falls as G(t) = G (1 + g_decay t)^(−1/2) (bubbles growing as t)
    and each step is δγ = k (G / G(t)) λ sin 2α (the dipole strength fixed, the modulus softer)."""
    area = float(n0)
    big = area * R0 * tau * ((1 + duration / tau) ** (1 - beta) - 1) / (1 - beta)
    n = rng.poisson(big)
    u = np.sort(rng.random(n)) * big
    t = tau * ((1 + u * (1 - beta) / (area * R0 * tau)) ** (1 / (1 - beta)) - 1)
    lamv = rng.gamma(3.0, lam / 3.0, n)
    alpha = alpha_law(rng, n, law, chi, sigma)
    Gt = G * (1 + g_decay * t) ** -0.5
    dg = k * (G / Gt) * lamv * np.sin(2 * alpha) + noise * rng.standard_normal(n)
    bad = rng.random(n) < corrupt  # T1s after a T2: their δγ is the event's, not theirs
    dg[bad] *= 3.0
    ab = fold(alpha + ab_noise * rng.standard_normal(n))
    sb = np.full((n, 4), 5, np.int32)
    sb[:, 0] = np.where(rng.random(n) < f43, 4, 5)
    sa = sb + np.array([-1, -1, 1, 1], np.int32)
    time = np.concatenate([[0.0], t, [duration]])
    strain = np.concatenate([[0.0], np.cumsum(dg), [dg.sum()]])
    bubbles = np.round(np.linspace(n0, n0 // 2, len(time))).astype(np.int32)

    def v(dim, x, units):
        return (dim, x, {"units": units, "long_name": "synthetic"})

    return xr.Dataset({
        "time": v("step", time, "1/(kappa T)"), "strain": v("step", strain, "1"),
        "bubbles": v("step", bubbles, "1"), "mean_area": v("step", area / bubbles, "<A>_0"),
        "stress": v("step", np.full(len(time), sigma), "T/sqrt(<A>_0)"),
        "t1_time": v("t1", t, "1/(kappa T)"), "t1_x": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"),
        "t1_y": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"), "lambda": v("t1", lamv, "sqrt(<A>_0)"),
        "alpha": v("t1", alpha, "rad"), "delta_gamma": v("t1", dg, "1"), "alpha_b": v("t1", ab, "rad"),
        "sides_before": (("t1", "t1_bubble"), sb, {"units": "1"}),
        "sides_after": (("t1", "t1_bubble"), sa, {"units": "1"}),
        "t1_stress": v("t1", np.full(n, sigma), "T/sqrt(<A>_0)"),
        "t1_group": v("t1", np.arange(n, dtype=np.int32), "1"),
        "t1_group_size": v("t1", np.ones(n, np.int32), "1"),
        "t1_after_t2": v("t1", bad.astype(np.int8), "1"),
        "t1_shear_modulus": v("t1", Gt, "T/sqrt(<A>_0)"),
        "imposed_stress": ((), float(sigma), {"units": "T/sqrt(<A>_0)"}),
        "shear_modulus": ((), float(G), {"units": "T/sqrt(<A>_0)"}),
    }, coords={"t1_bubble": ("t1_bubble", ["small", "other", "gain_a", "gain_b"])})


def ensemble(seed, samples=8, stresses=(-0.1, 0.0, 0.1), law="halves", spread=0.1, sigma_y=0.24, **kw):
    """Creep Datasets of ``samples`` foams × ``stresses``, and the per-sample G, σ_y: pool_runs arguments."""
    rng = np.random.default_rng(seed)
    k = kw.pop("k", TRUE["k"])
    G = kw.pop("G", TRUE["G"])
    dss, smp, frac = [], [], []
    Gs = G * (1 + 0.01 * rng.standard_normal(samples))
    for s in range(samples):
        ks = k * (1 + spread * rng.standard_normal())
        for sig in stresses:
            dss.append(creep_run(rng, sig, law=law, k=ks, G=Gs[s], **kw))
            smp.append(s)
            frac.append(sig / sigma_y)
    sy = sigma_y * (1 + 0.02 * rng.standard_normal(samples))
    return dss, smp, frac, Gs, sy, np.full(samples, 0.005)
