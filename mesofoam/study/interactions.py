"""What elastic interactions change against mean field, measured with the estimators of
``mesofoam.analysis`` (the same ones the pipeline, the sweeps and the studies use).

    .venv/bin/mesofoam study interactions        # the numbers of docs/lattice.md (~1 min on 2 cores)

Each comparison runs the same material, stress and seed with ``mean_field`` and with
``elastic_interactions`` at L = 128, 4e5 events, and reports, over the second half of the run (past the
transient in which the stress field builds up): the creep rate and its ratio to mean field's (and to
Eq. 7, which mean field reproduces), the spread of the local stress s2 at events, the fraction of events
whose two-state probability is clipped at 0 or 1, P+, the same-site memory (centred correlation of
sin 2α between successive events at one site) and the quadrupolar correlation Q(r).
"""
from __future__ import annotations

import math

import numpy as np

from .. import analysis as an
from ..core.contract import mean_sin2alpha
from ..lattice.config import RunConfig
from ..lattice.effects import build_effects
from ..lattice.engine import Engine
from ..lattice.params import LatticeParams

MATERIAL = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, R=1.0, sigma_y=0.15)
SITE_AREAS = (16.0, 4.0, 1.0)
WINDOW = 200


def run(model: str, L: int, n: int, sigma: float, seed: int, **material):
    params = LatticeParams(**{**MATERIAL, **material})
    effects = build_effects(["coarsening_events", "stress_bias", model])
    return Engine(RunConfig(L=L, n_events=n, sigma=sigma, seed=seed, series_points=200), params, effects).run(), params


def compare(L=128, n=400_000, sigma=0.015, seed=1, site_area=1.0) -> dict:
    """One row of the comparison (see the module docstring)."""
    out = {"site_area": site_area, "L": L, "n": n, "sigma": sigma}
    for model, key in (("mean_field", "mf"), ("elastic_interactions", "el")):
        ds, p = run(model, L, n, sigma, seed, site_area=site_area)
        rate = an.creep_rate(ds, start=0.5)
        st = an.event_statistics(ds, window=WINDOW, start=0.5)
        second = slice(n // 2, None)
        s1, s2 = ds.local_s1.values[second], ds.local_s2.values[second]
        a = ds.alpha.values[second]
        a0 = np.where(a > 0, a, a + np.pi / 2)
        pr = 0.5 * (1 + p.chi_law * (s1 * np.cos(2 * a0) + s2 * np.sin(2 * a0)))
        out.update({f"rate_{key}": rate.value, f"rate_err_{key}": rate.err, f"s2_sd_{key}": st["local_s2_sd"],
                    f"clipped_{key}": float(np.mean((pr < 0) | (pr > 1))), f"pplus_{key}": st["p_plus"],
                    f"memory_{key}": st["same_site_memory"], f"Q_{key}": st["Q"], f"Qerr_{key}": st["Q_err"]})
        out["Q_r"] = st["Q_r"]
        out["eigenstrain"] = p.eigenstrain(p.strength)
        out["eq7"] = p.R * p.strength * mean_sin2alpha(p.alpha_law, p.chi_law, 0.0, sigma) / (2 * p.G)
    return out


def tables(rows) -> str:
    lines = ["| bubbles per site | eigenstrain per event | γ̇ mean field / Eq. 7 | γ̇ interactions / mean field "
             "| sd of local s2 / σ (int.) | P clipped (int.) | P+ mean field | P+ interactions "
             "| same-site memory, mean field | interactions |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for o in rows:
        e_mf, e_el = o["rate_err_mf"] / o["rate_mf"], o["rate_err_el"] / o["rate_el"]
        ratio = o["rate_el"] / o["rate_mf"]
        lines.append(
            f"| {o['site_area']:g} | {o['eigenstrain']:.3g} | {o['rate_mf'] / o['eq7']:.3f} ± "
            f"{o['rate_err_mf'] / o['eq7']:.3f} | {ratio:.3f} ± {ratio * math.hypot(e_mf, e_el):.3f} | "
            f"{o['s2_sd_el'] / o['sigma']:.2f} | {o['clipped_el']:.3f} | {o['pplus_mf']:.4f} | {o['pplus_el']:.4f} | "
            f"{o['memory_mf']:+.3f} | {o['memory_el']:+.3f} |")
    r = rows[0]["Q_r"]
    lines += ["", f"Quadrupolar correlation Q(r) = cov(sin 2α_i, sin(2α_j − 4θ_ij)) over the {WINDOW} previous "
              "events:", "", "| bubbles per site | model | " + " | ".join(f"r ≈ {x:g}" for x in r) + " |",
              "| ---: | --- | " + " | ".join("---:" for _ in r) + " |"]
    for o in rows:
        for key, name in (("mf", "mean field"), ("el", "interactions")):
            lines.append(f"| {o['site_area']:g} | {name} | " + " | ".join(
                f"{v:+.4f} ± {e:.4f}" for v, e in zip(o[f"Q_{key}"], o[f"Qerr_{key}"])) + " |")
    return "\n".join(lines)


def main(log=print) -> list[dict]:
    rows = []
    for a in SITE_AREAS:
        rows.append(compare(site_area=a))
        log(f"site_area {a:g}: done")
    print(tables(rows))
    return rows


if __name__ == "__main__":
    main()
