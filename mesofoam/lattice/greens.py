"""Fourier-space Green's functions of Navier's equation on an L×L periodic lattice.

Conventions (DESIGN.md §6). numpy FFT convention f(q) = Σ_x f(x) e^{-iq·x}, so ∂_k → +i q_k. Arrays
are indexed ``[y, x]``; the real FFT runs over the last axis (x), so a half spectrum has shape
``(L, L//2 + 1)`` with q_y = 2π fftfreq(L) along axis 0 and q_x = 2π rfftfreq(L) along axis 1.
Lengths are in lattice spacings (one site has area 1); stresses come out in the units of ``mu``.

Deviatoric components of a symmetric tensor: ``1 = (xx − yy)/2``, ``2 = xy``, ``0 = (xx + yy)/2``.
An eigenstrain e = (e1, e2, e0) at one site produces the stress s = M(q) e with, for q = |q|(cos φ, sin φ),
c = cos 2φ, s = sin 2φ and κ' = (λ + μ)/(λ + 2μ) = K/(K + μ) (K the 2D bulk modulus):

    M = 2 μ κ' [[ −c²,  −c s,  c ],
                [ −c s, −s²,   s ],
                [  c,    s,   −1 ]]

(the s2/e2 entry incompressible is Picard's kernel −4 q_x² q_y²/q⁴ · 2μ). The stress includes the
eigenstress −C:ε* at the source site itself, so Σ_x s(x) equals the q = 0 value.

**q = 0 is the control mode and is set to 0 here.** These kernels give only the zero-mean
(fluctuating) part of the stress; the engine carries the uniform part: at imposed stress the mean
stress stays put and the box strain takes the mean eigenstrain (Eq. 3), at imposed strain the box is
fixed and the mean stress drops by 2μ times the mean eigenstrain.

Kernel variants: ``"continuum"`` samples the angle of q itself (rings: ±14% along the axes);
``"fd"`` uses the finite-difference symbol 2 sin(q/2) per component (no ringing, G(0) = −2/π).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VARIANTS = ("fd", "continuum")


def kappa_prime(mu: float, bulk_modulus: float = np.inf) -> float:
    """κ' = K/(K + μ) for 2D bulk modulus K (dimensionless); 1 in the incompressible limit K = ∞."""
    if mu <= 0:
        raise ValueError(f"shear modulus must be > 0, got {mu}")
    if not bulk_modulus > 0:
        raise ValueError(f"bulk modulus must be > 0 (inf = incompressible), got {bulk_modulus}")
    return 1.0 if np.isinf(bulk_modulus) else float(bulk_modulus / (bulk_modulus + mu))


def wavevectors(L: int, variant: str = "fd", half: bool = True):
    """(qx, qy) arrays of shape (L, L//2+1) (``half``) or (L, L), in radians per lattice spacing.

    For ``"fd"`` each component is the finite-difference symbol 2 sin(q/2) (sign kept).
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown kernel variant {variant!r}; allowed: {', '.join(VARIANTS)}")
    qy = 2 * np.pi * np.fft.fftfreq(L)
    qx = 2 * np.pi * (np.fft.rfftfreq(L) if half else np.fft.fftfreq(L))
    if variant == "fd":
        qy, qx = 2 * np.sin(qy / 2), 2 * np.sin(qx / 2)
    return np.broadcast_to(qx[None, :], (L, qx.size)), np.broadcast_to(qy[:, None], (L, qx.size))


def _angles(L, variant, half):
    qx, qy = wavevectors(L, variant, half)
    q2 = qx**2 + qy**2
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(q2 > 0, (qx**2 - qy**2) / q2, 0.0)
        s = np.where(q2 > 0, 2 * qx * qy / q2, 0.0)
    return c, s, q2 > 0


@dataclass(frozen=True)
class FourierKernel:
    """The symmetric 3×3 stress kernel M(q) (units of μ), q = 0 entries zero (the control mode).

    Attributes ``m11, m12, m22`` (deviatoric block; the only ones events need: they are traceless)
    and ``m10, m20, m00`` (coupling to the isotropic part).
    """

    m11: np.ndarray
    m12: np.ndarray
    m22: np.ndarray
    m10: np.ndarray
    m20: np.ndarray
    m00: np.ndarray

    def apply(self, e1, e2, e0=None):
        """(s1, s2, s0) in Fourier space for Fourier-space eigenstrains (e1, e2[, e0])."""
        s1 = self.m11 * e1 + self.m12 * e2
        s2 = self.m12 * e1 + self.m22 * e2
        s0 = self.m10 * e1 + self.m20 * e2
        if e0 is not None:
            s1 = s1 + self.m10 * e0
            s2 = s2 + self.m20 * e0
            s0 = s0 + self.m00 * e0
        return s1, s2, s0


def fourier_kernel(L: int, mu: float = 1.0, bulk_modulus: float = np.inf, variant: str = "fd",
                   half: bool = True, dtype=np.float64, deviatoric_only: bool = False) -> FourierKernel:
    """The stress-from-eigenstrain kernel on the (half) spectrum of an L×L lattice; see module doc.

    ``deviatoric_only`` leaves ``m10, m20, m00`` as None (saves memory: events are traceless)."""
    if L < 2:
        raise ValueError(f"L must be >= 2, got {L}")
    a = 2 * mu * kappa_prime(mu, bulk_modulus)
    c, s, nz = _angles(L, variant, half)
    s_odd = s
    if L % 2 == 0:
        # On the Nyquist row/column q and −q are the same mode: a kernel odd in q_x or q_y (sin 2φ)
        # must vanish there for the real-space kernel to be real and mirror-symmetric.
        s_odd = s.copy()
        s_odd[L // 2, :] = 0.0
        s_odd[:, L // 2] = 0.0
    z = np.where(nz, 1.0, 0.0)
    arr = lambda x: np.ascontiguousarray(a * x, dtype=dtype)  # noqa: E731
    if deviatoric_only:
        return FourierKernel(m11=arr(-c * c), m12=arr(-c * s_odd), m22=arr(-s * s),
                             m10=None, m20=None, m00=None)
    return FourierKernel(m11=arr(-c * c), m12=arr(-c * s_odd), m22=arr(-s * s),
                         m10=arr(c), m20=arr(s_odd), m00=arr(-z))


def real_space_table(L: int, mu: float = 1.0, bulk_modulus: float = np.inf, variant: str = "fd",
                     dtype=np.float64) -> np.ndarray:
    """Real-space deviatoric kernels as one array of shape (L, L, 3): [..., 0] = s1←e1,
    [..., 1] = s1←e2 = s2←e1, [..., 2] = s2←e2, for a unit eigenstrain at site (0, 0), indexed
    ``[dy mod L, dx mod L]``. Interleaved so that one event's three values share a cache line.
    Units of ``mu`` per unit eigenstrain (site area 1). Zero mean (q = 0 removed)."""
    k = fourier_kernel(L, mu, bulk_modulus, variant, half=True, deviatoric_only=True)
    out = np.empty((L, L, 3), dtype=dtype)
    for i, m in enumerate((k.m11, k.m12, k.m22)):
        out[..., i] = np.fft.irfft2(m, s=(L, L))
    return out


def far_field(dx, dy, alpha, mu=1.0, amplitude=1.0):
    """Analytic continuum far field (s1, s2) of a traceless dipole eigenstrain of amplitude e at angle α
    (e1 = e cos 2α, e2 = e sin 2α) at distance r, angle θ: a rotated quadrupole,

        s2 = 2μ e sin(2α − 4θ)/(π r²),   s1 = −2μ e cos(2α − 4θ)/(π r²)   (incompressible, site area 1).
    """
    r2 = dx * dx + dy * dy
    th = np.arctan2(dy, dx)
    f = 2 * mu * amplitude / (np.pi * r2)
    return -f * np.cos(2 * alpha - 4 * th), f * np.sin(2 * alpha - 4 * th)
