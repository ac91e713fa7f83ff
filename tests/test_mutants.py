"""The proof is not vacuous: every constant of a generated step, nudged, is caught.

Each integer ``#define`` of a generated fixed-point ``.c`` plus one, and each float literal
of a generated float ``.c`` moved up by 16 units in its last place, must make ``verify``
fail on the host with the default vector count, from the vectors alone (the C compared
with its reference output and state after every step). A mutant the compiler refuses
(a static assert of the range proof) counts as caught too. The header's one constant that
the step's .c writes, ``P_STATE_TAG`` (init stores it in the state's tail tag), nudged by
one, must be caught the same way: the references' state holds the generation's tag.
"""

from __future__ import annotations

import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.errors import BuildError, VerificationError
from dsmc_codegen.prove.verify import verify

import re

from conftest import mutants, write


def tag_mutant(header: str, prefix: str) -> str | None:
    """The header with ``P_STATE_TAG`` one more (65535 wraps to 1: never 0), or None where the
    state has no tag."""
    m = re.search(rf"^#define {prefix.upper()}_STATE_TAG \(\(uint16_t\)0x([0-9A-F]{{4}})u\)$", header, re.M)
    if m is None:
        return None
    v = int(m.group(1), 16) % 0xFFFF + 1
    return header[:m.start(1)] + f"{v:04X}" + header[m.end(1):]


CONFIGS = {
    "q15": Options("q15"),
    "q31": Options("q31"),
    "q7": Options("q7"),
    "f32": Options("f32"),
    "f64": Options("f64"),
    "pid-q15": Options("q15", controller="pid"),
}

CASES = []
for label, options in CONFIGS.items():
    gen = generate(Design(), options)
    source = gen.files[f"{options.prefix}.c"]
    for macro, text in mutants(source, options.format):
        CASES.append(pytest.param(label, macro, text, id=f"{label}-{macro}"))
    tagged = tag_mutant(gen.files[f"{options.prefix}.h"], options.prefix)
    if tagged is not None:
        macro = f"{options.prefix.upper()}_STATE_TAG"
        CASES.append(pytest.param(label, macro, tagged, id=f"{label}-{macro}"))


def test_every_constant_is_a_mutant():
    """The enumeration itself: every coefficient, bound and shift of the default q15 and
    f32 files is in it, and each mutant changes exactly one line."""
    for options, expect in ((CONFIGS["q15"], {"DSMC_K_SP", "DSMC_K_SI", "DSMC_K_XR", "DSMC_EPS_I_MAX", "DSMC_SW_CLAMP",
                                                "DSMC_U_MIN_ACC", "DSMC_U_MAX_ACC", "DSMC_OUT_SHIFT", "DSMC_LIN_SHIFT"}),
                            (CONFIGS["f32"], {"DSMC_LAMBDA_P", "DSMC_PHI", "DSMC_INV_PHI", "DSMC_C_S", "DSMC_U_MAX_Q"})):
        source = generate(Design(), options).files[f"{options.prefix}.c"]
        found = mutants(source, options.format)
        assert expect <= {name for name, _ in found}
        for _, text in found:
            diff = [(a, b) for a, b in zip(source.splitlines(), text.splitlines()) if a != b]
            assert len(diff) == 1 and len(text.splitlines()) == len(source.splitlines())
    assert len(CASES) >= 60
    # the tail tag's: the q15 DSMC's and PID's states have one (2 int32 + 3 int16; 2 int32 + 1)
    assert {c.values[0] for c in CASES if c.values[1].endswith("_STATE_TAG")} == {"q15", "pid-q15"}


@pytest.mark.slow  # a nudged-constant sweep: the whole suite runs it
@pytest.mark.parametrize("label, macro, text", CASES)
def test_mutant_is_caught_by_the_vectors_alone(tmp_path, label, macro, text):
    options = CONFIGS[label]
    files = dict(generate(Design(), options).files)
    files[f"{options.prefix}.{'h' if macro.endswith('_STATE_TAG') else 'c'}"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, options.prefix, n=20_000, render_check=False)
