"""The wheel's explicit package list must name every package of the source tree."""
import tomllib
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set(find_packages(str(ROOT), include=["mjav*", "train*"]))
    assert found - listed == set(), "add these packages to pyproject.toml"
    assert "mjav.assets" in listed and config["package-dir"]["mjav.assets"] == "assets"


def test_assets_resolve():
    from mjav.paths import ASSETS_DIR, asset

    assert (ASSETS_DIR / "energy").is_dir()
    assert asset("energy", "jetson_orin_nano.yaml").is_file()


def test_the_evaluation_episode_sets_are_shipped():
    # assets/ ships whole (package-data "**/*"): the val/test sets travel in the wheel (checked with pip wheel)
    from mjav.paths import asset

    assert asset("episodes", "val.json.gz").is_file() and asset("episodes", "test.json.gz").is_file()
