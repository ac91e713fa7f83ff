"""The output never leaves [u_min, u_max]: a limit is a promise to the amplifier. Limits
off the output grid are rounded inward (fixed point: onto the output word's grid; float:
onto the nearest representable value inside), for every format, rounding and kind."""

from __future__ import annotations

import numpy as np
import pytest

import dsmc_codegen as dc
from dsmc_codegen.errors import RepresentationError
from dsmc_codegen.fixed.io import to_words
from dsmc_codegen.prove.build import build_files
from dsmc_codegen.prove.vectors import proof_vectors


def _outputs_in_volts(design, options):
    gen = dc.generate(design, options)
    ctrl = build_files(gen.files, gen.options.prefix)
    vs = proof_vectors(design, gen.options.format, n=3000)
    fmt = gen.options.format
    if fmt.is_fixed:
        w = to_words(design, fmt, vs)
        u = ctrl.run(w.x_meas, w.x_ref, 0, 0).astype(float) * design.scaling.u_fullscale * 2.0**-fmt.frac_bits
    else:
        u = ctrl.run(vs.x_meas, vs.x_ref).astype(float)
    assert gen.options.format and dc.prove(gen, n=3000).exact  # and the proof holds on the same design
    return u


@pytest.mark.parametrize("controller", ["dsmc", "pid"])
@pytest.mark.parametrize("fmt, rounding, limits, fullscale", [
    ("q7", "nearest", (-7.0, 7.0), 10.0),                 # returned 7.031 V before
    ("q15", "floor", (-2.0001, 2.0001), 10.0),            # returned -2.00012 V before
    ("q15", "nearest", (-2.0001, 2.0001), 10.0),
    ("q31", "nearest", (-3.3, 4.7), 10.0),
    ("Q3.12", "floor", (-9.99, 9.99), 10.0),
    ("f32", None, (100.3, 200.0), 200.0),                 # the binary32 nearest to 100.3 is above it
    ("f32", None, (-0.1, 0.3), 10.0),
    ("f64", None, (-0.1, 0.3), 10.0),
])
def test_output_stays_inside_the_limits(controller, fmt, rounding, limits, fullscale):
    design = dc.Design(limits=dc.Limits(*limits), scaling=dc.Scaling(64.0, fullscale))
    opts = {"rounding": rounding} if rounding else {}
    u = _outputs_in_volts(design, dc.Options(fmt, controller=controller, **opts))
    assert u.min() >= limits[0] and u.max() <= limits[1]
    span = limits[1] - limits[0]
    assert u.max() > limits[1] - 0.05 * span or u.min() < limits[0] + 0.05 * span  # a limit is really reached


def test_limits_with_fewer_than_two_output_words_are_refused():
    design = dc.Design(limits=dc.Limits(-10.0, 10.0), scaling=dc.Scaling(0.002, 30.0))
    with pytest.raises(RepresentationError, match="output word"):
        dc.generate(design, dc.Options("Q15.0", rounding="floor"))
