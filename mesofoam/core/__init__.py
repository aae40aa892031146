"""The core every other part of mesofoam builds on (docs/design.md §2): user-facing errors, Datasets on
disk (the one atomic write, provenance), checkpoints, progress, the Dask client, shared statistics, the
calibration-file contract and the scene parameter type. It imports nothing else of mesofoam."""
