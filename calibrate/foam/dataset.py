"""A relaxed foam as an xarray Dataset (CF-style units and long names): per-bubble results and the whole
foam state (``state.py``'s layout), so the file can be drawn and read back as the exact Foam."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .geometry import bubble_areas, energy, foam_arcs, stress_tensor, vertex_forces, von_neumann_residual
from .network import Foam
from .state import coords, state_variables


def foam_dataset(foam: Foam, **attrs) -> xr.Dataset:
    """Energy, per-bubble pressure, area, sides (in the foam's bubble order), the stress tensor and the
    foam state (vertices, films, loops, cell: ``state.foam_from_dataset`` gives the Foam back)."""
    geo = foam_arcs(foam)
    sig = stress_tensor(foam, geo)
    ds = xr.Dataset(
        {
            **state_variables(foam),
            "energy": ((), energy(foam), {"units": "T sqrt(A)", "long_name": "total film length (line tension T = 1)"}),
            "area": ("bubble", bubble_areas(foam, geo), {"units": "A", "long_name": "bubble area (exact circular arcs)"}),
            "stress": (("i", "j"), sig, {"units": "T/sqrt(A)", "long_name": "foam stress, Eq. 5 plus pressure term"}),
            "strain": ((), foam.box.gamma, {"units": "1", "long_name": "box simple-shear strain gamma (U2 = gamma x1)"}),
            "max_force_residual": ((), float(np.abs(vertex_forces(foam, geo)).max()),
                                   {"units": "T", "long_name": "largest vertex force imbalance"}),
            "max_von_neumann_residual": ((), float(np.abs(von_neumann_residual(foam, geo)).max()),
                                         {"units": "T", "long_name": "largest von Neumann identity residual"}),
        },
        coords=coords(),
        attrs={"n_bubbles": foam.n_bubbles, "n_films": foam.n_films, "n_vertices": foam.n_vertices,
               "cell_area": foam.box.area, **attrs},
    )
    ds["pressure"].attrs["long_name"] = "bubble pressure (zero mean)"
    return ds
