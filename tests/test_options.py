"""The one options object: validated once, defaults in one place, nothing dropped, and the
same object whether it comes from the API, the CLI or a header's config line."""

from __future__ import annotations

import json
import re

import pytest

from dsmc_codegen.api import Design, Options, generate, plan, prove
from dsmc_codegen.contract import config_json
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.prove.verify import read_config, verify

from conftest import write


def test_defaults_live_in_one_place():
    o = Options()
    assert (o.format.name, o.controller, o.prefix, o.acc_bits, o.rounding, o.grouping, o.target) == \
        ("q15", "dsmc", "dsmc", None, None, None, None)
    assert Options(controller="pid").prefix == "pid"
    req = o.request()
    assert req.rounding == "nearest" and req.target is None


@pytest.mark.parametrize("kw, match", [
    ({"format": "f32", "acc_bits": 64}, "--acc: a fixed-point option; got it with --float f32"),
    ({"format": "f64", "rounding": "floor"}, "--rounding: a fixed-point option"),
    ({"format": "f32", "grouping": "sig"}, "--grouping: a fixed-point option"),
    ({"controller": "pid", "grouping": "di"}, "--grouping: a DSMC option; got 'di' with --controller pid; "
                                              "expected no --grouping (the PID has one grouping)"),
    ({"controller": "lqr"}, "--controller: unknown controller; got 'lqr'; expected dsmc or pid"),
    ({"target": "pic"}, "--target: unknown target; got 'pic'"),
    ({"prefix": "int"}, "--prefix: a C keyword"),
    ({"grouping": "xy"}, "--grouping: unknown grouping; got 'xy'"),
    ({"rounding": "even"}, "--rounding: unknown mode; got 'even'"),
    ({"acc_bits": 64.0}, "--acc: unsupported accumulator width; got 64.0"),
    ({"format": "q31", "acc_bits": 32}, "--acc: a 32-bit accumulator cannot hold"),
    ({"format": "q12"}, "--fixed: q12 is not a word length"),
])
def test_an_option_that_does_not_apply_is_refused_in_one_line(kw, match):
    with pytest.raises(DsmcError, match=re.escape(match)) as info:
        Options(**kw)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_the_pid_takes_a_target_and_records_it(fmt):
    """The float PID used to drop --target silently, the fixed one raised a raw TypeError."""
    gen = generate(Design(), Options(fmt, controller="pid", target="avr"))
    out = json.loads(config_json(gen.files["pid.h"]))["output"]
    assert out["target"] == "avr" and out["controller"] == "pid"
    assert any(line.startswith("target avr:") for line in gen.summary())


@pytest.mark.parametrize("kw", [{}, {"controller": "pid"}, {"format": "f32"}, {"format": "q7", "rounding": "floor"},
                                {"format": "Q3.12", "grouping": "di", "target": "cortex-m0"},
                                {"format": "q31", "controller": "pid", "acc_bits": 64}])
def test_config_line_rebuilds_the_same_plan_and_files(tmp_path, kw):
    """verify DIR takes the path of the plan just made: the options read back from the
    header plan the same constants and render the same files."""
    design = Design(T=2e-3)
    gen = generate(design, Options(**kw))
    d = write(gen.files, tmp_path / "g")
    back_design, back = read_config(d, gen.options.prefix)
    assert back_design == design
    assert plan(back_design, back) == gen.plan
    assert generate(back_design, back).files == gen.files


def test_in_memory_proof_and_directory_proof_agree(tmp_path):
    gen = generate(Design(), Options("q15", grouping="di"))
    mem = prove(gen, n=3000)
    disk = verify(write(gen.files, tmp_path / "g"), n=3000)
    assert mem == disk and mem.exact and mem.n_steps > 2900
