"""Lattice-preserving re-mapping of a sheared periodic cell (Lees–Edwards-like, for quasistatic runs).

The cell ``H = S(γ) H0`` generates the same lattice as ``H M`` for any integer unimodular ``M``. With
``M = [[1, 0], [−k, 1]]`` (a1 → a1 − k a2) the cell is written again as ``S(γ') H0'`` with ``H0'``
upper triangular (no x2 component on a1), so the strain the solver sees drops from γ to γ'. For the
rectangular cells of ``generate`` (H0 = diag(Lx, Ly)) ``H0' = H0`` and ``γ' = γ − k Ly/Lx``.

Positions are unchanged (any image is valid); each film's period shift is re-expressed in the new
basis, ``shift' = M⁻¹ shift``, so every chord, area, length and stress is unchanged to round-off. Since
``S(a) S(b) = S(a + b)``, later strain increments are the same physical simple shear U2 = δγ x1, and the
accumulated strain is ``γ' + (γ − γ')`` summed over re-maps.
"""
from __future__ import annotations

import numpy as np

from .network import Foam, shear_matrix


def remap_box(foam: Foam, limit: float = 0.5) -> float:
    """Re-map ``foam``'s cell in place when |γ| exceeds ``limit`` (times Ly/Lx of the cell).

    Returns the strain taken out of ``foam.box.gamma`` (γ − γ', 0.0 if nothing was done), to be added
    to the accumulated strain by the caller. The lattice, the geometry and the equilibrium are unchanged.
    """
    H0 = foam.box.H0
    lx, ly = H0[0, 0], H0[1, 1]
    if abs(H0[1, 0]) > 1e-12 * abs(lx):
        raise ValueError("remap_box needs a reference cell H0 with a1 along x1 (H0[1, 0] = 0)")
    gamma = foam.box.gamma
    if abs(gamma) * lx <= limit * ly:
        return 0.0
    H = foam.box.H
    k = int(np.round(gamma * lx / ly))
    if k == 0:
        return 0.0
    M = np.array([[1, 0], [-k, 1]], dtype=np.int64)
    Minv = np.array([[1, 0], [k, 1]], dtype=np.int64)
    HM = H @ M
    # a1' = HM[:, 0] must have no x2 part in H0': γ' = HM[1, 0] / HM[0, 0]
    gamma_new = HM[1, 0] / HM[0, 0]
    H0_new = shear_matrix(-gamma_new) @ HM
    H0_new[1, 0] = 0.0  # exactly zero (round-off)
    foam.shift = foam.shift @ Minv.T
    foam.box.H0 = H0_new
    foam.box.gamma = float(gamma_new)
    return float(gamma - gamma_new)


def wrap_points(foam: Foam, x: np.ndarray) -> np.ndarray:
    """Points (n, 2) mapped into the current cell [0, 1)² in fractional coordinates of ``foam.box.H``."""
    H = foam.box.H
    frac = np.linalg.solve(H, np.atleast_2d(x).T).T
    return (frac - np.floor(frac)) @ H.T
