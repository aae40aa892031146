"""The calibration's figures (matplotlib, Agg): the analogues of the seed paper's Figs 2a–4b, creep curves,
the T1 rate against foam age, and the distributions of λ and α. All drawn from the calibration Dataset.

λ is shown in the paper's unit, the mean bubble radius R0 = sqrt(<A>_0/π); stress over σ_y.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.io import save_figure
from ..core.stats import fold_angle
from .fit import LAMBDA_TO_R0


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _single(ds):
    return (ds.t1_group_size.values == 1) & (ds.t1_after_t2.values == 0)


def _levels(ds):
    sy = float(ds.sigma_y)
    lev = ds.stress_level.values
    return lev, sy, [f"σ = {s / sy:+.3g} σ_y" for s in lev]


def write_figures(ds, folder) -> list[Path]:
    """Write the PNG figures of calibration Dataset ``ds`` into ``folder``; returns their paths."""
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lev, sy, labels = _levels(ds)
    cmap = plt.get_cmap("coolwarm")
    colours = [cmap(0.5 + 0.5 * (s / (np.abs(lev).max() or 1))) for s in lev]
    sel = _single(ds)
    lam, alpha, dg = ds["lambda"].values, ds.alpha.values, ds.delta_gamma.values
    stress = ds.t1_stress.values
    which = np.argmin(np.abs(stress[:, None] - lev[None, :]), axis=1)
    out = []

    def save(fig, name):
        fig.tight_layout()
        path = folder / name
        save_figure(fig, path, dpi=120)
        plt.close(fig)
        out.append(path)

    # Fig 2a: δγ against α
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for i, (c, lab) in enumerate(zip(colours, labels)):
        m = sel & (which == i)
        ax.plot(np.degrees(alpha[m]), dg[m], ".", ms=3, color=c, label=lab)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="α of the new film (degrees)", ylabel="strain step δγ (1)", xlim=(-90, 90),
           title="Fig. 2a: strain step against T1 orientation")
    ax.legend(fontsize=7)
    save(fig, "fig2a_delta_gamma_vs_alpha.png")

    # Fig 2b: P+ and P- per stress
    fig, ax = plt.subplots(figsize=(5, 4))
    x = lev / sy
    ax.errorbar(x, ds.p_plus.values, ds.p_err.values, fmt="o", label="P+ (α > 0)")
    ax.errorbar(x, ds.p_minus.values, ds.p_err.values, fmt="s", label="P− (α < 0)")
    ax.set(xlabel="imposed stress σ / σ_y (1)", ylabel="probability (1)", title="Fig. 2b: P+ and P−")
    ax.legend()
    save(fig, "fig2b_p_plus_minus.png")

    # Fig 3a: δγ against λ sin 2α, λ in R0
    fig, ax = plt.subplots(figsize=(5, 4))
    xr0 = lam * LAMBDA_TO_R0 * np.sin(2 * alpha)
    ax.plot(xr0[sel], dg[sel], ".", ms=3, color="0.3")
    xx = np.linspace(xr0[sel].min(), xr0[sel].max(), 2)
    ax.plot(xx, float(ds.k_R0) * xx, "r-",
            label=f"slope {float(ds.k_R0):.4f} ± {float(ds.k_R0_err):.1g} (paper 0.0021)")
    ax.set(xlabel="λ sin 2α (λ in R0 = sqrt(<A>_0/π))", ylabel="strain step δγ (1)",
           title="Fig. 3a: Eq. 6")
    ax.legend(fontsize=8)
    save(fig, "fig3a_delta_gamma_vs_lambda_sin2alpha.png")

    # Fig 3b: binned δγ / sin 2α against λ
    fig, ax = plt.subplots(figsize=(5, 4))
    lb = ds.lambda_bin.values * LAMBDA_TO_R0
    ax.errorbar(lb, ds.binned_mean.values, ds.binned_sem.values, fmt="o")
    kb = float(ds.k_binned_R0)
    b0 = np.polyfit(lb, ds.binned_mean.values, 1)[1]
    xx = np.array([0, lb.max() * 1.05])
    ax.plot(xx, kb * xx + b0, "r-", label=f"slope {kb:.4f} ± {float(ds.k_binned_R0_err):.1g} (paper 0.0022)")
    ax.set(xlabel="λ of the new film (R0)", ylabel="binned δγ / sin 2α (1)", title="Fig. 3b")
    ax.legend(fontsize=8)
    save(fig, "fig3b_binned_delta_gamma_over_sin2alpha.png")

    # Fig 4a: α against α_B (α unwrapped to α_B's branch)
    fig, ax = plt.subplots(figsize=(5, 4))
    ab = ds.alpha_b.values
    au = ab + fold_angle(alpha - ab)
    ax.plot(np.degrees(ab), np.degrees(au), ".", ms=3, color="0.3")
    xx = np.array([-90, 90])
    ax.plot(xx, float(ds.alpha_b_slope) * xx + np.degrees(float(ds.alpha_b_intercept)) + 10, "r-",
            label=f"slope {float(ds.alpha_b_slope):.3f} ± {float(ds.alpha_b_slope_err):.1g}, shifted 10° "
                  "(paper 0.994)")
    ax.set(xlabel="elongation angle α_B of the small bubble (degrees)",
           ylabel="α of the new film (degrees, unwrapped)", title="Fig. 4a")
    ax.legend(fontsize=8)
    save(fig, "fig4a_alpha_vs_alpha_b.png")

    # Fig 4b: P+ - P- against σ/σ_y
    fig, ax = plt.subplots(figsize=(5, 4))
    d = ds.p_plus.values - ds.p_minus.values
    ax.errorbar(x, d, 2 * ds.p_err.values, fmt="o")
    xx = np.linspace(x.min(), x.max(), 2)
    ax.plot(xx, float(ds.chi) * sy * xx + float(ds.chi_intercept), "r-",
            label=f"χ σ_y = {float(ds.chi_sigma_y):.3f} ± {float(ds.chi_sigma_y_err):.2g}")
    ax.set(xlabel="imposed stress σ / σ_y (1)", ylabel="P+ − P− (1)", title="Fig. 4b")
    ax.legend(fontsize=8)
    save(fig, "fig4b_p_plus_minus_vs_stress.png")

    # creep curves
    fig, ax = plt.subplots(figsize=(6, 4))
    rs = ds.run_stress.values
    for r in range(ds.sizes["run"]):
        m = ds.step_run.values == r
        i = int(np.argmin(np.abs(lev - rs[r])))
        strain = ds.strain.values[m]
        ax.plot(ds.time.values[m], strain - strain[0], "-", lw=0.8, color=colours[i],
                label=labels[i] if ds.run_sample.values[r] == 0 else None)
    ax.set(xlabel="coarsening time (1/(κ T))", ylabel="creep strain γ − γ_0 (1)", title="Creep curves")
    ax.legend(fontsize=7)
    save(fig, "creep_curves.png")

    # T1 rate against age, with the ageing fit
    fig, ax = plt.subplots(figsize=(5, 4))
    t = ds.age_bin.values
    ax.errorbar(t, ds.age_rate.values, ds.age_rate_err.values, fmt="o", label="T1s per area")
    tt = np.linspace(0, t.max() * 1.05, 100)
    R0, tau, beta = float(ds.R), float(ds.R_age_time), float(ds.R_age_exponent)
    ax.plot(tt, R0 * (1 + tt / tau) ** -beta, "r-", label=f"R0 (1 + t/τ)^−β: R0 = {R0:.3g}, τ = {tau:.3g}, β = {beta:.3g}")
    ax.set(xlabel="foam age t (1/(κ T))", ylabel="T1 rate per area R (1/(<A>_0 time))", title="T1 rate and ageing")
    ax.legend(fontsize=7)
    save(fig, "t1_rate_ageing.png")

    # distributions of λ and α
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    a1.step(ds.lambda_hist.values * LAMBDA_TO_R0, ds.lambda_density.values / LAMBDA_TO_R0, where="mid")
    a1.axvline(float(ds.lambda_mean) * LAMBDA_TO_R0, color="r", lw=0.8, label="⟨λ⟩")
    a1.set(xlabel="λ (R0)", ylabel="density (1/R0)", title="new film length λ")
    a1.legend()
    for i, (c, lab) in enumerate(zip(colours, labels)):
        a2.step(np.degrees(ds.alpha_bin.values), ds.alpha_density.values[i] * np.pi / 180, where="mid",
                color=c, label=lab)
    a2.set(xlabel="α (degrees)", ylabel="density (1/degree)", title="α at each stress")
    a2.legend(fontsize=6)
    save(fig, "distributions_lambda_alpha.png")
    return out
