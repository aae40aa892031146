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
    from mesofoam.lattice.effects import EFFECTS
    from mesofoam.lattice.engine import RunConfig
    from mesofoam.lattice.params import LatticeParams

    text = DOC.read_text()
    keys = [f"lattice.{f}" for f in RunConfig.__dataclass_fields__]
    keys += [f"lattice.material.{f}" for f in LatticeParams.names()]
    keys += [f"lattice.{n}.{k}" for n, c in EFFECTS.items() for k in c.options]
    keys += [f"analysis.{k}" for k in scene.ANALYSIS] + [f"sweep.{k}" for k in scene.SWEEP] + list(scene.TOP)
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, missing
