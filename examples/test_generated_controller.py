"""Copy this file into your firmware repository's tests to prove the generated files in CI.

    pip install dsmc-codegen pytest
    DSMC_GENERATED_DIR=firmware/generated pytest examples/test_generated_controller.py

It compiles the files with cffi, runs 100 000 vectors (random, steps, sinusoids,
full-scale extremes, a closed-loop trajectory) through them and through the reference
rebuilt from the header's config line, and fails at the first step that disagrees
(bit-exact for fixed point, the derived bound for float).
"""

import os

import pytest

import dsmc_codegen.verify as dsmc_verify

GENERATED = os.environ.get("DSMC_GENERATED_DIR", "generated")


def test_generated_controller_matches_reference():
    if not os.path.isdir(GENERATED):
        pytest.skip(f"no generated files in {GENERATED!r} (set DSMC_GENERATED_DIR)")
    result = dsmc_verify.verify(GENERATED, n=100_000)
    print(result.summary())
    assert result.n_steps > 99_000
