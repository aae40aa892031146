"""docs/reliability.md's table as a test: every row names at least one test, and every test it names
(``file.py``, ``file.py::name``, ``file.py::prefix…``, ``file.py::…part…``, or ``…part…`` of a name in the
file named before)
exists."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _rows():
    lines = (ROOT / "docs" / "reliability.md").read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| fault |"))
    for ln in lines[start + 2:]:
        if not ln.startswith("|"):
            return
        yield [c.strip() for c in ln.strip("|").split(" | ")]


def _file(name: str) -> Path:
    if "/" in name:
        return ROOT / name
    found = [p for p in (ROOT / "tests").rglob(name)]
    assert len(found) == 1, f"{name}: {len(found)} files of that name under tests/"
    return found[0]


def _tests(path: Path) -> list[str]:
    assert path.is_file(), f"{path} does not exist"
    return re.findall(r"^def (test_\w+)", path.read_text(), re.M)


def test_every_row_of_the_reliability_table_names_tests_that_exist():
    rows = list(_rows())
    assert len(rows) >= 20
    for fault, how, *_ in rows:
        names, path = [], None
        for token in re.findall(r"`([^`]+)`", how):
            token = re.sub(r"\[[^\]]*\]$", "", token)  # a parameter id
            if ".py" in token:
                file, _, name = token.partition("::")
                path = _file(file)
                tests = _tests(path)
                names.append(file)
                if name:
                    part = name.strip("…")
                    ok = any(part in t if name.startswith("…") else t.startswith(part) if name.endswith("…")
                             else t == name for t in tests)
                    assert ok, f"row {fault!r}: no test {name} in {path}"
            elif token.startswith("…"):
                assert path is not None, f"row {fault!r}: {token} names no file"
                part = token.strip("…")
                assert any(part in t for t in _tests(path)), f"row {fault!r}: no test with {part!r} in {path}"
        assert names, f"row {fault!r} names no test"


def test_the_links_of_the_reliability_doc_reach_a_section():
    """Every ``[…](file.md#anchor)`` of docs/reliability.md names a file in docs/ with a heading of that
    anchor (GitHub's: lower case, punctuation dropped, spaces as hyphens)."""
    links = re.findall(r"\]\(([\w.-]+\.md)#([\w-]+)\)", (ROOT / "docs" / "reliability.md").read_text())
    assert links
    for file, anchor in links:
        heads = re.findall(r"^#+ (.+)$", (ROOT / "docs" / file).read_text(), re.M)
        anchors = {re.sub(r"[^\w\- ]", "", h).strip().lower().replace(" ", "-") for h in heads}
        assert anchor in anchors, f"{file}#{anchor}: no such section"
