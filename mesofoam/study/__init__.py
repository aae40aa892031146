"""Studies across runs: what accuracy costs in time (accuracy)."""
