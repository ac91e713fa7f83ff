"""Golden files for the default configuration: any change to the generated C is a
visible diff in review. Regenerate deliberately with DSMC_REGEN_GOLDEN=1."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.design.model import Design

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_default_configuration_matches_golden(fmt):
    files = emit(Design(), Options(parse_format(fmt)))
    where = GOLDEN / f"default_{fmt}"
    if os.environ.get("DSMC_REGEN_GOLDEN"):
        where.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            (where / name).write_text(text)
    expected = {p.name: p.read_text() for p in where.iterdir()}
    assert expected.keys() == files.keys()
    for name, text in files.items():
        assert text == expected[name], f"{name} differs from tests/golden/default_{fmt}/{name}"
