"""mesofoam: creep of coarsening liquid foams, from T1 force dipoles to a mesoscale lattice.

Subpackages: ``mesofoam.lattice`` (FFT force-dipole lattice), ``mesofoam.io`` (Datasets, netCDF),
``mesofoam.cli`` (the ``mesofoam`` command). The bubble-scale simulator is the ``calibrate`` package.
"""
__version__ = "0.1.0"
