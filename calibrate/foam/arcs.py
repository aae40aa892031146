"""Closed forms for one circular-arc film from its chord and curvature, with first derivatives.

A film with chord c = L (cos φ, sin φ) (tail → head) and signed curvature κ = (p_left − p_right)/T
is an arc of half turning angle β = arcsin(κ L / 2) (|β| < π/2). For κ > 0 it bulges to the right of
the chord, into the lower-pressure right bubble. With T = 1:

* length          l = L β / sin β
* segment area    a = L² g(β),  g = (2β − sin 2β) / (8 sin² β): the area between chord and arc,
                  counted for the left bubble (and against the right one)
* unit tangents   t_tail = (cos(φ − β), sin(φ − β))  pointing into the film from the tail,
                  t_head = −(cos(φ + β), sin(φ + β)) pointing into the film from the head
* stress integral ∫ t t dl = (l/2) I + (L cos β / 2) [[cos 2φ, sin 2φ], [sin 2φ, −cos 2φ]]

Series are used for |β| < 1e-3, so straight films are exact too. Everything is vectorised over films.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_SMALL = 1e-3


def _f(beta: np.ndarray) -> np.ndarray:
    """β / sin β."""
    b2 = beta * beta
    small = np.abs(beta) < _SMALL
    safe = np.where(small, 1.0, beta)
    return np.where(small, 1.0 + b2 / 6.0 + 7.0 * b2 * b2 / 360.0, safe / np.sin(safe))


def _g(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g(β) = (2β − sin 2β)/(8 sin²β) and g'(β)."""
    small = np.abs(beta) < _SMALL
    b = np.where(small, 1.0, beta)
    s = np.sin(b)
    s2b = np.sin(2 * b)
    num = 2 * b - s2b
    g = num / (8 * s * s)
    gp = 0.5 - s2b * num / (8 * s**4)
    b2 = beta * beta
    g_ser = beta / 6.0 + beta * b2 / 45.0 + 2.0 * beta * b2 * b2 / 945.0
    gp_ser = 1.0 / 6.0 + b2 / 15.0 + 2.0 * b2 * b2 / 189.0
    return np.where(small, g_ser, g), np.where(small, gp_ser, gp)


@dataclass
class ArcGeometry:
    """Per-film arc quantities (arrays of length E) and, if asked, derivatives w.r.t. (cx, cy, κ)."""

    L: np.ndarray
    phi: np.ndarray
    beta: np.ndarray
    length: np.ndarray
    seg_area: np.ndarray
    t_tail: np.ndarray  # (E, 2)
    t_head: np.ndarray  # (E, 2)
    # derivatives, shape (E, ..., 3) over (dcx, dcy, dκ); None unless requested
    d_t_tail: np.ndarray | None = None  # (E, 2, 3)
    d_t_head: np.ndarray | None = None  # (E, 2, 3)
    d_seg_area: np.ndarray | None = None  # (E, 3)
    d_length: np.ndarray | None = None  # (E, 3)


def arc_valid(chords: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """True where an arc of curvature κ can span the chord (|κ| L / 2 < 1)."""
    L = np.hypot(chords[:, 0], chords[:, 1])
    return (np.abs(kappa) * L < 2.0) & (L > 0)


def arc_geometry(chords: np.ndarray, kappa: np.ndarray, derivatives: bool = False) -> ArcGeometry:
    """Arc quantities for chords (E, 2) and signed curvatures κ (E,); see the module docstring."""
    cx, cy = chords[:, 0], chords[:, 1]
    L = np.hypot(cx, cy)
    phi = np.arctan2(cy, cx)
    sb = np.clip(0.5 * kappa * L, -1.0, 1.0)
    beta = np.arcsin(sb)
    f = _f(beta)
    g, gp = _g(beta)
    length = L * f
    seg = L * L * g
    cm, sm = np.cos(phi - beta), np.sin(phi - beta)
    cp, sp = np.cos(phi + beta), np.sin(phi + beta)
    t_tail = np.stack([cm, sm], axis=1)
    t_head = -np.stack([cp, sp], axis=1)
    geo = ArcGeometry(L, phi, beta, length, seg, t_tail, t_head)
    if not derivatives:
        return geo
    E = len(L)
    ux, uy = cx / L, cy / L  # ĉ
    cosb = np.cos(beta)
    # gradients over (cx, cy, κ)
    gL = np.stack([ux, uy, np.zeros(E)], axis=1)
    gphi = np.stack([-uy / L, ux / L, np.zeros(E)], axis=1)
    gbeta = np.stack([0.5 * kappa * ux / cosb, 0.5 * kappa * uy / cosb, 0.5 * L / cosb], axis=1)
    n_m = np.stack([-sm, cm], axis=1)  # d/dψ of (cos ψ, sin ψ) at ψ = φ − β
    n_p = np.stack([-sp, cp], axis=1)
    geo.d_t_tail = n_m[:, :, None] * (gphi - gbeta)[:, None, :]
    geo.d_t_head = -n_p[:, :, None] * (gphi + gbeta)[:, None, :]
    geo.d_seg_area = (2 * L * g)[:, None] * gL + (L * L * gp)[:, None] * gbeta
    # dl = f dL + L f'(β) dβ, f' = (sin β − β cos β)/sin² β  (series β/3 + 7β³/90)
    small = np.abs(beta) < _SMALL
    b = np.where(small, 1.0, beta)
    fp = np.where(small, beta / 3.0 + 7.0 * beta**3 / 90.0, (np.sin(b) - b * np.cos(b)) / np.sin(b) ** 2)
    geo.d_length = f[:, None] * gL + (L * fp)[:, None] * gbeta
    return geo


def stress_integrals(geo: ArcGeometry) -> np.ndarray:
    """(E, 2, 2) ∫ t_i t_j dl of each film (T = 1)."""
    E = len(geo.L)
    out = np.empty((E, 2, 2))
    half_l = 0.5 * geo.length
    dev = 0.5 * geo.L * np.cos(geo.beta)
    c2, s2 = np.cos(2 * geo.phi), np.sin(2 * geo.phi)
    out[:, 0, 0] = half_l + dev * c2
    out[:, 1, 1] = half_l - dev * c2
    out[:, 0, 1] = out[:, 1, 0] = dev * s2
    return out
