"""docs/scenes.md lists every key of the schemas, as generated from them."""
from pathlib import Path

from mesofoam import scene

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenes.md"


def test_doc_table_is_the_schema():
    text = DOC.read_text()
    table = text.split(scene.BEGIN, 1)[1].split(scene.END, 1)[0]
    assert table.strip() == scene.reference_markdown().strip(), \
        "docs/scenes.md is stale: python -m mesofoam.scene --write docs/scenes.md"


def test_every_schema_key_is_in_the_doc():
    from mesofoam.calibrate.config import CalibrateConfig
    from mesofoam.core.schema import params
    from mesofoam.lattice.config import RunConfig
    from mesofoam.lattice.effects import EFFECTS
    from mesofoam.lattice.params import names

    text = DOC.read_text()
    keys = [f"lattice.{f}" for f in params(RunConfig)] + [f"calibrate.{f}" for f in params(CalibrateConfig)]
    keys += [f"lattice.material.{f}" for f in names()]
    keys += [f"lattice.{n}.{k}" for n, c in EFFECTS.items() for k in params(c)]
    keys += [f"analysis.{k}" for k in params(scene.AnalysisConfig)] + [f"sweep.{k}" for k in params(scene.SweepConfig)]
    keys += list(params(scene.Top))
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, missing
