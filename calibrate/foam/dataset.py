"""A relaxed foam as netCDF variables (CF-style units and long names): per-bubble results and the whole
foam state (``state.py``'s layout), so the file can be drawn and read back as the exact Foam."""
from __future__ import annotations

import numpy as np

from .geometry import bubble_areas, energy, foam_arcs, stress_tensor, vertex_forces, von_neumann_residual
from .network import Foam
from .state import coords, state_variables


def foam_variables(foam: Foam) -> dict:
    """``{name: (dims, data, attrs)}``: energy, per-bubble pressure, area, sides (in the foam's bubble
    order), the stress tensor and the foam state (vertices, films, loops, cell:
    ``state.foam_from_dataset`` gives the Foam back), with the ``i``, ``j`` coordinates. Written as is by
    ``core.io.write_variables``; :func:`foam_dataset` is the same as an xarray Dataset."""
    geo = foam_arcs(foam)
    state = state_variables(foam)
    dims, data, attrs = state["pressure"]
    state["pressure"] = (dims, data, {**attrs, "long_name": "bubble pressure (zero mean)"})
    return {
        **state,
        "energy": ((), energy(foam), {"units": "T sqrt(A)", "long_name": "total film length (line tension T = 1)"}),
        "area": ("bubble", bubble_areas(foam, geo), {"units": "A", "long_name": "bubble area (exact circular arcs)"}),
        "stress": (("i", "j"), stress_tensor(foam, geo),
                   {"units": "T/sqrt(A)", "long_name": "foam stress, Eq. 5 plus pressure term"}),
        "strain": ((), foam.box.gamma, {"units": "1", "long_name": "box simple-shear strain gamma (U2 = gamma x1)"}),
        "max_force_residual": ((), float(np.abs(vertex_forces(foam, geo)).max()),
                               {"units": "T", "long_name": "largest vertex force imbalance"}),
        "max_von_neumann_residual": ((), float(np.abs(von_neumann_residual(foam, geo)).max()),
                                     {"units": "T", "long_name": "largest von Neumann identity residual"}),
        **coords(),
    }


def foam_attrs(foam: Foam, **attrs) -> dict:
    """The file's global attributes: the foam's counts and cell area (A), then ``attrs``."""
    return {"n_bubbles": foam.n_bubbles, "n_films": foam.n_films, "n_vertices": foam.n_vertices,
            "cell_area": foam.box.area, **attrs}


def foam_dataset(foam: Foam, **attrs):
    """:func:`foam_variables` and :func:`foam_attrs` as an ``xr.Dataset``."""
    import xarray as xr

    return xr.Dataset(foam_variables(foam), attrs=foam_attrs(foam, **attrs))
