"""Compiled (numba, ``cache=True``) index work of a patch (calibrate/foam/patch.py), at the patch's cost,
not the foam's: its rings of bubbles and free vertices, the films and loops its moves can change, and
where the kernel's triplets of those films fall among the whole foam's. The numpy references are in the
tests (tests/foam/test_patch.py)."""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def rings(centre, n_rings, eb, loop_e, ptr, edges, vptr, vfilms, V):
    """The full indices of the patch's unknowns: of the bubbles ``centre`` and ``n_rings`` − 1 rings of
    neighbours around them (along their loops' films), and of the vertices whose every film lies between
    two of them (their x, y at 2v, 2v + 1, the bubbles' pressures at 2V + b)."""
    F = ptr.shape[0] - 1
    inside = np.zeros(F, np.bool_)
    members = np.empty(F, np.int64)
    nm = 0
    for b in centre:
        if not inside[b]:
            inside[b] = True
            members[nm] = b
            nm += 1
    lo = 0
    for _ in range(n_rings - 1):
        hi = nm
        for q in range(lo, hi):
            b = members[q]
            for j in range(ptr[b], ptr[b + 1]):
                e = loop_e[j]
                for s in range(2):
                    o = eb[e, s]
                    if o >= 0 and not inside[o]:
                        inside[o] = True
                        members[nm] = o
                        nm += 1
        lo = hi
    seen = np.zeros(V, np.bool_)
    free = np.empty(V, np.int64)
    nf = 0
    for q in range(nm):
        b = members[q]
        for j in range(ptr[b], ptr[b + 1]):
            e = loop_e[j]
            for s in range(2):
                v = edges[e, s]
                if seen[v]:
                    continue
                seen[v] = True
                ok = True
                for t in range(vptr[v], vptr[v + 1]):
                    g = vfilms[t]
                    if not (eb[g, 0] >= 0 and inside[eb[g, 0]] and eb[g, 1] >= 0 and inside[eb[g, 1]]):
                        ok = False
                        break
                if ok:
                    free[nf] = v
                    nf += 1
    out = np.empty(2 * nf + nm, np.int64)
    for i in range(nf):
        out[i] = 2 * free[i]
        out[nf + i] = 2 * free[i] + 1
    for q in range(nm):
        out[2 * nf + q] = 2 * V + members[q]
    return out


@nb.njit(cache=True)
def reach(full, V, F, edges, eb, loop_e, ptr, vptr, vfilms, E):
    """For a move of the unknowns ``full`` (full indices): (films, vertices, bubbles), each ascending — the
    vertices and bubbles whose rows the move can change (the ends and sides of every film at a moved
    vertex or on a moved bubble's loop) and every film at those vertices or on those bubbles' loops."""
    rv = np.zeros(V, np.bool_)
    rb = np.zeros(F, np.bool_)
    for x in full:
        if x < 2 * V:
            v = x // 2
            for t in range(vptr[v], vptr[v + 1]):
                e = vfilms[t]
                rv[edges[e, 0]] = rv[edges[e, 1]] = True
                rb[eb[e, 0]] = rb[eb[e, 1]] = True
        elif x < 2 * V + F:
            b = x - 2 * V
            for j in range(ptr[b], ptr[b + 1]):
                e = loop_e[j]
                rv[edges[e, 0]] = rv[edges[e, 1]] = True
                rb[eb[e, 0]] = rb[eb[e, 1]] = True
    verts = np.flatnonzero(rv)
    bubbles = np.flatnonzero(rb)
    films = np.zeros(E, np.bool_)
    for v in verts:
        for t in range(vptr[v], vptr[v + 1]):
            films[vfilms[t]] = True
    for b in bubbles:
        for j in range(ptr[b], ptr[b + 1]):
            films[loop_e[j]] = True
    return np.flatnonzero(films), verts, bubbles


@nb.njit(cache=True)
def triplet_map(films, entries, E, stress):
    """The index, among the whole foam's triplets (``kernels.evaluate``'s order: every film's force and
    stress rows, then every loop entry's), of each triplet of the kernel run on the films ``films`` and
    the loop entries ``entries`` (in that order)."""
    m = 7 if stress else 6
    per_film = 4 * m + (m if stress else 0)
    per_entry = m + 2 + (1 if stress else 0)
    out = np.empty(len(films) * per_film + len(entries) * per_entry, np.int64)
    k = 0
    for e in films:
        for t in range(per_film):
            out[k] = e * per_film + t
            k += 1
    for j in entries:
        for t in range(per_entry):
            out[k] = E * per_film + j * per_entry + t
            k += 1
    return out


@nb.njit(cache=True)
def replace_slots(data, slot, sel, vals):
    """data[slot[i]] = Σ vals[i] over the entries i in ``sel`` that share that slot, in their order (as
    ``kernels.scatter`` sums them)."""
    for i in sel:
        data[slot[i]] = 0.0
    for i in sel:
        data[slot[i]] += vals[i]


@nb.njit(cache=True)
def dense_block(flat, sel, vals, m):
    """The m×m block whose entry flat[i] (row-major) is the sum of vals[sel[i]]."""
    out = np.zeros(m * m)
    for i in range(len(flat)):
        out[flat[i]] += vals[sel[i]]
    return out.reshape(m, m)


@nb.njit(cache=True)
def sub_loops(bubbles, films, ptr, loop_e, loop_s, loop_start):
    """The loops of ``bubbles`` alone: (entries, their films' positions in ``films`` (ascending), their
    signs and start vertices, and the pointer array)."""
    q = np.zeros(len(bubbles) + 1, np.int64)
    for i in range(len(bubbles)):
        b = bubbles[i]
        q[i + 1] = q[i] + ptr[b + 1] - ptr[b]
    entries = np.empty(q[-1], np.int64)
    for i in range(len(bubbles)):
        b = bubbles[i]
        for t in range(ptr[b + 1] - ptr[b]):
            entries[q[i] + t] = ptr[b] + t
    e = np.searchsorted(films, loop_e[entries])
    return entries, e, loop_s[entries], loop_start[entries], q


@nb.njit(cache=True)
def classify(rows, cols, k, V, n, stress, bubbles, full, rows_out, jslot):
    """Of the kernel's first k triplets (rows, cols: full indices, the k-th loop's area row at 2V + k):
    (their slots in the dense block of the unknowns ``full`` (row-major) and the triplets in it; the
    triplets whose Jacobian entries the patch can change — of a row in ``rows_out`` or, in the stress
    row, of such a column — and that the Jacobian holds (``jslot`` ≥ 0); the triplets of J[γ, γ])."""
    g = n - 1 if stress else -1
    nb_ = len(bubbles)
    at = -np.ones(n, np.int64)
    for i in range(len(full)):
        at[full[i]] = i
    changing = np.zeros(n, np.bool_)
    for r in rows_out:
        changing[r] = True
    m = len(full)
    flat = np.empty(k, np.int64)
    inside = np.empty(k, np.int64)
    mine = np.empty(k, np.int64)
    gamma = np.empty(k, np.int64)
    nf = ni = ng = 0
    for t in range(k):
        r, c = rows[t], cols[t]
        if r >= 2 * V and r < 2 * V + nb_ and r != g:
            r = 2 * V + bubbles[r - 2 * V]
        if at[r] >= 0 and at[c] >= 0:
            flat[nf] = at[r] * m + at[c]
            inside[nf] = t
            nf += 1
        if r == g and c == g:
            gamma[ng] = t
            ng += 1
        elif (changing[r] or (r == g and changing[c])) and jslot[t] >= 0:
            mine[ni] = t
            ni += 1
    return flat[:nf].copy(), inside[:nf].copy(), mine[:ni].copy(), gamma[:ng].copy()


@nb.njit(cache=True)
def assemble(films, bubbles, rows_out, rows_in, R0, c0, L0, beta0, length0, seg0, tt0, th0, areas0,
             R, c, L, beta, length, seg, tt, th, areas, stress, sigma, area):
    """The whole foam's arrays after a patch move: copies of the state's before (R0 … areas0) with the
    patch's own (R … areas, of ``films`` and ``bubbles``) in their places; at imposed stress the stress
    row's residual by the change of the patch films' terms cos β cx cy / L (T/sqrt<A>)."""
    Rt, ct, Lt, bt, lt, st = R0.copy(), c0.copy(), L0.copy(), beta0.copy(), length0.copy(), seg0.copy()
    ttt, tht, at = tt0.copy(), th0.copy(), areas0.copy()
    for i in range(len(rows_out)):
        Rt[rows_out[i]] = R[rows_in[i]]
    h0 = 0.0
    for i in range(len(films)):
        e = films[i]
        if stress and L0[e] > 0:
            h0 += np.cos(beta0[e]) * c0[e, 0] * c0[e, 1] / L0[e]
        ct[e, 0], ct[e, 1] = c[i, 0], c[i, 1]
        Lt[e], bt[e], lt[e], st[e] = L[i], beta[i], length[i], seg[i]
        ttt[e, 0], ttt[e, 1], tht[e, 0], tht[e, 1] = tt[i, 0], tt[i, 1], th[i, 0], th[i, 1]
    for i in range(len(bubbles)):
        at[bubbles[i]] = areas[i]
    if stress:
        n = len(R0)
        Rt[n - 1] = R0[n - 1] + R[n - 1] + sigma - h0 / area
    return Rt, ct, Lt, bt, lt, st, ttt, tht, at
