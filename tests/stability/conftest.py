"""The stability suite reuses the coarsening tests' foam builders (tests/coarsen)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "coarsen"))
