"""Compiled (numba, ``cache=True``) residual and Jacobian of the equilibrium equations.

One pass over the films and one over the bubble loops give everything ``EquilibriumProblem.evaluate``
needs: the residual (Plateau forces, exact arc areas − targets, and at imposed stress the stress row),
the per-film arc quantities, the bubble areas and, if asked, the Jacobian as COO triplets in a fixed
order (rows and columns are written too; the CSC pattern is built from them once per topology and
``scatter`` sums the values into it). The formulas are those of ``arcs.arc_geometry`` and of the numpy
reference ``EquilibriumProblem._evaluate_numpy``, which the tests compare them with (to round-off).
Units: T = 1, lengths sqrt<A>, pressures T/sqrt<A>.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

_SMALL = 1e-3  # series below this |β|, as in arcs.py


@nb.njit(cache=True, inline="always")
def _fg(beta):
    """β/sin β, its derivative, g(β) = (2β − sin 2β)/(8 sin² β) and g'(β) (series for small β)."""
    if abs(beta) < _SMALL:
        b2 = beta * beta
        f = 1.0 + b2 / 6.0 + 7.0 * b2 * b2 / 360.0
        fp = beta / 3.0 + 7.0 * beta * b2 / 90.0
        g = beta / 6.0 + beta * b2 / 45.0 + 2.0 * beta * b2 * b2 / 945.0
        gp = 1.0 / 6.0 + b2 / 15.0 + 2.0 * b2 * b2 / 189.0
        return f, fp, g, gp
    s = math.sin(beta)
    s2b = math.sin(2 * beta)
    num = 2 * beta - s2b
    return beta / s, (s - beta * math.cos(beta)) / (s * s), num / (8 * s * s), 0.5 - s2b * num / (8 * s ** 4)


@nb.njit(cache=True, inline="always")
def _chord(pos, H, edges, shift, e):
    """Film e's chord, head − tail with the tail's period shift through the box matrix H (sqrt<A>)."""
    a, b = edges[e, 0], edges[e, 1]
    s0, s1 = shift[e, 0], shift[e, 1]
    return (pos[b, 0] + s0 * H[0, 0] + s1 * H[0, 1] - pos[a, 0],
            pos[b, 1] + s0 * H[1, 0] + s1 * H[1, 1] - pos[a, 1])


@nb.njit(cache=True)
def admissible(pos, p, H, edges, shift, eb, c_ref):
    """``EquilibriumProblem.admissible``: every film's arc exists at 1.02 × its curvature (|κ| L < 2,
    L > 0) and its chord (as :func:`evaluate` forms it) has a positive dot product with ``c_ref``'s."""
    for e in range(edges.shape[0]):
        cx, cy = _chord(pos, H, edges, shift, e)
        L = math.hypot(cx, cy)
        k = (p[eb[e, 0]] - p[eb[e, 1]]) * 1.02
        if not (abs(k) * L < 2.0 and L > 0):
            return False
        if cx * c_ref[e, 0] + cy * c_ref[e, 1] <= 0:
            return False
    return True


@nb.njit(cache=True)
def shear_stress(pos, p, H, edges, shift, eb, area):
    """σ12 of Eq. 5 without its isotropic pressure term (``coarsen._shear_stress``), T/sqrt<A>: Σ over the
    films of ∫ t1 t2 dl = cos β cx cy / L (β = arcsin(κ L / 2)), over the box area."""
    s = 0.0
    for e in range(edges.shape[0]):
        cx, cy = _chord(pos, H, edges, shift, e)
        L = math.hypot(cx, cy)
        if L > 0:  # a zero chord carries no stress
            sb = min(max(0.5 * (p[eb[e, 0]] - p[eb[e, 1]]) * L, -1.0), 1.0)
            s += math.cos(math.asin(sb)) * cx * cy / L
    return s / area


@nb.njit(cache=True)
def evaluate(pos, p, H, DH, gamma_col, edges, shift, eb, loop_e, loop_s, loop_start, ptr, target,
             sigma, area, stress, jac, index, R, c, L, beta, length, seg, t_tail, t_head, areas, rows, cols, vals):
    """Fill R (n,), the chords c and tangents t_tail, t_head (E, 2), the film arrays L, beta, length, seg
    (E,), areas (F,) and,
    if ``jac``, the COO values ``vals`` and, if ``index``, their rows/cols (in the full, un-reduced
    numbering; the same for every call at one topology); returns the number of triplets. ``H`` is the box matrix S(γ) H0, ``DH`` = dH/dγ, ``gamma_col`` the column of γ (n − 1)."""
    V = pos.shape[0]
    E = edges.shape[0]
    F = ptr.shape[0] - 1
    colp = 2 * V
    R[:] = 0.0
    cx_ = c[:, 0]
    cy_ = c[:, 1]
    dseg = np.empty((E, 3))
    dsh = np.empty((E, 2))  # dc/dγ
    k = 0
    hsum = 0.0
    for e in range(E):
        a, b = edges[e, 0], edges[e, 1]
        s0, s1 = shift[e, 0], shift[e, 1]
        cx, cy = _chord(pos, H, edges, shift, e)
        dsh[e, 0] = s0 * DH[0, 0] + s1 * DH[0, 1]
        dsh[e, 1] = s0 * DH[1, 0] + s1 * DH[1, 1]
        cx_[e], cy_[e] = cx, cy
        kap = p[eb[e, 0]] - p[eb[e, 1]]
        Le = math.hypot(cx, cy)
        sb = min(1.0, max(-1.0, 0.5 * kap * Le))
        be = math.asin(sb)
        f, fp, g, gp = _fg(be)
        L[e], beta[e], length[e], seg[e] = Le, be, Le * f, Le * Le * g
        # the tangents at φ ∓ β (φ the chord's angle) from cos φ = cx/L, sin φ = cy/L, sin β = sb and cos β
        # (as the numpy reference: cos(arcsin 1) is 6e-17, not 0), without φ itself
        cosb = math.cos(be)
        ux, uy = (cx / Le, cy / Le) if Le > 0 else (1.0, 0.0)  # a zero chord: φ = 0, as atan2(0, 0)
        cm, sm = ux * cosb + uy * sb, uy * cosb - ux * sb
        cp, sp = ux * cosb - uy * sb, uy * cosb + ux * sb
        t_tail[e, 0], t_tail[e, 1] = cm, sm
        t_head[e, 0], t_head[e, 1] = -cp, -sp
        R[2 * a] += cm
        R[2 * a + 1] += sm
        R[2 * b] -= cp
        R[2 * b + 1] -= sp
        if stress and Le > 0:
            hsum += cosb * cx * cy / Le
        if not jac:
            continue
        gphi0, gphi1 = -uy / Le, ux / Le
        gb0, gb1, gb2 = 0.5 * kap * ux / cosb, 0.5 * kap * uy / cosb, 0.5 * Le / cosb
        dseg[e, 0] = 2 * Le * g * ux + Le * Le * gp * gb0
        dseg[e, 1] = 2 * Le * g * uy + Le * Le * gp * gb1
        dseg[e, 2] = Le * Le * gp * gb2
        pl, pr = eb[e, 0], eb[e, 1]
        # force rows: d t_tail = n_m (dφ − dβ), d t_head = −n_p (dφ + dβ), n = d/dψ (cos ψ, sin ψ)
        for end in range(2):
            v = a if end == 0 else b
            for i in range(2):
                if end == 0:
                    n_i = -sm if i == 0 else cm
                    G0, G1, G2 = n_i * (gphi0 - gb0), n_i * (gphi1 - gb1), -n_i * gb2
                else:
                    n_i = -sp if i == 0 else cp
                    G0, G1, G2 = -n_i * (gphi0 + gb0), -n_i * (gphi1 + gb1), -n_i * gb2
                r = 2 * v + i
                k = _film_entries(rows, cols, vals, k, r, a, b, colp + pl, colp + pr, G0, G1, G2,
                                  stress, gamma_col, dsh[e, 0], dsh[e, 1], index)
        if stress:  # stress row: h = cos β cx cy / L per film, over the cell area
            q = cx * cy / Le
            sbe = sb
            L3 = Le * Le * Le
            dq0 = cy / Le - cx * cx * cy / L3
            dq1 = cx / Le - cx * cy * cy / L3
            G0 = (cosb * dq0 - sbe * q * gb0) / area
            G1 = (cosb * dq1 - sbe * q * gb1) / area
            G2 = (-sbe * q * gb2) / area
            k = _film_entries(rows, cols, vals, k, gamma_col, a, b, colp + pl, colp + pr, G0, G1, G2,
                              stress, gamma_col, dsh[e, 0], dsh[e, 1], index)
    if stress:
        R[gamma_col] = (hsum - area * sigma) / area
    # bubble loops: exact areas (polygon of the chords + arc segments) and their derivatives
    for o in range(F):
        start, end = ptr[o], ptr[o + 1]
        X0 = 0.0
        X1 = 0.0
        poly = 0.0
        arcs = 0.0
        ra = colp + o
        for j in range(start, end):
            e = loop_e[j]
            sg = loop_s[j]
            sc0, sc1 = sg * cx_[e], sg * cy_[e]
            poly += X0 * sc1 - X1 * sc0
            arcs += sg * seg[e]
            if jac:
                jp = end - 1 if j == start else j - 1
                ep = loop_e[jp]
                spv = loop_s[jp]
                w0 = 0.5 * (spv * cx_[ep] + sc0)
                w1 = 0.5 * (spv * cy_[ep] + sc1)
                a, b = edges[e, 0], edges[e, 1]
                k = _film_entries(rows, cols, vals, k, ra, a, b, colp + eb[e, 0], colp + eb[e, 1],
                                  sg * dseg[e, 0], sg * dseg[e, 1], sg * dseg[e, 2], stress, gamma_col,
                                  dsh[e, 0], dsh[e, 1], index)
                sv = loop_start[j]
                if index:
                    rows[k], cols[k], rows[k + 1], cols[k + 1] = ra, 2 * sv, ra, 2 * sv + 1
                vals[k], vals[k + 1] = w1, -w0
                k += 2
                if stress:
                    g0 = 0.5 * (-sc0 - 2 * X0)
                    g1 = 0.5 * (-sc1 - 2 * X1)
                    if index:
                        rows[k], cols[k] = ra, gamma_col
                    vals[k] = g1 * sg * dsh[e, 0] - g0 * sg * dsh[e, 1]
                    k += 1
            X0 += sc0
            X1 += sc1
        areas[o] = 0.5 * poly + arcs
        R[colp + o] = areas[o] - target[o]
    return k


@nb.njit(cache=True, inline="always")
def _film_entries(rows, cols, vals, k, r, a, b, cpl, cpr, G0, G1, G2, stress, gamma_col, d0, d1, index):
    """Row r of a per-film quantity with gradient (G0, G1, G2) over (cx, cy, κ): columns x_a (−), x_b (+),
    p_left (+), p_right (−) and, at imposed stress, γ (through dc/dγ = (d0, d1))."""
    m = 7 if stress else 6
    if index:
        for i in range(m):
            rows[k + i] = r
        cols[k], cols[k + 1], cols[k + 2], cols[k + 3], cols[k + 4], cols[k + 5] = \
            2 * a, 2 * a + 1, 2 * b, 2 * b + 1, cpl, cpr
        if stress:
            cols[k + 6] = gamma_col
    vals[k], vals[k + 1], vals[k + 2], vals[k + 3], vals[k + 4], vals[k + 5] = -G0, -G1, G0, G1, G2, -G2
    if stress:
        vals[k + 6] = G0 * d0 + G1 * d1
    return k + m


def max_entries(n_films: int, n_loop: int, stress: bool) -> int:
    """Upper bound on the COO triplets of :func:`evaluate`."""
    per = 7 if stress else 6
    return n_films * (4 * per + (per if stress else 0)) + n_loop * (per + 3)


@nb.njit(cache=True)
def scatter(slot, vals, n_entries, out):
    """out[slot[k]] += vals[k] for the first n_entries triplets (slot −1: a gauge entry, dropped)."""
    out[:] = 0.0
    for k in range(n_entries):
        s = slot[k]
        if s >= 0:
            out[s] += vals[k]


@nb.njit(cache=True)
def csc_pattern(rows, cols, m, reduced, n):
    """CSC structure of the first m COO entries (rows, cols: full indices) of an n×n matrix whose rows and
    columns are numbered by ``reduced`` (−1: a gauge row or column, whose entries are dropped): (slot of
    every entry, −1 if dropped; row indices, sorted in each column; column pointers). Duplicates share a
    slot. A counting sort by column, then the distinct rows of each column sorted in place (an insertion
    sort): O(entries + n + Σ rows per column²) (the numpy reference: ``equilibrium._csc_pattern``)."""
    rr = np.empty(m, np.int32)
    cc = np.empty(m, np.int32)
    count = np.zeros(n + 1, np.int64)
    for k in range(m):
        r, c = reduced[rows[k]], reduced[cols[k]]
        if r < 0 or c < 0:
            r = c = -1
        rr[k], cc[k] = r, c
        if c >= 0:
            count[c + 1] += 1
    for j in range(n):
        count[j + 1] += count[j]
    order = np.empty(count[n], np.int32)
    fill = count[:n].copy()
    for k in range(m):
        c = cc[k]
        if c >= 0:
            order[fill[c]] = k
            fill[c] += 1
    slot = -np.ones(m, np.int64)
    mark = -np.ones(n, np.int64)
    local = np.empty(n, np.int64)
    indices = np.empty(count[n], np.int32)
    indptr = np.zeros(n + 1, np.int32)
    nnz = 0
    for j in range(n):
        start = nnz
        for q in range(count[j], count[j + 1]):
            r = rr[order[q]]
            if mark[r] != j:
                mark[r] = j
                indices[nnz] = r
                nnz += 1
        for i in range(start + 1, nnz):  # insertion sort in place: a column holds a few dozen rows
            r = indices[i]
            q = i - 1
            while q >= start and indices[q] > r:
                indices[q + 1] = indices[q]
                q -= 1
            indices[q + 1] = r
        for i in range(start, nnz):
            local[indices[i]] = i
        for q in range(count[j], count[j + 1]):
            slot[order[q]] = local[rr[order[q]]]
        indptr[j + 1] = nnz
    return slot, indices[:nnz].copy(), indptr
