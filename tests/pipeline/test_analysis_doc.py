"""The worked example of docs/analysis.md runs as written and prints what the doc shows."""
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "analysis.md"


def test_analysis_doc_example_runs_as_written(tmp_path):
    text = DOC.read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    shown = text.split("Output (", 1)[1].split("\n\n", 2)[1]
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines() == [line[4:] for line in shown.strip("\n").splitlines()]
    assert (tmp_path / "mean_field.nc").is_file() and (tmp_path / "elastic_interactions.nc").is_file()
