"""What elastic interactions change against mean field: creep rate, local stress, event correlations.

    .venv/bin/python -m mesofoam.lattice.analysis        # the numbers of docs/lattice.md (~1 min)

Each comparison runs the same material, stress and seed with ``mean_field`` and with
``elastic_interactions`` and reports, over the second half of the run (past the transient in which
the stress field builds up):

- the creep rate γ̇ and its ratio to mean field's (and to Eq. 7, which mean field reproduces);
- the spread of the local stress s2 at events and the fraction of events whose two-state
  probability is clipped at 0 or 1 (where the linear law saturates);
- same-site memory: ⟨sin 2α_i sin 2α_j⟩ for successive events j → i at the same site, over ⟨sin² 2α⟩;
- the quadrupolar correlation Q(r) = ⟨sin 2α_i sin(2α_j − 4θ_ij)⟩ for pairs j < i closer than a window
  of earlier events, at distance r: an earlier dipole raises s2 where sin(2α_j − 4θ) > 0, so Q > 0
  means later events follow the field of earlier ones. Mean field has Q = 0.
"""
from __future__ import annotations

import math

import numpy as np

from .effects import build_effects
from .engine import Engine, RunConfig
from .events import mean_sin2alpha
from .params import LatticeParams

MATERIAL = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, R=1.0, sigma_y=0.15)


def run(model: str, L: int, n: int, sigma: float, seed: int, **material):
    params = LatticeParams(**{**MATERIAL, **material})
    names = ["coarsening_events", "stress_bias", model]
    return Engine(RunConfig(L=L, n_events=n, sigma=sigma, seed=seed, series_points=200),
                  params, build_effects(names)).run(), params


def creep_rate(ds, start: float = 0.5):
    """γ̇ from a straight-line fit of strain against time over the last (1 − start) of the samples."""
    t, g = ds.time.values, ds.strain.values
    m = t >= start * t[-1]
    return float(np.polyfit(t[m], g[m], 1)[0])


def same_site_memory(ds):
    x, y = ds.event_x.values.astype(np.int64), ds.event_y.values.astype(np.int64)
    s = np.sin(2 * ds.alpha.values)
    site = y * (x.max() + 1) + x
    order = np.lexsort((np.arange(site.size), site))
    same = site[order][1:] == site[order][:-1]
    a, b = s[order][1:][same], s[order][:-1][same]
    return float(np.mean(a * b) / np.mean(s * s))


def quadrupole_correlation(ds, L, window=200, bins=(0.5, 1.5, 2.5, 4.5, 8.5, 16.5)):
    """Q(r) over pairs (j, i) with i − window ≤ j < i, binned in r (returns bin centres, Q, counts)."""
    x, y, a = ds.event_x.values.astype(float), ds.event_y.values.astype(float), ds.alpha.values
    n = a.size
    half = n // 2
    acc = np.zeros(len(bins) - 1)
    acc2 = np.zeros(len(bins) - 1)
    cnt = np.zeros(len(bins) - 1)
    for lag in range(1, window + 1):
        i = np.arange(half + lag, n)
        j = i - lag
        dx = (x[i] - x[j] + L / 2) % L - L / 2
        dy = (y[i] - y[j] + L / 2) % L - L / 2
        r = np.hypot(dx, dy)
        th = np.arctan2(dy, dx)
        v = np.sin(2 * a[i]) * np.sin(2 * a[j] - 4 * th)
        k = np.digitize(r, bins) - 1
        ok = (k >= 0) & (k < len(bins) - 1)
        acc += np.bincount(k[ok], weights=v[ok], minlength=len(bins) - 1)
        acc2 += np.bincount(k[ok], weights=v[ok] ** 2, minlength=len(bins) - 1)
        cnt += np.bincount(k[ok], minlength=len(bins) - 1)
    centres = 0.5 * (np.array(bins[1:]) + np.array(bins[:-1]))
    c = np.maximum(cnt, 1)
    mean = acc / c
    return centres, mean, np.sqrt(np.maximum(acc2 / c - mean**2, 0) / c)


def compare(L=128, n=400_000, sigma=0.015, seed=1, site_area=1.0):
    """One row of the comparison (see module doc)."""
    out = {"site_area": site_area, "L": L, "n": n, "sigma": sigma}
    for model in ("mean_field", "elastic_interactions"):
        ds, p = run(model, L, n, sigma, seed, site_area=site_area)
        key = "mf" if model == "mean_field" else "el"
        out[f"rate_{key}"] = creep_rate(ds)
        second = slice(n // 2, None)
        s2 = ds.local_s2.values[second]
        s1 = ds.local_s1.values[second]
        out[f"s2_sd_{key}"] = float(s2.std())
        a0 = np.where(ds.alpha.values[second] > 0, ds.alpha.values[second], ds.alpha.values[second] + np.pi / 2)
        pr = 0.5 * (1 + p.chi_tilde * (s1 * np.cos(2 * a0) + s2 * np.sin(2 * a0)))
        out[f"clipped_{key}"] = float(np.mean((pr < 0) | (pr > 1)))
        out[f"pplus_{key}"] = float(np.mean(ds.alpha.values[second] > 0))
        out[f"memory_{key}"] = same_site_memory(ds)
        r, q, qerr = quadrupole_correlation(ds, L)
        out[f"Q_{key}"], out[f"Qerr_{key}"] = q, qerr
        sa = np.sin(2 * ds.alpha.values[second])
        out[f"rate_relerr_{key}"] = math.sqrt(np.mean(sa**2) / (sa.size * np.mean(sa) ** 2) + 1 / sa.size)
        out["Q_r"] = r
        out["eigenstrain"] = p.eigenstrain(p.strength)
        out["eq7"] = p.R * p.strength * mean_sin2alpha("two_state", p.chi_law, 0.0, sigma) / (2 * p.G)
    return out


def main():
    rows = [compare(site_area=a) for a in (16.0, 4.0, 1.0)]
    print("| bubbles per site | eigenstrain per event | γ̇ mean field / Eq. 7 (± 1 s.e.) | γ̇ interactions / mean field "
          "| sd of local s2 / σ (int.) | clipped (int.) | P+ mean field | P+ int. | same-site memory MF | int. |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for o in rows:
        e_mf, e_el = o["rate_relerr_mf"], o["rate_relerr_el"]
        ratio = o["rate_el"] / o["rate_mf"]
        print(f"| {o['site_area']:g} | {o['eigenstrain']:.3g} | {o['rate_mf'] / o['eq7']:.3f} ± {e_mf * o['rate_mf'] / o['eq7']:.3f} | "
              f"{ratio:.3f} ± {ratio * math.hypot(e_mf, e_el):.3f} | {o['s2_sd_el'] / o['sigma']:.2f} | {o['clipped_el']:.3f} | "
              f"{o['pplus_mf']:.4f} | {o['pplus_el']:.4f} | {o['memory_mf']:+.3f} | {o['memory_el']:+.3f} |")
    print("\nQuadrupolar correlation Q(r) = <sin 2a_i sin(2a_j - 4 th_ij)> over the 200 previous events:\n")
    r = rows[0]["Q_r"]
    print("| bubbles per site | model | " + " | ".join(f"r≈{x:g}" for x in r) + " |")
    print("| ---: | --- | " + " | ".join("---:" for _ in r) + " |")
    for o in rows:
        for key, name in (("mf", "mean field"), ("el", "interactions")):
            print(f"| {o['site_area']:g} | {name} | " + " | ".join(
                f"{v:+.4f} ± {e:.4f}" for v, e in zip(o[f"Q_{key}"], o[f"Qerr_{key}"])) + " |")
    return rows


if __name__ == "__main__":
    main()
