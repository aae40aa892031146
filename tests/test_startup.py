"""Commands start fast because reading a scene or a foam file loads none of the heavy machinery (the
timings themselves are measured by benchmarks/bench_startup.py, not here): before a command's first
line, no numba, xarray, scipy, dask or matplotlib is imported."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "xarray", "scipy", "dask", "distributed", "matplotlib", "pandas", "netCDF4", "pyfftw")


@pytest.mark.parametrize("code", [
    "import mesofoam.cli; mesofoam.cli.build_parser()",
    "import mesofoam.pipeline",
    f"import mesofoam.scene as s; [s.load(p) for p in {sorted(str(p) for p in (ROOT / 'runs').glob('*.toml'))!r}]",
    f"from mesofoam.commands.foam import load_foam; load_foam({str(ROOT / 'tests/data/evolver/voronoi_N400_s777.fe')!r})",
], ids=["cli", "the pipeline (run, calibrate, lattice)", "every scene of runs/", "a foam file"])
def test_nothing_heavy_before_the_first_line(code):
    probe = code + f"; import sys; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "[]", out


def test_foam_relax_runs_without_xarray(tmp_path):
    """The whole `foam relax` command (read, relax, write) imports neither xarray nor pandas (0.3 s of
    its 1 s) nor scipy.sparse.linalg (50 ms: its equilibrium solves need no SuperLU, not even on the
    raw Evolver foam's state) nor importlib.metadata (15 ms: the provenance's versions come from the
    dist-info folders) nor numba (≈ 1 s: its LDLᵀ is QDLDL's, not the compiled path's supernodal one);
    benchmarks/bench_foam.py times the command against Surface Evolver."""
    code = (f"from mesofoam.cli import main; main(['foam', 'relax', "
            f"{str(ROOT / 'tests/data/evolver/voronoi_N400_s777.fe')!r}, '--out', {str(tmp_path / 'r.nc')!r}]); "
            "import sys; print(sorted(m for m in ('xarray', 'pandas', 'dask', 'scipy.sparse.linalg', "
            "'importlib.metadata', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]", out
    assert (tmp_path / "r.nc").stat().st_size > 0


def test_a_named_command_parses_as_with_every_command():
    """build_parser(argv) registers only the named command's module: each module registers exactly the
    command of its own name, and the narrowed parser reads the same arguments the full one does."""
    import argparse
    import importlib
    import pkgutil

    from mesofoam import commands
    from mesofoam.cli import build_parser

    for mod in pkgutil.iter_modules(commands.__path__):
        if mod.name.startswith("_"):
            continue
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(f"mesofoam.commands.{mod.name}").register(sub)
        assert list(sub.choices) == [mod.name]
    for argv in (["foam", "relax", "x.fe", "--out", "r.nc", "--stress", "0.01"],
                 ["lattice", "scene.toml", "--out", "x.nc", "--seed", "2"],
                 ["predict", "cal.nc", "--bubbles", "1600", "--stress", "0.05", "--until-bubbles", "800", "--out", "p.nc"],
                 ["study", "multiscale", "s.toml", "--out", "d"], ["run"]):
        narrow, full = build_parser(argv).parse_args(argv), build_parser().parse_args(argv)
        assert vars(narrow) == vars(full), argv


def test_a_named_command_imports_no_other_command():
    code = ("import sys; from mesofoam.cli import build_parser; build_parser(['foam', 'relax', 'x.fe']); "
            "print(sorted(m for m in sys.modules if m.startswith('mesofoam.commands.') and m != 'mesofoam.commands._args'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "['mesofoam.commands.foam']", out


def test_installed_versions_are_read_as_importlib_metadata_reads_them(tmp_path):
    """provenance() names package versions from their .dist-info folders (sparing importlib.metadata at
    the start of a command): the same versions importlib.metadata gives; two folders for one name (a
    stale install) or none go through importlib.metadata itself."""
    from importlib.metadata import version

    from mesofoam.core import io

    for name in ("xarray", "numpy", "scipy", "netCDF4", "numba", "qdldl"):
        assert io.installed_version(name) == version(name), name
    site = tmp_path / "site"
    (site / "fakepkg").mkdir(parents=True)
    (site / "fakepkg" / "__init__.py").write_text("")
    for v in ("1.0", "2.0"):
        (site / f"fakepkg-{v}.dist-info").mkdir()
        (site / f"fakepkg-{v}.dist-info" / "METADATA").write_text(f"Metadata-Version: 2.1\nName: fakepkg\nVersion: {v}\n")
    sys.path.insert(0, str(site))
    try:
        assert io.installed_version("fakepkg") == version("fakepkg")  # two folders: importlib's choice
        (site / "fakepkg-1.0.dist-info" / "METADATA").unlink()
        (site / "fakepkg-1.0.dist-info").rmdir()
        # one folder: its name is read (the METADATA inside says otherwise here, to show which was read)
        (site / "fakepkg-2.0.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: fakepkg\nVersion: 9\n")
        assert io.installed_version("fakepkg") == "2.0" and version("fakepkg") == "9"
    finally:
        sys.path.remove(str(site))
