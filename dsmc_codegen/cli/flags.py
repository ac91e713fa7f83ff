"""The design flags that ``generate`` and ``simulate`` share, and the merge of a TOML file
with them (flags override the file key by key)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..design.config import design_from_mapping, load_toml, merge
from ..design.model import GAIN_PRESETS, PID_PRESETS

# how the command's help lists the simulate subcommand (its flags are built only when it runs)
SIMULATE_HELP = ("closed-loop simulation of the generated C against the PID (paper section 4.3, Table 1) and "
                 "the number-format study")


# A number on the command line is a plain ASCII decimal literal (or inf/nan, which the design
# refuses by name): Python's float() also takes "4_0e-4" (0.004) and Arabic-Indic digits, which
# a user or a script almost never means to write
_PLAIN_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)",
                           re.IGNORECASE)


def number(text: str) -> float:
    """A flag's number: a plain decimal literal, as float."""
    if not _PLAIN_NUMBER.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"not a plain decimal number: {text!r}; expected digits, one '.', an "
                                         "exponent as in 4e-3 (no '_', ASCII digits)")
    return float(text)


number.numeric = True  # takes a negative value: --k -5e6 (cli.main joins it to the flag)


class Once(argparse.Action):
    """A flag that takes one value and may be given once: --T 4e-3 --T 1e-3 is refused (the
    last one silently winning would hide a script's mistake)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given_once", set())
        if self.dest in given:
            parser.error(f"{option_string} given twice; expected each flag at most once")
        given.add(self.dest)
        setattr(namespace, self.dest, values)


def add_design_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML file with [plant], [sampling], [gains], [limits], "
                   "[scaling], [pid], [output] (dsmc-codegen --example-config prints one); flags override it")
    m = p.add_argument_group("plant model (one form; default: the paper's actuator, eq. 30: b = 126.8, "
                             "k = 5.943e6, d = 1.141e8; of b, k, d or num, den, the values not given are its "
                             "values, so --b 200 alone is that actuator with b = 200; M, B, K, D go together)")
    m.add_argument("--b", type=number, action=Once, help="damping b = B/M, 1/s")
    m.add_argument("--k", type=number, action=Once, help="stiffness k = K/M, 1/s^2")
    m.add_argument("--d", type=number, action=Once, help="input gain d = D/M, um/(V s^2)")
    for name, doc in (("M", "mass"), ("B", "damping coefficient"), ("K", "stiffness"), ("D", "piezo coefficient")):
        m.add_argument(f"--{name}", dest=f"big_{name}", type=number, action=Once, help=f"{doc} of eq. (1)")
    m.add_argument("--num", type=_float_list, action=Once, help="transfer-function numerator, comma-separated: d")
    m.add_argument("--den", type=_float_list, action=Once, help="transfer-function denominator, comma-separated: a2,a1,a0")
    s = p.add_argument_group("sampling, gains, limits, scaling")
    s.add_argument("--T", type=number, action=Once, help="sampling time, s (default 0.004)")
    s.add_argument("--gains", choices=sorted(GAIN_PRESETS), help="gain preset (default dsmc1: the paper's DSMC #1)")
    s.add_argument("--lambda-p", type=number, action=Once, help="lambda_p of the sliding function (dimensionless)")
    s.add_argument("--lambda-i", type=number, action=Once, help="lambda_i of the sliding function (dimensionless)")
    s.add_argument("--lambda-s", type=number, action=Once, help="switching gain lambda_s, um (divided by dbar it is V)")
    s.add_argument("--phi", type=number, action=Once, help="boundary layer thickness phi, um")
    s.add_argument("--delta-p", type=number, action=Once, help="bound on the perturbation estimation error |p~|, for the QSD")
    s.add_argument("--bandwidth", type=number, action=Once, metavar="HZ", help="--law zoh: the gain rule's one knob, "
                   "the slow sliding pole in Hz (default 150); the rule derives every gain from it, the model, T, "
                   "the limits and the full scale")
    s.add_argument("--zoh-gains", type=_zoh_gains, action=Once, metavar="NAME=V,...", help="--law zoh: gains given by "
                   "hand, each replacing the derived one (" + ", ".join(_ZOH_GAINS) + "), e.g. phi=30,eta=5")
    s.add_argument("--pid", choices=sorted(PID_PRESETS), help="PID baseline preset (default pid1)")
    s.add_argument("--kp", type=number, action=Once, help="PID proportional gain Kp, V/um (overrides the preset)")
    s.add_argument("--ki", type=number, action=Once, help="PID integral gain Ki, V/(um s): the term is Ki T sum(e)")
    s.add_argument("--kd", type=number, action=Once, help="PID derivative gain Kd, V/um per sample: the term is Kd (e_k - e_k-1)")
    s.add_argument("--u-min", type=number, action=Once, help="output lower limit, V (default -10)")
    s.add_argument("--u-max", type=number, action=Once, help="output upper limit, V (default 10)")
    s.add_argument("--x-fullscale", type=number, action=Once, help="position full scale, um (default 64)")
    s.add_argument("--u-fullscale", type=number, action=Once, help="voltage full scale, V (default 10)")


_ZOH_GAINS = ("lambda_v", "lambda_p", "lambda_i", "sigma", "gamma_f", "eta", "phi", "kappa")


def _zoh_gains(text: str) -> dict[str, float]:
    """``phi=30,eta=5``: the ZOH law's gains given by hand."""
    out: dict[str, float] = {}
    for item in (i for i in text.replace(" ", "").split(",") if i):
        name, eq, value = item.partition("=")
        if not eq or name not in _ZOH_GAINS:
            raise argparse.ArgumentTypeError(f"not NAME=VALUE with a ZOH-law gain: {item!r}; expected names of "
                                             f"{', '.join(_ZOH_GAINS)}, e.g. phi=30,eta=5")
        if name in out:
            raise argparse.ArgumentTypeError(f"{name} given twice in {text!r}; expected each gain once")
        out[name] = number(value)
    return out


def _float_list(text: str) -> list[float]:
    try:
        return [number(v) for v in text.replace(" ", "").split(",") if v]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}; expected e.g. "
                                         "1,126.8,5.943e6 (one value, commas between, no spaces)") from None


_float_list.numeric = True  # takes a negative first value: --den -1,2,3 (cli.main joins it to the flag)


def flags_mapping(a: argparse.Namespace) -> dict:
    plant = {k: getattr(a, k) for k in ("b", "k", "d", "num", "den") if getattr(a, k) is not None}
    plant.update({n: getattr(a, f"big_{n}") for n in "MBKD" if getattr(a, f"big_{n}") is not None})
    gains = {k: getattr(a, k) for k in ("lambda_p", "lambda_i", "lambda_s", "phi", "delta_p", "bandwidth")
             if getattr(a, k, None) is not None}
    if a.gains:
        gains["preset"] = a.gains
    out = {
        "plant": plant,
        "sampling": {"T": a.T} if a.T is not None else {},
        "gains": gains,
        "limits": {k: getattr(a, k) for k in ("u_min", "u_max") if getattr(a, k) is not None},
        "scaling": {k: getattr(a, k) for k in ("x_fullscale", "u_fullscale") if getattr(a, k) is not None},
        "pid": {**({"preset": a.pid} if a.pid else {}),
                **{k: getattr(a, k) for k in ("kp", "ki", "kd") if getattr(a, k, None) is not None}},
        "zoh": dict(getattr(a, "zoh_gains", None) or {}),
    }
    return out


def design_and_output(a: argparse.Namespace, file_data: dict | None = None):
    """The design and the [output] section from --config (or ``file_data``, the file
    already read) and the flags, which override the file key by key."""
    file_data = dict(file_data if file_data is not None else (load_toml(a.config) if a.config else {}))
    output = dict(file_data.pop("output", {}))
    flags = flags_mapping(a)
    data = merge(file_data, flags)
    design = design_from_mapping(data, Path(a.config).name if a.config else "flags")
    if "law" in data.get("gains", {}):  # the TOML's [gains] law picks the kind, as --law does
        output.setdefault("law", data["gains"]["law"])
    return design, output
