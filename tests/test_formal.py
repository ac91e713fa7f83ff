"""``verify --formal``: Frama-C EVA proves the generated C for every input and every state,
and refuses files that break the invariant or overflow. The ACSL contract in ``P.h`` is
checked without Frama-C; the proofs are skipped (with the reason) only where ``frama-c``
is not on PATH -- ``.ci/run`` installs it, so in CI they run."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, have, write
from dsmc_codegen.api import Design, Options, emit, plan
from dsmc_codegen.errors import BuildError, VerificationError
from dsmc_codegen.prove.formal import MACHDEPS, final_values, fixed_driver, overshoot_cuts, prove_formal
from dsmc_codegen.prove.build import read_state_fields

pytestmark = pytest.mark.slow  # Frama-C EVA

needs_frama_c = pytest.mark.skipif(not have("frama-c"), reason="frama-c not on PATH (Debian 12: apt-get install "
                                   "frama-c-base; .ci/run installs it)")

CONFIGS = {  # id: Options keywords
    "q15-sig": dict(format="q15"),
    "q15-di": dict(format="q15", grouping="di"),
    "q31-acc64": dict(format="q31", acc_bits=64),
    "Q3.4": dict(format="Q3.4"),
    "q7-avr": dict(format="q7", target="avr"),
    "pid-q15": dict(format="q15", controller="pid"),
}


def files_of(tmp_path: Path, name: str = "gen", **options) -> Path:
    return write(emit(Design(), Options(**options)), tmp_path / name)


def edit(path: Path, pattern: str, repl: str) -> None:
    text = path.read_text()
    new, n = re.subn(pattern, repl, text, flags=re.M)
    assert n, f"{pattern!r} not in {path.name}"
    path.write_text(new)


def cli(*args):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", *args], capture_output=True, text=True, env=env)


# --------------------------------------------------------------- the header's ACSL (no Frama-C)

@pytest.mark.parametrize("cfg", CONFIGS, ids=list(CONFIGS))
def test_header_states_the_kinds_invariant(cfg):
    options = Options(**CONFIGS[cfg])
    P, k = options.prefix, options.kind
    bounds = k.state_bounds(plan(Design(), options))
    header = emit(Design(), options)[f"{P}.h"]
    # the tail tags: each exactly its P_STATE_TAG... (init writes them, step never touches them)
    for field, ctype, macro in (("tag8", "uint8_t", "TAG8"), ("tag", "uint16_t", "TAG"), ("tag32", "uint32_t", "TAG32")):
        tag = re.search(rf"^#define {P.upper()}_STATE_{macro} \(\({ctype}\)0x([0-9A-F]+)u?l?\)$", header, re.M)
        if tag:
            bounds = {**bounds, field: (int(tag.group(1), 16),) * 2}
    pred = re.search(rf"/\*@ predicate {P}_valid\({P}_state_t \*st\) =\n(.*?);\n  @\*/", header, re.S)
    assert pred, header
    got = {m.group(2): (int(m.group(1)), int(m.group(3)))
           for m in re.finditer(r"(-?\d+) <= st->(\w+) <= (-?\d+)", pred.group(1))}
    assert got == bounds
    assert list(got) == [name for _, name in read_state_fields(header, P)]  # in struct order
    step = header[:header.index(f"{P}_u_t {P}_step(")]
    assert step.rstrip().endswith(f"/*@ requires \\valid(st);\n  @ requires {P}_valid(st);\n  @ assigns *st;\n"
                                  f"  @ ensures {P}_valid(st);\n  @*/")
    assert f"/*@ requires \\valid(st);\n  @ assigns *st;\n  @ ensures {P}_valid(st);\n  @*/\nvoid {P}_init(" in header


@pytest.mark.parametrize("controller", ["dsmc", "pid"])
def test_float_header_has_the_memory_contract_only(controller):
    options = Options("f32", controller=controller)
    header = emit(Design(), options)[f"{options.prefix}.h"]
    assert "predicate" not in header and "ensures" not in header
    assert header.count("/*@ requires \\valid(st);\n  @ assigns *st;\n  @*/\n") == 2


def test_int64_bounds_are_plain_decimal():
    header = emit(Design(), Options("q31", acc_bits=64))["dsmc.h"]
    assert "-4611686018427387904 <= st->u_prev <= 4611686018427387904" in header
    assert "INT64_C" not in header[header.index("predicate"):header.index("@*/")]


def test_overshoot_cuts_split_at_the_overshoot_from_each_bound():
    bounds = {"x": (-10, 10), "s": (-100, 100), "t": (0, 5)}
    assert overshoot_cuts(bounds, {"x": (-10, 10), "s": (-107, 103), "t": (-50, 50)}) == {"s": (-93, 97)}


def test_final_values_read_eva_s_final_states():
    log = ("[eva:final-states] Values at end of function dsmc_step:\n  e ∈ [-65535..65535]\n"
           "  st{.x2; .x3; .xd_prev} ∈ [--..--]\n    .[bits 48 to 63] ∈ UNINITIALIZED\n"
           "    .u_prev ∈ [-1827370968..1827370968]\n    .eps_i ∈ {-3; 0; 4}\n"
           "[eva:final-states] Values at end of function dsmc_init:\n    .u_prev ∈ [-5..7],0%2\n")
    assert final_values(log, "dsmc_step") == {"u_prev": (-1827370968, 1827370968), "eps_i": (-3, 4)}
    assert final_values(log, "dsmc_init") == {"u_prev": (-5, 7)}


def test_driver_covers_the_whole_range_when_split():
    fmt = Options("q15").format
    text, asserts = fixed_driver("p", fmt, {"a": (-9, 9)}, {"a": (-4, 5)})
    assert ("Frama_C_long_long_interval(-9LL, -5LL)" in text and "Frama_C_long_long_interval(-4LL, 5LL)" in text
            and "Frama_C_long_long_interval(6LL, 9LL)" in text)
    assert sorted(asserts.values()) == ["init_makes_a", "split_a_0_reached", "split_a_1_reached",
                                        "split_a_2_reached", "step_keeps_a"]
    text, asserts = fixed_driver("p", fmt, {"a": (-9, 9)}, {"a": (-9, 5)})  # no empty piece below
    assert "Frama_C_interval_split(0, 1)" in text and "split_a_2_reached" not in asserts.values()
    lines = text.splitlines()
    assert all("assert " + name + ":" in lines[i - 1] for i, name in asserts.items())


def test_missing_frama_c_is_one_build_error(tmp_path, monkeypatch):
    d = files_of(tmp_path, format="q15")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BuildError, match="frama-c not found on PATH"):
        prove_formal(d)


def test_cli_without_frama_c_says_so_in_one_line(tmp_path):
    d = files_of(tmp_path, format="q15")
    env = {"PATH": str(tmp_path), "PYTHONPATH": str(REPO), "HOME": os.environ.get("HOME", "/")}
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "verify", str(d), "--formal"], capture_output=True,
                       text=True, env=env)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "frama-c not found on PATH" in r.stderr and "Traceback" not in r.stderr


def test_cli_refuses_vector_options_with_formal(tmp_path):
    r = cli("verify", str(files_of(tmp_path, format="q15")), "--formal", "--vectors", "5")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--formal" in r.stderr


# --------------------------------------------------------------- the proofs (Frama-C)

@needs_frama_c
@pytest.mark.parametrize("cfg", CONFIGS, ids=list(CONFIGS))
def test_formal_proves_the_generated_files(tmp_path, cfg):
    res = prove_formal(files_of(tmp_path, **CONFIGS[cfg]))
    assert res.alarms == 0 and res.machdeps == MACHDEPS == ("x86_16", "x86_32")
    assert "the state invariant, for all inputs and states" in res.proved and not res.not_proved
    assert res.properties > 20  # contracts, the driver's assertions, the runtime's preconditions
    assert res.summary().startswith(f"formal: {Options(**CONFIGS[cfg]).prefix}.c: EVA proves no run-time error")
    if CONFIGS[cfg].get("controller") == "pid":  # the anti-windup holds by a case split at S_MAX - DB
        p = plan(Design(), Options(**CONFIGS[cfg]))
        assert res.splits == (("integral", -(p.s_max - p.dbound), p.s_max - p.dbound),)


@needs_frama_c
@pytest.mark.parametrize("controller", ["dsmc", "pid"])
def test_formal_float_proves_no_invalid_operation_and_says_what_it_does_not(tmp_path, controller):
    res = prove_formal(files_of(tmp_path, format="f32", controller=controller))
    assert res.alarms == 0 and "no NaN or infinity and the output in [u_min, u_max]" in res.proved
    assert "not proved: that the state stays in that box" in res.summary()


@needs_frama_c
def test_formal_refuses_clamps_widened_to_the_full_word(tmp_path):
    d = files_of(tmp_path, format="q15")
    for name in ("U_MIN_ACC", "EPS_I_MAX"):
        edit(d / "dsmc.c", rf"^(#define DSMC_{name} ).*$", r"\1INT32_MIN" if "MIN" in name else r"\1INT32_MAX")
    edit(d / "dsmc.c", r"^(#define DSMC_U_MAX_ACC ).*$", r"\1INT32_MAX")
    with pytest.raises(VerificationError, match=r"cannot prove dsmc.h:\d+: postcondition in dsmc_step.*u_prev in "
                                                r"\[-\d+, \d+\], outside \[-1073741824, 1073741824\]"):
        prove_formal(d)


@needs_frama_c
def test_formal_refuses_a_real_overflow(tmp_path):
    d = files_of(tmp_path, format="q15")
    edit(d / "dsmc.c", r"^#define DSMC_LIN_SHIFT 1u", "#define DSMC_LIN_SHIFT 0u")  # the sum no longer fits
    with pytest.raises(VerificationError, match=r"dsmc_fixed.h:\d+: signed overflow in dsmc_add_i32"):
        prove_formal(d)


@needs_frama_c
def test_formal_checks_the_runtime_preconditions(tmp_path):
    d = files_of(tmp_path, format="q15")
    edit(d / "dsmc.c", r"-DSMC_EPS_I_MAX, DSMC_EPS_I_MAX\)", "DSMC_EPS_I_MAX, -DSMC_EPS_I_MAX)")  # clamp lo > hi
    with pytest.raises(VerificationError, match=r"a precondition \(DSMC_FIXED_CHECK\) of a dsmc_fixed.h primitive"):
        prove_formal(d)


@needs_frama_c
def test_formal_refuses_a_header_without_its_contracts(tmp_path):
    d = files_of(tmp_path, format="q15")
    text = (d / "dsmc.h").read_text()
    (d / "dsmc.h").write_text(re.sub(r"/\*@.*?\*/\n", "", text, flags=re.S))
    with pytest.raises(VerificationError, match="dsmc_init has no ACSL assigns clause"):
        prove_formal(d)


@needs_frama_c
def test_cli_formal_exit_codes_and_one_line(tmp_path):
    d = files_of(tmp_path, format="q15")
    r = cli("verify", str(d), "--formal")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("\n") == 1 and re.fullmatch(
        r"formal: dsmc.c: EVA proves no run-time error, the runtime's preconditions and the state invariant, for "
        r"all inputs and states \(machdeps x86_16, x86_32; DSMC_SHIFT_BY_WORDS=0; the 32-bit shape, DSMC_8BIT_SHAPE=0 "
        r"\(the 8-bit shape: verify's vectors\)\): 0 alarms in \d+\.\d s\n", r.stdout)
    edit(d / "dsmc.c", r"^#define DSMC_LIN_SHIFT 1u", "#define DSMC_LIN_SHIFT 0u")
    r = cli("verify", str(d), "--formal")
    assert r.returncode == 1 and r.stdout == "" and r.stderr.count("\n") == 1
    assert "signed overflow in dsmc_add_i32" in r.stderr and "Traceback" not in r.stderr
