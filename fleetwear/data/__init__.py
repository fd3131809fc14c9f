"""Data files shipped inside the package (so that an installed, non-editable fleetwear has them).

* ``dong_cao_2022_table1.csv`` – Table 1 of Dong & Cao (2022), Machines 10, 608: the field
  cases of ``fleetwear validate`` and of a fleet run's field check (:mod:`fleetwear.io.field`);
* ``crh3-fleet.toml`` – the default fleet config of ``fleetwear demo`` (``docs/config.md``).

These are the canonical copies: ``data/field/dong_cao_2022_table1.csv`` and
``configs/crh3-fleet.toml`` of a source checkout are symbolic links to them.
"""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path

FIELD_TABLE1_NAME = "dong_cao_2022_table1.csv"
DEMO_CONFIG_NAME = "crh3-fleet.toml"


def _path(name: str) -> Path:
    # A regular (unzipped) package: files() is a real directory on disk.
    return Path(str(files(__name__) / name))


def field_table1_path() -> Path:
    """Path of the shipped Table 1 of Dong & Cao (2022) (the default field file)."""
    return _path(FIELD_TABLE1_NAME)


def demo_config_path() -> Path:
    """Path of the shipped default fleet config (``crh3-fleet.toml``, used by ``fleetwear demo``)."""
    return _path(DEMO_CONFIG_NAME)
