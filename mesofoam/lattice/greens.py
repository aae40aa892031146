"""Fourier-space Green's functions of Navier's equation on an L×L periodic lattice.

Conventions (docs/design.md §6). numpy FFT convention f(q) = Σ_x f(x) e^{-iq·x}, so ∂_k → +i q_k. Arrays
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

**Event footprint.** A T1 is a force distribution the size of a bubble, and the stress that biases a
T1 is the stress over its bubble. When a bubble covers several sites (``site_area`` < 1), each event's
eigenstrain is spread over a Gaussian footprint and the stress is read through the same footprint: the
kernel is multiplied by exp(−s² q²) (q² the lattice Laplacian's symbol for ``"fd"``), with
s² = 1/(4π site_area) − 1/12 sites² per axis — the second moment of a disc of one bubble's area, less
that of the site the lattice already smears over (zero, and the kernel unchanged, for site_area ≥ 3/π).
Refining the lattice under one bubble then converges; a point eigenstrain on one site does not.

Kernel variants: ``"continuum"`` samples the angle of q itself on a collocated grid (rings: ±14%
along the axes); ``"fd"`` uses the finite-difference symbol 2 sin(q/2) per component on a staggered
grid (shear components at the sites' corners): no ringing, G(0) = −2/π, no zone-boundary jump.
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
    """Stress-from-eigenstrain kernel on the lattice spectrum (units of μ), q = 0 entries zero.

    ``m11`` (s1←e1), ``m12`` (s1←e2), ``m21`` (s2←e1), ``m22`` (s2←e2): what events need (they are
    traceless). ``m12, m21`` are complex: on the staggered ``"fd"`` grid they carry the half-cell
    shift between centres (s1, e1) and corners (s2, e2). ``m10`` (s1←e0), ``m20`` (s2←e0),
    ``m02`` (s0←e2), ``m00`` (s0←e0), with s0←e1 = m10, are None when ``deviatoric_only``.
    """

    m11: np.ndarray
    m12: np.ndarray
    m21: np.ndarray
    m22: np.ndarray
    m10: np.ndarray | None = None
    m20: np.ndarray | None = None
    m02: np.ndarray | None = None
    m00: np.ndarray | None = None

    def apply(self, e1, e2, e0=None):
        """(s1, s2, s0) in Fourier space for Fourier-space eigenstrains (e1, e2[, e0])."""
        s1 = self.m11 * e1 + self.m12 * e2
        s2 = self.m21 * e1 + self.m22 * e2
        s0 = self.m10 * e1 + self.m02 * e2
        if e0 is not None:
            s1, s2, s0 = s1 + self.m10 * e0, s2 + self.m20 * e0, s0 + self.m00 * e0
        return s1, s2, s0


def footprint_variance(site_area: float) -> float:
    """Variance s² (sites² per axis) of the Gaussian that spreads an event over one bubble's area:
    1/(4π site_area) − 1/12, at least 0 (see the module docstring; ``site_area`` in bubbles per site)."""
    if not site_area > 0:
        raise ValueError(f"site_area must be > 0, got {site_area}")
    return max(0.0, 1.0 / (4.0 * np.pi * site_area) - 1.0 / 12.0)


def footprint_filter(L: int, variance: float, variant: str = "fd", half: bool = True) -> np.ndarray:
    """exp(−s² q²) on the (half) spectrum: the footprint applied once to the source and once to the
    reading (real, even, 1 at q = 0, so sums and the mean stress are unchanged)."""
    qx, qy = wavevectors(L, variant, half)
    return np.exp(-variance * (qx**2 + qy**2))


def stagger_phase(L: int, variant: str, half: bool = True) -> np.ndarray:
    """e^{−i q·h}, h = (½, ½) for the staggered ``"fd"`` grid (1 for ``"continuum"``)."""
    qy = 2 * np.pi * np.fft.fftfreq(L)[:, None]
    qx = 2 * np.pi * (np.fft.rfftfreq(L) if half else np.fft.fftfreq(L))[None, :]
    if variant == "continuum":
        return np.ones((L, qx.size), dtype=complex)
    return np.exp(-0.5j * (qx + qy))


def fourier_kernel(L: int, mu: float = 1.0, bulk_modulus: float = np.inf, variant: str = "fd",
                   half: bool = True, dtype=np.float64, deviatoric_only: bool = False,
                   footprint: float = 0.0) -> FourierKernel:
    """The stress-from-eigenstrain kernel on the (half) spectrum of an L×L lattice; see module doc.

    ``"fd"`` is a staggered (MAC) grid: e1, s1, e0, s0 live at site centres, e2, s2 at the site's
    corner (x + ½, y + ½); its symbols are 2 sin(q/2) with the half-cell phase on the mixed entries,
    which makes every entry continuous across the zone boundary. (On a collocated grid the odd
    entries −c s jump there and leave a (−1)^y / y tail along the axes.) ``"continuum"`` is the
    collocated kernel with the angle of q itself, its odd entries zeroed on the Nyquist lines.
    ``deviatoric_only`` leaves the isotropic couplings None (saves memory: events are traceless).
    ``footprint`` > 0: the event footprint's variance s² (sites², :func:`footprint_variance`)."""
    if L < 2:
        raise ValueError(f"L must be >= 2, got {L}")
    a = 2 * mu * kappa_prime(mu, bulk_modulus)
    c, s, nz = _angles(L, variant, half)
    if variant == "continuum" and L % 2 == 0:
        # On the Nyquist row/column q and −q are the same mode: an entry odd in q_x or q_y (sin 2φ)
        # must vanish there for the real-space kernel to be real and mirror-symmetric.
        s_odd = s.copy()
        s_odd[L // 2, :] = 0.0
        s_odd[:, L // 2] = 0.0
    else:
        s_odd = s
    ph = stagger_phase(L, variant, half)
    if footprint > 0:
        a = a * footprint_filter(L, footprint, variant, half)
    cdt = np.complex64 if np.dtype(dtype) == np.float32 else np.complex128
    arr = lambda x: np.ascontiguousarray(a * x, dtype=dtype)  # noqa: E731
    carr = lambda x: np.ascontiguousarray(a * x, dtype=cdt)  # noqa: E731
    k = dict(m11=arr(-c * c), m12=carr(-c * s_odd * ph), m21=carr(-c * s_odd * np.conj(ph)),
             m22=arr(-s * s))
    if not deviatoric_only:
        k.update(m10=arr(c), m20=carr(s_odd * np.conj(ph)), m02=carr(s_odd * ph),
                 m00=arr(-np.where(nz, 1.0, 0.0)))
    return FourierKernel(**k)


def real_space_table(L: int, mu: float = 1.0, bulk_modulus: float = np.inf, variant: str = "fd",
                     dtype=np.float64, footprint: float = 0.0) -> np.ndarray:
    """Real-space deviatoric kernels as one array of shape (L, L, 4): [..., 0] = s1←e1,
    [..., 1] = s1←e2, [..., 2] = s2←e1, [..., 3] = s2←e2, for a unit eigenstrain at site (0, 0),
    indexed ``[dy mod L, dx mod L]`` (on the staggered grid s2, e2 sit at the sites' corners).
    Interleaved so that one event's four values share a cache line. Units of ``mu`` per unit
    eigenstrain (site area 1). Zero mean (q = 0 removed)."""
    k = fourier_kernel(L, mu, bulk_modulus, variant, half=True, deviatoric_only=True, footprint=footprint)
    out = np.empty((L, L, 4), dtype=dtype)
    for i, m in enumerate((k.m11, k.m12, k.m21, k.m22)):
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


QUADRANT_FIELDS = 6  # per folded offset: s1←e1, s2←e2, P, Q, R, S (see quadrant_table)


def quadrant_table(table: np.ndarray) -> np.ndarray:
    """The real-space table folded by its mirror symmetries onto one quadrant of offsets, exactly (a
    re-indexing, no arithmetic), as a flat array (the table's dtype) of (L//2 + 1)² entries of 6
    numbers: entry ``b * (L//2 + 1) + a`` holds, for a = |dx|, b = |dy| (periodic distances,
    0 <= a, b <= L//2),

        [G11(a, b), G22(a, b), P = G12(a, b), Q = G21(a, b), R = G12(a, −b), S = G21(a, −b)]

    (G_ij(dx, dy) = ``table[dy mod L, dx mod L]`` of s_i←e_j). G11 and G22 are even in dx and in dy;
    the mixed entries, odd about the half-cell shift of the staggered grid (and odd about 0 on the
    collocated one), satisfy G12(−dx, −dy) = G21(dx, dy), so that for an offset on the side (sx, sy)

        (G12, G21) = (P, Q) for (+, +),  (Q, P) for (−, −),  (R, S) for (+, −),  (S, R) for (−, +)

    (either side for dx = 0 or L/2, and likewise dy). In float64, 48 bytes per offset: 12 L² bytes in
    all against 32 L² for the full table (2.7× less memory to read); :func:`unfold_quadrant_ref`
    undoes it."""
    L = table.shape[0]
    b, a = np.meshgrid(np.arange(L // 2 + 1), np.arange(L // 2 + 1), indexing="ij")
    q = np.stack([table[b, a, 0], table[b, a, 3], table[b, a, 1], table[b, a, 2],
                  table[-b % L, a, 1], table[-b % L, a, 2]], axis=-1)
    return np.ascontiguousarray(q.reshape(-1))


#: floats per cell of :func:`bounded_table`: the 6 numbers of a quadrant entry, the cell's bound, a pad
CELL_FIELDS = 8


def _bound_up(err: np.ndarray) -> np.ndarray:
    """float32 values ≥ the float64 ``err`` (rounded up where float32 rounds down)."""
    e = err.astype(np.float32)
    return np.where(e.astype(np.float64) < err, np.nextafter(e, np.float32(np.inf)), e)


def bounded_table(q: np.ndarray, L: int, shift: int, near: int) -> tuple[np.ndarray, int, int]:
    """The quadrant table (:func:`quadrant_table`) coarse-grained, each value with a bound on its error:
    (T, nc, near) with T flat float32, ``CELL_FIELDS`` numbers a cell.

    Offsets (a, b) = (|dx|, |dy|) with a, b < near (``near`` clipped to L//2 + 1) have a cell of their own,
    ``b * near + a``: float32(q) there; the others share cells of 2^shift × 2^shift offsets,
    ``near² + (b >> shift) * nc + (a >> shift)``: float32 of the middle of each of the six numbers' range
    over the cell. Number 6 of a cell bounds, for every offset it holds and each of the six numbers, |q −
    value| (computed in float64 and rounded up to float32), so a pair term G e read there is within bound
    · (|e1| + |e2|) of the exact one. 2^shift = 16 at L = 4096: 0.7 MB against q's 201 MB
    (:func:`mesofoam.lattice.kernels.certified_block`)."""
    H = L // 2
    Q = q.reshape(H + 1, H + 1, QUADRANT_FIELDS)
    h = 1 << shift
    nc = (H + h) // h
    at = np.arange(0, H + 1, h)  # the cells' first rows and columns (no copy of q: 1/h of it at most)
    hi = np.maximum.reduceat(np.maximum.reduceat(Q, at, axis=0), at, axis=1)
    lo = np.minimum.reduceat(np.minimum.reduceat(Q, at, axis=0), at, axis=1)
    mid = (0.5 * (hi + lo)).astype(np.float32)
    m = mid.astype(np.float64)
    coarse = np.zeros((nc, nc, CELL_FIELDS), np.float32)
    coarse[..., :QUADRANT_FIELDS] = mid
    coarse[..., QUADRANT_FIELDS] = _bound_up(np.maximum(hi - m, m - lo).max(axis=-1))
    near = min(near, H + 1)
    own = np.zeros((near, near, CELL_FIELDS), np.float32)
    own[..., :QUADRANT_FIELDS] = Q[:near, :near]
    own[..., QUADRANT_FIELDS] = _bound_up(np.abs(Q[:near, :near] - own[..., :QUADRANT_FIELDS]).max(axis=-1))
    return np.concatenate([own.reshape(-1), coarse.reshape(-1)]), nc, near


def unfold_quadrant_ref(q: np.ndarray, L: int) -> np.ndarray:
    """numpy reference: the full (L, L, 4) table rebuilt from :func:`quadrant_table` by the rule in
    its docstring, offset by offset."""
    H = L // 2
    d = np.arange(L)
    neg = d > H  # the side of each offset: d mod L in (L/2, L) is a negative offset
    fold = np.where(neg, L - d, d)
    e = q.reshape(H + 1, H + 1, QUADRANT_FIELDS)[fold[:, None], fold[None, :]]  # [dy, dx]
    nx, ny = neg[None, :], neg[:, None]
    g12 = np.where(nx == ny, np.where(nx, e[..., 3], e[..., 2]), np.where(nx, e[..., 5], e[..., 4]))
    g21 = np.where(nx == ny, np.where(nx, e[..., 2], e[..., 3]), np.where(nx, e[..., 4], e[..., 5]))
    return np.stack([e[..., 0], g12, g21, e[..., 1]], axis=-1)
