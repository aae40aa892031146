"""The 400-bubble runs (``@pytest.mark.slow``, minutes) run only with MESOFOAM_SLOW=1."""
import os

import pytest


def pytest_collection_modifyitems(config, items):
    if os.environ.get("MESOFOAM_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: set MESOFOAM_SLOW=1 to run")
    for item in items:
        if "slow" in item.keywords and "tests/coarsen" in str(item.fspath):
            item.add_marker(skip)
