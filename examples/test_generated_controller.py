"""Copy this file into your firmware repository's tests to prove the generated files in CI.

    pip install ./dsmc-codegen pytest    # from a checkout of dsmc-codegen (or a wheel built from it)
    DSMC_GENERATED_DIR=firmware/generated pytest examples/test_generated_controller.py

It renders the files again from the header's config line and requires the same text
(any edit fails at once), then compiles them with cffi, runs 100 000 vectors (random,
steps, sinusoids, full-scale extremes, pushes against the limits, a closed-loop
trajectory, inits across the output range) through them and through the reference, and
fails at the first step whose output or state differs (bit for bit: against the integer
reference in fixed point, against the emulation of the C's float operations in float).
"""

import os

import pytest

import dsmc_codegen.verify as dsmc_verify

GENERATED = os.environ.get("DSMC_GENERATED_DIR", "generated")


def test_generated_controller_matches_reference():
    if not os.path.isdir(GENERATED):  # in CI a missing directory is a failure, never a pass on nothing
        pytest.fail(f"no generated files in {GENERATED!r}: set DSMC_GENERATED_DIR to the directory dsmc-codegen wrote")
    result = dsmc_verify.verify(GENERATED, n=100_000)
    print(result.summary())
    assert result.n_steps > 99_000
