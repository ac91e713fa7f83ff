"""The proof is not vacuous: every constant of a generated step, nudged, is caught.

Each integer ``#define`` of a generated fixed-point ``.c`` plus one, and each float literal
of a generated float ``.c`` moved up by 16 units in its last place, must make ``verify``
fail on the host with the default vector count, from the vectors alone (the C compared
with its reference output and state after every step). A mutant the compiler refuses
(a static assert of the range proof) counts as caught too.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.errors import BuildError, VerificationError
from dsmc_codegen.prove.verify import verify

from conftest import write

CONFIGS = {
    "q15": Options("q15"),
    "q31": Options("q31"),
    "q7": Options("q7"),
    "f32": Options("f32"),
    "f64": Options("f64"),
    "pid-q15": Options("q15", controller="pid"),
}

_DEFINE = re.compile(r"^#define (\w+) (.*?)(?=\s*(?:/\*|$))", re.M)
_INT = re.compile(r"(?<![\w.])(-?\d+)(?=[uL)]*\s*$|[uL]?\)+\s*$)")
_FLOAT = re.compile(r"^\(?(-?[0-9.]+(?:e[+-]?\d+)?)(f?)\)?$")


def mutants(text: str, fmt) -> list[tuple[str, str]]:
    """(macro name, mutated text) for every constant #define of a generated .c."""
    out = []
    for m in _DEFINE.finditer(text):
        name, body = m.group(1), m.group(2)
        if name.startswith("__STDC_"):  # C++ feature-test macros (their value is not read), not constants
            continue
        if fmt.is_fixed:
            v = _INT.search(body)
            if not v:
                continue
            new = body[:v.start(1)] + str(int(v.group(1)) + 1) + body[v.end(1):]
        else:
            v = _FLOAT.match(body)
            if not v:
                continue
            t = np.float32 if fmt.name == "f32" else np.float64
            w = t(float(v.group(1)))
            for _ in range(16):
                w = np.nextafter(w, t(np.inf))
            lit = (str(w) if fmt.name == "f32" else repr(float(w))) + v.group(2)
            new = f"({lit})" if lit.startswith("-") else lit
        out.append((name, text[:m.start(2)] + new + text[m.end(2):]))
    return out


CASES = []
for label, options in CONFIGS.items():
    gen = generate(Design(), options)
    source = gen.files[f"{options.prefix}.c"]
    for macro, text in mutants(source, options.format):
        CASES.append(pytest.param(label, macro, text, id=f"{label}-{macro}"))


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


@pytest.mark.parametrize("label, macro, text", CASES)
def test_mutant_is_caught_by_the_vectors_alone(tmp_path, label, macro, text):
    options = CONFIGS[label]
    files = dict(generate(Design(), options).files)
    files[f"{options.prefix}.c"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, options.prefix, n=20_000, render_check=False)
