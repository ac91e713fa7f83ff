"""A hostile user walks the command line: every flag of ``generate`` and ``simulate`` and every
key of a TOML file, given values a hostile user would try (floats at the extremes,
denormals, nan, inf, huge integers, wrong TOML types, strings, empty strings, bytes that are
not UTF-8). Whatever the mix, the command ends with exit 0, or exit 2 and exactly one line
``dsmc-codegen: error: ...`` naming what was given and what was expected; never a traceback,
never another status, and never the arithmetic net of cli.main (an input the validation
missed). Generation runs with --no-verify, simulation with one short experiment, so that the
walk stays well under 30 s."""

from __future__ import annotations

import importlib
import io
import json
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from dsmc_codegen.cli import main
from dsmc_codegen.cli.main import MAX_VECTORS
from dsmc_codegen.prove import formal, on_target
from dsmc_codegen.prove.on_target import TargetResult
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.sim import trajectories
from dsmc_codegen.design.config import SCHEMA

pytestmark = pytest.mark.slow  # long walks over every flag

cli_main = importlib.import_module("dsmc_codegen.cli.main")  # the module (dsmc_codegen.cli.main is the function)
NET = "the arithmetic failed on this input"  # cli.main's net: reaching it means a validation gap

HOSTILE_NUMBERS = ["0", "-0.0", "1e-320", "-1e-320", "5e-324", "2.2250738585072014e-308", "1e308", "-1e308",
                   "1.7976931348623157e308", "inf", "-inf", "nan", "-nan", "1e-200", "1e200", "1e-12", "1e12",
                   "1e13", "-1", "1", "0.5", "9" * 400, "-" + "9" * 400, "1_000", "1e400", "-1e-12", "1e-13"]
BAD_TEXT = ["", " ", "\x00", "é", "9" * 400, "-1", "nan", ",", "x" * 300, "../x", "dsmc_fixed", "Q99.99", "q15/acc16"]
HOSTILE_INTS = ["0", "-5", "1", "10", "9" * 30, "9" * 400, "-" + "9" * 30, "1e3", "nan", "", "2.5", "100000000"]

# a number flag: mostly a float argparse takes (the hostile part is the value), now and then text
number = st.one_of(st.sampled_from(HOSTILE_NUMBERS),
                   st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True).map(repr),
                   st.floats(1e-3, 1e3).map(repr), st.floats(-1e3, -1e-3).map(repr))
bad_text = st.one_of(st.sampled_from(BAD_TEXT), st.text(max_size=8))
integer = st.one_of(st.sampled_from(HOSTILE_INTS), st.integers(-(2**70), 2**70).map(str), st.integers(1, 50).map(str))


def choice(*valid: str):
    """Mostly one of the valid values, so that the walk gets past the parser; sometimes not."""
    return st.sampled_from([*valid] * 4 + [None]).flatmap(lambda v: bad_text if v is None else st.just(v))


# the paper's values, which the walk scales by powers of ten and flips in sign
DEFAULTS = {"--b": 126.8, "--k": 5.943e6, "--d": 1.141e8, "--M": 1e-3, "--B": 0.1268, "--K": 5943.0, "--D": 1.141e5,
            "--T": 0.004, "--lambda-p": 30.0, "--lambda-i": 1.0, "--lambda-s": 1e4, "--phi": 100.0, "--delta-p": 1e3,
            "--kp": 0.017, "--ki": 0.534, "--kd": 2e-4, "--u-min": -10.0, "--u-max": 10.0, "--x-fullscale": 64.0,
            "--u-fullscale": 10.0}


def near(flag: str):
    """The paper's value of ``flag`` times 10^j (|j| <= 9), now and then negated."""
    return st.tuples(st.integers(-9, 9), st.sampled_from([1.0, 1.0, 1.0, -1.0]), st.floats(0.5, 2.0)).map(
        lambda t: repr(DEFAULTS[flag] * 10.0**t[0] * t[1] * t[2]))


def numeric(flag: str):
    return st.sampled_from([True, True, False]).flatmap(lambda n: near(flag) if n else number)


PLANT_FORMS = (("--b", "--k", "--d"), ("--M", "--B", "--K", "--D"))
OTHER_NUMERIC = ("--T", "--lambda-p", "--lambda-i", "--lambda-s", "--phi", "--delta-p", "--kp", "--ki", "--kd",
                 "--u-min", "--u-max", "--x-fullscale", "--u-fullscale")


@st.composite
def numeric_flags(draw):
    """Up to three of the design's numbers, and a plant in one form (as a user gives it)."""
    out = [(f, draw(numeric(f))) for f in draw(st.lists(st.sampled_from(OTHER_NUMERIC), max_size=3, unique=True))]
    form = draw(st.sampled_from(["none", "none", "bkd", "mbkd", "tf"]))
    if form == "bkd":
        out += [(f, draw(numeric(f))) for f in draw(st.lists(st.sampled_from(PLANT_FORMS[0]), min_size=1,
                                                             max_size=3, unique=True))]
    elif form == "mbkd":
        out += [(f, draw(numeric(f))) for f in PLANT_FORMS[1]]
    elif form == "tf":
        out += [("--num", draw(st.one_of(numeric("--d"), st.lists(number, max_size=2).map(",".join)))),
                ("--den", draw(st.one_of(st.tuples(numeric("--M"), numeric("--b"), numeric("--k")).map(",".join),
                                         st.lists(number, max_size=4).map(",".join))))]
    return out


OPTION_VALUES = {
    "--gains": choice("dsmc1", "dsmc2"), "--pid": choice("pid1", "pid2"),
}
GENERATE_VALUES = {
    "--fixed": choice("q15", "q31", "q7", "Q15.0", "Q0.7", "Q1.30", "Q3.12", "q15", "Q31.0"),
    "--float": choice("f32", "f64"), "--controller": choice("dsmc", "pid"),
    "--target": choice("avr", "stm8", "cortex-m0", "cortex-m4", "cortex-m4f", "rv32", "host"),
    "--prefix": choice("dsmc", "pid", "piezo_x", "ctl"), "--rounding": choice("nearest", "floor"),
    "--grouping": choice("sig", "ed", "di"), "--acc": choice("32", "64"), "--vectors": integer,
}
SIMULATE_VALUES = {
    "--experiments": choice("setpoint", "sinusoid", "setpoint,disturbance", "arbitrary"),
    "--plant": choice("discrete", "zoh", "hysteresis"),
    "--formats": choice("f64", "f32", "q15", "q31,f64", "q15/acc64", "q15/di", "Q3.12"),
    "--sensor-noise": number,
}


def flag_values(table):
    names = sorted(table)
    return st.lists(st.sampled_from(names), max_size=3, unique=True).flatmap(
        lambda chosen: st.tuples(*(st.tuples(st.just(n), table[n]) for n in chosen)).map(list))


design_flags = st.tuples(numeric_flags(), flag_values(OPTION_VALUES)).map(lambda t: [*t[0], *t[1]])


# TOML values: each key of the schema given a value of any TOML type, hostile inside its type.
toml_number = st.one_of(st.sampled_from(["0", "-0.0", "5e-324", "1e-320", "1e308", "-1e308", "inf", "-inf", "nan",
                                         "9" * 19, "9" * 400, "1e400", "0x7fffffffffffffff", "1e-12", "64", "32",
                                         "0.004", "-10", "10"]),
                        st.floats(allow_nan=False, allow_infinity=False).map(repr))
toml_value = st.one_of(toml_number, st.sampled_from(["true", "false", '""', '" "', '"4e-3"', '"q15"', '"pid"',
                                                     '"\\u00e9"', "[]", "[1, 2, 3]", "[1, true]", '["a"]',
                                                     "{}", "{ a = 1 }", "1979-05-27", '"dsmc_fixed"',
                                                     "[1e308, 1e308, 1e308]", "[5e-324, 1, 5e-324]",
                                                     "[0, 0, 0]", "[nan]"]))
toml_entry = st.sampled_from([(s, k) for s, keys in SCHEMA.items() for k in keys] + [("plant", "mass"),
                                                                                     ("bogus", "x")])
TOML_TEXT = {"preset": ("dsmc1", "dsmc2", "pid1", "pid2"), "format": ("q15", "q31", "f32", "Q3.12", "Q0.7"),
             "prefix": ("dsmc", "ctl"), "rounding": ("nearest", "floor"), "grouping": ("sig", "ed", "di"),
             "target": ("avr", "host", "rv32"), "controller": ("dsmc", "pid")}
SIM_VALUES = {"alpha": 0.35, "beta": 0.06, "gamma": 0.01, "fraction": 0.05, "tau": 1.0}


def toml_value_for(section: str, key: str):
    """A value of the key's own type most of the time (hostile inside it), any type now and then."""
    if key in TOML_TEXT:
        own = st.sampled_from(TOML_TEXT[key]).map(lambda v: f'"{v}"')
    elif key == "out":
        own = st.just('"out"')
    elif key == "acc":
        own = st.sampled_from(["32", "64", "16", "0", "-64", "9" * 30])
    elif key == "normalise_gain":
        own = st.sampled_from(["true", "false"])
    elif key in ("num", "den"):
        own = st.lists(toml_number, min_size=1, max_size=3).map(lambda v: "[" + ", ".join(v) + "]")
    elif key in SIM_VALUES:
        own = st.one_of(toml_number, st.tuples(st.integers(-6, 6), st.sampled_from([1, 1, -1])).map(
            lambda t: repr(SIM_VALUES[key] * 10.0**t[0] * t[1])))
    elif f"--{key.replace('_', '-')}" in DEFAULTS or f"--{key}" in DEFAULTS:
        flag = f"--{key.replace('_', '-')}" if f"--{key.replace('_', '-')}" in DEFAULTS else f"--{key}"
        own = st.one_of(toml_number, near(flag).filter(lambda v: "inf" not in v and "nan" not in v))
    else:
        own = toml_number
    return st.sampled_from([True] * 4 + [False]).flatmap(lambda mine: own if mine else toml_value)


@st.composite
def toml_file(draw) -> bytes:
    if draw(st.integers(0, 9)) == 0:  # raw bytes: not UTF-8, NUL, a BOM, half a table
        return draw(st.sampled_from([b"\xff\xfe", b"[sampling]\nT = 0.004 # \xc3\x28\n", b"\x00", b"[sampling",
                                     b"\xef\xbb\xbf[sampling]\nT = 0.004\n", b"T = 1\n", b"[sampling]\nT = 1\nT = 2\n",
                                     b"[[plant]]\nb = 1\n", b"sampling = 5\n"]))
    entries = draw(st.lists(toml_entry, max_size=5, unique=True))
    sections: dict[str, list[str]] = {}
    for section, key in entries:
        sections.setdefault(section, []).append(f"{key} = {draw(toml_value_for(section, key))}")
    return "".join(f"[{s}]\n" + "\n".join(lines) + "\n" for s, lines in sections.items()).encode()


def run(args: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as exc:  # argparse: usage errors exit 2 with one line
            code = exc.code if isinstance(exc.code, int) else 1
    return code, err.getvalue()


def assert_clean(args, code: int, err: str) -> None:
    assert code in (0, 2), (args, code, err)
    assert "Traceback" not in err, (args, err)
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("dsmc-codegen"), (args, err)
        assert "error" in lines[0], (args, err)
        assert NET not in lines[0], (args, err)


def config_args(d, toml) -> list[str]:
    """--config and the walk's TOML bytes written into ``d``, or nothing when the walk gives none."""
    if toml is None:
        return []
    (d / "c.toml").write_bytes(toml)
    return ["--config", str(d / "c.toml")]


def with_flags(args, pairs):
    for flag, v in pairs:
        args.append(f"{flag}={v}")  # = keeps a value that starts with - a value
    return args


WALK = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                         HealthCheck.too_slow])


@WALK
@given(design=design_flags, options=flag_values(GENERATE_VALUES), toml=st.one_of(st.none(), toml_file()),
       force=st.booleans())
def test_generate_walk(tmp_path_factory, design, options, toml, force):
    d = tmp_path_factory.mktemp("gen")
    args = ["generate", "--no-verify", "-q", "--out", str(d / "out")]
    if force:
        args.append("--force")
    args = with_flags(args + config_args(d, toml), design + options)
    code, err = run(args)
    assert_clean(args, code, err)
    if code == 2:
        assert not (d / "out").exists() or not any((d / "out").iterdir()), "exit 2 wrote files"


CSV = st.sampled_from([b"0,0\n0.01,1\n", b"time_s,position_um\n0,0\n0.02,5\n", b"0,0\n", b"", b"\xff\xfe",
                       b"0,nan\n1,2\n", b"0,inf\n1,2\n", b"1,0\n0,1\n", b"0,0\n1e308,1\n", b"0,0\n5e-324,1\n",
                       b"a,b\nc,d\n", b"0,0,0\n1,1,1\n", b"0;0\n1;1\n", b"0,1e308\n0.01,-1e308\n",
                       b"0,0\n" + b"9" * 400 + b",1\n"])


@settings(WALK, max_examples=40)
# the edges this walk found (each a traceback or the net before its fix), pinned
@example(design=[], options=[("--sensor-noise", "1e308")], toml=None, csv=None, ideal=False)
@example(design=[("--T", "1e-12")], options=[], toml=None, csv=None, ideal=False)
@example(design=[], options=[("--plant", "zoh")], toml=b"[creep]\nfraction = 1e308\n", csv=None, ideal=True)
@example(design=[], options=[("--plant", "zoh")], toml=b"[creep]\nfraction = 0.5\ntau = " + b"9" * 400 + b"\n",
         csv=None, ideal=True)
@example(design=[], options=[("--plant", "hysteresis")], toml=b"[hysteresis]\nalpha = " + b"9" * 400 + b"\n",
         csv=None, ideal=True)
@example(design=[], options=[("--plant", "hysteresis")], toml=b"[hysteresis]\nbeta = 1e308\ngamma = -1e308\n",
         csv=None, ideal=True)
@example(design=[], options=[("--plant", "hysteresis"), ("--experiments", "sinusoid")],
         toml=b"[hysteresis]\nbeta = 0.06\ngamma = -0.06\n", csv=None, ideal=True)
@given(design=design_flags, options=flag_values(SIMULATE_VALUES), toml=st.one_of(st.none(), toml_file()),
       csv=st.one_of(st.none(), CSV), ideal=st.booleans())
def test_simulate_walk(tmp_path_factory, monkeypatch, design, options, toml, csv, ideal):
    # a valid study of many samples is the simulator's time, not the walk's: the walk lowers
    # the bound on the samples of a run, so that such inputs take the refusal's path
    monkeypatch.setattr(trajectories, "MAX_SAMPLES", 20_000)
    d = tmp_path_factory.mktemp("sim")
    given_flags = dict(options)
    # one short experiment and one format unless the walk gives its own: the study of a valid
    # input is the simulator's time, not the walk's
    given_flags.setdefault("--experiments", "setpoint")
    given_flags.setdefault("--formats", "f64")
    args = ["simulate", "-q", "--no-plots", "--out", str(d / "out")]
    if ideal:
        args.append("--ideal-io")
    args += config_args(d, toml)
    if csv is not None:
        (d / "ref.csv").write_bytes(csv)
        args += ["--csv", str(d / "ref.csv")]
    args = with_flags(args, design + list(given_flags.items()))
    code, err = run(args)
    assert_clean(args, code, err)


# ---- verify DIR: its flags with hostile values on directories that generate wrote --------

VERIFY_VALUES = {
    "--vectors": integer, "--seed": integer,
    "--prefix": st.one_of(choice("dsmc", "pid", "ctl"), st.sampled_from(["dsmc_fixed", "dsmc_runtime", "../dsmc",
                                                                          "dsmc.h", "DSMC", "x" * 300, "\x00"])),
    "--target": choice("host", "avr", "stm8", "cortex-m0", "cortex-m4", "cortex-m4f", "rv32"),
    "--json": st.sampled_from(["out.json", "", " ", "nodir/x.json", ".", "\x00", "x" * 300 + ".json", "gen_q15",
                               "/dev/null", "a\nb.json"]),
}
VERIFY_SWITCHES = ("--sanitize", "--formal", "--skip-render-check")
DIRS = ("gen_q15", "gen_f32_pid", "gen_q7_ctl")


@pytest.fixture(scope="module")
def generated_dirs(tmp_path_factory):
    """What generate wrote (no proof: the walk is about verify's flags), three kinds of set."""
    root = tmp_path_factory.mktemp("verify_walk")
    for name, args in (("gen_q15", []), ("gen_f32_pid", ["--float", "f32", "--controller", "pid"]),
                       ("gen_q7_ctl", ["--fixed", "q7", "--prefix", "ctl"])):
        assert main(["generate", "--no-verify", "-q", "--out", str(root / name), *args]) == 0
    return root


class _Fake:
    """Stands for a simulator run or Frama-C (seconds to minutes each): it checks that what
    reaches it is what the flags may pass on, and returns the real result type."""

    def __init__(self):
        self.calls = []

    def on_target(self, c_dir, target, prefix=None, *, n, seed, **_):
        assert Path(c_dir).is_dir() and target in TARGETS and target != "host", (c_dir, target)
        assert type(n) is int and 1 <= n <= MAX_VECTORS and type(seed) is int and 0 <= seed < 2**63, (n, seed)
        self.calls.append("target")
        return TargetResult(target, "q15", n, True, 0.0, "cycles", 1, 1.0, 1, 0, 1, 1, 1, 1, "fake")

    def formal(self, c_dir, prefix=None):
        assert Path(c_dir).is_dir()
        self.calls.append("formal")
        return self

    def summary(self):
        return "formal: stood in for"


@WALK
@example(where="gen_q15", flags=[("--json", "nodir/x.json")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--json", ".")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--json", "\x00")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--target", "avr"), ("--json", "nodir/x.json")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--target", "avr"), ("--json", ".")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--target", "avr"), ("--json", "\x00")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--prefix", "\x00")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--prefix", "dsmc_fixed")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--prefix", "../dsmc")], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--prefix", "x" * 300)], switches=["--formal"], in_dir=True)
@example(where="gen_q15", flags=[("--seed", "9" * 400)], switches=[], in_dir=True)
@example(where="gen_q15", flags=[("--vectors", "-5")], switches=["--sanitize"], in_dir=True)
@given(where=st.sampled_from(DIRS), flags=flag_values(VERIFY_VALUES),
       switches=st.lists(st.sampled_from(VERIFY_SWITCHES), max_size=2, unique=True), in_dir=st.booleans())
def test_verify_walk(generated_dirs, monkeypatch, where, flags, switches, in_dir):
    """verify DIR with its flags given hostile values: exit 0, or 2 with one line, or 1 (one
    line) only where the documentation says (a target's toolchain not installed); no
    traceback, nothing written outside --json. The host proof runs for real (at most 3000
    vectors: the walk lowers the bound); a simulator and Frama-C are stood in for."""
    fake = _Fake()
    monkeypatch.setattr(cli_main, "MAX_VECTORS", 3000)
    monkeypatch.setattr(cli_main, "VERIFY_VECTORS", 500)
    monkeypatch.setattr(on_target, "verify_on_target", fake.on_target)  # where verify imports them from
    monkeypatch.setattr(formal, "prove_formal", fake.formal)
    monkeypatch.chdir(generated_dirs)  # relative --json paths land here
    before = sorted(p.relative_to(generated_dirs) for p in generated_dirs.rglob("*"))
    args = with_flags(["verify", where if in_dir else str(generated_dirs / where), "-q", *switches], flags)
    code, err = run(args)
    event(f"exit {code}" + (f" after {'+'.join(fake.calls) or 'the host proof'}" if code == 0 else
                            f": {err.split(':')[2].strip()}" if err.count(":") > 2 else ""))
    assert code in (0, 1, 2), (args, code, err)
    assert "Traceback" not in err, (args, err)
    lines = err.splitlines()
    if code:
        assert len(lines) == 1 and lines[0].startswith("dsmc-codegen"), (args, err)
        assert NET not in lines[0], (args, err)
        if code == 1:
            assert "toolchain not installed" in lines[0], (args, err)
    after = sorted(p.relative_to(generated_dirs) for p in generated_dirs.rglob("*"))
    json_flag = dict(flags).get("--json")
    wrote = [p for p in after if p not in before]
    assert not wrote or (code == 0 and [str(p) for p in wrote] == [json_flag]), (args, wrote)
    if code == 0 and json_flag is not None and json_flag != "/dev/null":
        assert json.loads((generated_dirs / json_flag).read_text())["target"] in TARGETS, args
