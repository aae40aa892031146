"""The scenes of runs/ as package data (``mesofoam run`` finds its default scene here when installed)."""
