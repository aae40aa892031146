"""A relaxed foam as an xarray Dataset (CF-style units and long names)."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .geometry import bubble_areas, energy, foam_arcs, stress_tensor, vertex_forces, von_neumann_residual
from .network import Foam


def foam_dataset(foam: Foam, **attrs) -> xr.Dataset:
    """Energy, per-bubble pressure, area, sides (in the foam's bubble order) and the stress tensor."""
    geo = foam_arcs(foam)
    sig = stress_tensor(foam, geo)
    ds = xr.Dataset(
        {
            "energy": ((), energy(foam), {"units": "T sqrt(A)", "long_name": "total film length (line tension T = 1)"}),
            "pressure": ("bubble", foam.pressure, {"units": "T/sqrt(A)", "long_name": "bubble pressure (zero mean)"}),
            "area": ("bubble", bubble_areas(foam, geo), {"units": "A", "long_name": "bubble area (exact circular arcs)"}),
            "target_area": ("bubble", foam.target_area, {"units": "A", "long_name": "bubble target area"}),
            "sides": ("bubble", foam.sides().astype(np.int32), {"units": "1", "long_name": "number of films of the bubble"}),
            "bubble_id": ("bubble", foam.bubble_id, {"units": "1", "long_name": "bubble label (Evolver body number)"}),
            "stress": (("i", "j"), sig, {"units": "T/sqrt(A)", "long_name": "foam stress, Eq. 5 plus pressure term"}),
            "strain": ((), foam.box.gamma, {"units": "1", "long_name": "box simple-shear strain gamma (U2 = gamma x1)"}),
            "max_force_residual": ((), float(np.abs(vertex_forces(foam, geo)).max()),
                                   {"units": "T", "long_name": "largest vertex force imbalance"}),
            "max_von_neumann_residual": ((), float(np.abs(von_neumann_residual(foam, geo)).max()),
                                         {"units": "T", "long_name": "largest von Neumann identity residual"}),
        },
        coords={
            "i": ("i", np.array([1, 2], np.int32), {"long_name": "stress tensor row (x1, x2)"}),
            "j": ("j", np.array([1, 2], np.int32), {"long_name": "stress tensor column (x1, x2)"}),
        },
        attrs={"n_bubbles": foam.n_bubbles, "n_films": foam.n_films, "n_vertices": foam.n_vertices,
               "cell_area": foam.box.area, **attrs},
    )
    return ds
