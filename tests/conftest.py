"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rotorid.config import read_yaml

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def paper_dict() -> dict:
    """The paper config as a plain dict (mutate freely)."""
    return read_yaml(ROOT / "configs" / "paper.yaml")


@pytest.fixture
def write_config(tmp_path):
    """Write a dict as YAML into tmp_path and return the path."""

    def _write(data: dict, name: str = "case.yaml") -> Path:
        p = tmp_path / name
        p.write_text(yaml.safe_dump(data, sort_keys=False))
        return p

    return _write
