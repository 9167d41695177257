"""Shared fixtures: the paper's parameter set (paper Section 5.3) as loaded by the project."""

from __future__ import annotations

import pathlib

import pytest
import yaml

import model

REPO = pathlib.Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_params() -> model.Parameters:
    """``model.load_parameters(config/paper.yaml)`` (immutable, so shared by the session)."""
    return model.load_parameters(PAPER_YAML)


@pytest.fixture
def paper_config() -> dict:
    """The raw YAML mapping of config/paper.yaml, a fresh copy per test (tests may mutate it)."""
    with open(PAPER_YAML) as f:
        return yaml.safe_load(f)
