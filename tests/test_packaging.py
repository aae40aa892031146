"""The repository as a user gets it: a wheel (not an editable install) works from an empty folder, the
bubble scale is ``mesofoam.calibrate`` (no top-level ``calibrate``), ``mesofoam run`` finds its default
scene inside the package; nothing a test, benchmark or doc needs lives outside the repository."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The package built as a wheel and installed (without its dependencies, which this venv has) into a
    folder of its own; (python environment, an empty working folder)."""
    pytest.importorskip("setuptools", minversion="77")
    d = tmp_path_factory.mktemp("wheel")
    # built from a copy: setuptools writes build/ and *.egg-info into the tree it builds, and two test
    # workers building the checkout at once broke each other's build
    src = d / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "out", "results", "build", "*.egg-info",
                                                              "__pycache__", ".pytest_cache", "_work"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(d),
                    str(src)], check=True, capture_output=True)
    wheel = next(d.glob("mesofoam-*.whl"))
    target = d / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    empty = d / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    return env, empty, target


def _py(code, env, cwd):
    return subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def test_wheel_imports_as_mesofoam_calibrate_and_not_calibrate(installed):
    env, empty, target = installed
    r = _py("import mesofoam, mesofoam.calibrate.foam.coarsen as c; print(mesofoam.__file__, c.__file__)", env, empty)
    assert r.returncode == 0, r.stderr
    assert all(p.startswith(str(target)) for p in r.stdout.split()), r.stdout  # the wheel, not the checkout
    r = _py("import calibrate", env, empty)
    assert r.returncode == 1 and "No module named 'calibrate'" in r.stderr
    # the lattice's FFTW wisdom is package data: a plan from the wheel takes it
    r = _py("import numpy as np; from mesofoam.lattice import fft; fft.make_plan('pyfftw', 2, 64, np.float64); "
            "print(fft.WISDOM_FILE, fft.WISDOM['loaded'])", env, empty)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(target / "mesofoam" / "lattice" / "fftw_wisdom.json"), "True"], r.stdout


def test_mesofoam_run_starts_from_an_empty_folder(installed):
    """`mesofoam run` with no scene reads the default scene packaged with the wheel and starts its stages
    (stopped once it has said so)."""
    env, empty, target = installed
    p = subprocess.Popen([sys.executable, "-m", "mesofoam", "run", "--no-progress"], env=env, cwd=empty,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()
        second = p.stdout.readline()
    finally:
        p.kill()
        p.communicate(timeout=60)
    assert first.startswith("scene ") and "stages calibrate -> lattice -> analysis" in first, first
    assert str(target / "mesofoam" / "runs" / "default.toml") in first
    assert second.startswith("calibrate: 3 samples of 80 bubbles"), second


def test_nothing_outside_the_repository_is_needed():
    """No test, benchmark, doc or source file points beside the repository (the folder of the
    project's own notes next to it, or a path climbing out of it)."""
    bad = []
    beside = "sha" + "red"  # the folder's name, spelled so that this file does not name it itself
    pattern = re.compile(rf"\.\./{beside}|parents\[\d\]\.parent|/work/{beside}|DESIGN\.md|STYLE\.md")
    for folder in ("tests", "benchmarks", "docs", "mesofoam", "calibrate", "runs"):
        for f in (ROOT / folder).rglob("*"):
            if f.suffix in (".py", ".md", ".toml") and f != Path(__file__):
                for i, line in enumerate(f.read_text().splitlines(), 1):
                    if pattern.search(line) and "docs/design.md" not in line:
                        bad.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not bad, "\n".join(bad)
