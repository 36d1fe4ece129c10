"""The distribution ships what a non-editable install needs: the configs beside the packages."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from fnmatch import fnmatch
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_package_data_covers_every_shipped_config() -> None:
    """Each YAML file under zoo_configs/ matches a package-data glob of a listed package."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "zoo_configs*" in setuptools["packages"]["find"]["include"]
    data = setuptools["package-data"]
    files = sorted((ROOT / "zoo_configs").rglob("*.yml"))
    assert len(files) >= 3
    for path in files:
        rel = path.relative_to(ROOT)
        package = ".".join(rel.parent.parts)
        assert any(fnmatch(rel.name, g) for g in data.get(package, [])), f"{rel} not shipped"


@pytest.mark.slow
def test_wheel_holds_the_configs_and_finds_them(tmp_path: Path) -> None:
    """Build a wheel from a copy of the sources, then resolve a config from the unpacked wheel."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.cfg", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("sb3_continuing", "wrappers", "zoo_configs"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    pip = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    subprocess.run([*pip, "-w", str(tmp_path / "dist"), str(src)], check=True, timeout=300)
    (wheel,) = (tmp_path / "dist").glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "zoo_configs").rglob("*.yml"))
    assert sorted(n for n in names if n.startswith("zoo_configs/")) == shipped
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import sb3_continuing.runs.config as c; "
        "import sb3_continuing.runs.experiment as e; "
        "assert c.__file__.startswith(sys.argv[1]), c.__file__; "
        "print(c.load_run_config('ContinuingReacher-noreset').preset, "
        "len(e.shipped_experiments())); "
        "print(c.load_run_config('x-reset', 'zoo_configs/sac.yml', 'sac').source)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "site")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"},
        timeout=300,
        check=True,
    )
    lines = out.stdout.splitlines()
    experiments = len(list((ROOT / "zoo_configs" / "experiments").glob("*.yml")))
    assert lines[0].split() == ["paper", str(experiments)]
    # the README's "-conf zoo_configs/sac.yml" outside a checkout finds the shipped file
    assert lines[1] == str(tmp_path / "site" / "zoo_configs" / "sac.yml")
