"""Shared fixtures. Hypothesis is derandomised everywhere (CI or not) so a failure
reproduces from the same command; its example database is off for the same reason."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

from dsmc_codegen.api import Options, emit  # noqa: E402
from dsmc_codegen.fixed.formats import parse_format  # noqa: E402
from dsmc_codegen.design.model import Design  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def write(files: dict[str, str], where: Path) -> Path:
    where.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (where / name).write_text(text, encoding="utf-8")
    return where


@pytest.fixture
def generate(tmp_path):
    """generate(design, "q15", prefix=..., **options) -> directory with the files."""
    counter = iter(range(10_000))

    def _gen(design: Design | None = None, fmt: str = "f32", prefix: str = "dsmc", **options) -> Path:
        files = emit(design or Design(), Options(parse_format(fmt), prefix=prefix, **options))
        return write(files, tmp_path / f"gen{next(counter)}")

    return _gen


def have(tool: str) -> bool:
    return shutil.which(tool) is not None
