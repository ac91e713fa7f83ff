"""Golden files for the default configuration: any change to the generated C is a
visible diff in review. Regenerate deliberately with DSMC_REGEN_GOLDEN=1.

The controller files are stored as they are and compared byte for byte. The runtime
headers, copied verbatim from c_runtime/ into every file set, are not stored again: the
golden directory keeps one ``runtime.sha256`` (``sha256  filename`` lines, as
``sha256sum`` writes them) and their digests are compared instead."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.contract import RUNTIME_FILES_FIXED, RUNTIME_FILES_FLOAT
from dsmc_codegen.design.model import Design
from dsmc_codegen.fixed.formats import parse_format

GOLDEN = Path(__file__).parent / "golden"
RUNTIME_HEADERS = frozenset(RUNTIME_FILES_FIXED) | frozenset(RUNTIME_FILES_FLOAT)
DIGESTS = "runtime.sha256"


def digest_lines(files: dict[str, str]) -> str:
    """The ``sha256  filename`` lines of the runtime headers among `files`, by name."""
    return "".join(f"{hashlib.sha256(text.encode('utf-8')).hexdigest()}  {name}\n"
                   for name, text in sorted(files.items()) if name in RUNTIME_HEADERS)


def golden_view(files: dict[str, str]) -> dict[str, str]:
    """What a golden directory holds for an emitted file set: every file but the runtime
    headers as it is, and the digests of the runtime headers."""
    view = {name: text for name, text in files.items() if name not in RUNTIME_HEADERS}
    view[DIGESTS] = digest_lines(files)
    return view


def golden_mismatches(files: dict[str, str], stored: dict[str, str]) -> list[str]:
    """Where an emitted file set and the stored golden files (name -> text) disagree."""
    want = golden_view(files)
    out = [f"{name}: emitted, not in the golden files" for name in sorted(want.keys() - stored.keys())]
    out += [f"{name}: in the golden files, not emitted" for name in sorted(stored.keys() - want.keys())]
    for name in sorted((want.keys() & stored.keys()) - {DIGESTS}):
        if want[name] != stored[name]:
            out.append(f"{name}: differs from the golden copy")
    got_sums = dict(reversed(line.split("  ", 1)) for line in want[DIGESTS].splitlines())
    stored_sums = dict(reversed(line.split("  ", 1)) for line in stored.get(DIGESTS, "").splitlines())
    for name in sorted(got_sums.keys() | stored_sums.keys()):
        if got_sums.get(name) != stored_sums.get(name):
            out.append(f"{name}: sha256 {got_sums.get(name)} emitted, {stored_sums.get(name)} in {DIGESTS}")
    return out


def read_golden(where: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in where.iterdir()}


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_default_configuration_matches_golden(fmt):
    files = emit(Design(), Options(parse_format(fmt)))
    assert files.keys() & RUNTIME_HEADERS, "no runtime header emitted"
    where = GOLDEN / f"default_{fmt}"
    if os.environ.get("DSMC_REGEN_GOLDEN"):
        where.mkdir(parents=True, exist_ok=True)
        view = golden_view(files)
        for p in where.iterdir():
            if p.name not in view:
                p.unlink()
        for name, text in view.items():
            (where / name).write_text(text)
    assert golden_mismatches(files, read_golden(where)) == [], f"see tests/golden/default_{fmt}/"


def test_golden_check_catches_changes():
    """A changed runtime header, a changed or extra controller file and a missing one all fail."""
    files = emit(Design(), Options(parse_format("q15")))
    stored = read_golden(GOLDEN / "default_q15")
    assert golden_mismatches(files, stored) == []
    runtime = dict(files, **{"dsmc_fixed.h": files["dsmc_fixed.h"].replace("Contract:", "Contract -", 1)})
    assert [m.split(":")[0] for m in golden_mismatches(runtime, stored)] == ["dsmc_fixed.h"]
    controller = dict(files, **{"dsmc.c": files["dsmc.c"] + "\n"})
    assert golden_mismatches(controller, stored) == ["dsmc.c: differs from the golden copy"]
    extra = dict(files, **{"dsmc_extra.h": ""})
    assert golden_mismatches(extra, stored) == ["dsmc_extra.h: emitted, not in the golden files"]
    missing = {name: text for name, text in files.items() if name != "dsmc_runtime.h"}
    assert [m.split(":")[0] for m in golden_mismatches(missing, stored)] == ["dsmc_runtime.h"]
