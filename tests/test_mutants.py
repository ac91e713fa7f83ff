"""The proof is not vacuous: every constant of a generated step, nudged, is caught.

Each integer ``#define`` of a generated fixed-point ``.c`` plus one, and each float literal
of a generated float ``.c`` moved up by 16 units in its last place, must make ``verify``
fail on the host with the default vector count, from the vectors alone (the C compared
with its reference output and state after every step). A mutant the compiler refuses
(a static assert of the range proof) counts as caught too. The header's constants that
the step's .c writes, ``P_STATE_TAG8``, ``P_STATE_TAG``, ``P_STATE_TAG32`` (init stores each
in its tail tag), nudged by one, must be caught the same way: the references' state holds
the generation's tags.
"""

from __future__ import annotations

import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.errors import BuildError, VerificationError
from dsmc_codegen.prove.verify import verify

import re

from conftest import mutants, write


def tag_mutants(header: str, prefix: str) -> list[tuple[str, str]]:
    """``(macro, header)`` with each ``P_STATE_TAG...`` of the state's tail tags one more (the
    largest value wraps to 1: never 0); none where the state has no tag."""
    found = []
    for m in re.finditer(rf"^#define ({prefix.upper()}_STATE_TAG(?:8|32)?) \(\(uint(8|16|32)_t\)0x([0-9A-F]+)u?l?\)$",
                         header, re.M):
        top = (1 << int(m.group(2))) - 1
        v = int(m.group(3), 16) % top + 1
        found.append((m.group(1), header[:m.start(3)] + f"{v:0{len(m.group(3))}X}" + header[m.end(3):]))
    return found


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
    for macro, tagged in tag_mutants(gen.files[f"{options.prefix}.h"], options.prefix):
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
    # the tail tags': the q15 DSMC's and PID's states have a tag (2 int32 + 3 int16; 2 int32 + 1),
    # q31's a tag32 (2 int64 + 3 int32), q7's a tag8 (2 int32 + 3 int8)
    tags = {(c.values[0], c.values[1]) for c in CASES if "_STATE_TAG" in c.values[1]}
    assert tags == {("q15", "DSMC_STATE_TAG"), ("pid-q15", "PID_STATE_TAG"), ("q31", "DSMC_STATE_TAG32"),
                    ("q7", "DSMC_STATE_TAG8")}


@pytest.mark.slow  # a nudged-constant sweep: the whole suite runs it
@pytest.mark.parametrize("label, macro, text", CASES)
def test_mutant_is_caught_by_the_vectors_alone(tmp_path, label, macro, text):
    options = CONFIGS[label]
    files = dict(generate(Design(), options).files)
    files[f"{options.prefix}.{'h' if '_STATE_TAG' in macro else 'c'}"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, options.prefix, n=20_000, render_check=False)
