"""calibrate: the bubble-scale 2D dry-foam simulator and the calibration of the mesoscale model.

``calibrate.foam`` holds the film network on the torus, exact circular-arc geometry, the equilibrium
solver, topological changes, foam generation and Surface Evolver interop.
"""
