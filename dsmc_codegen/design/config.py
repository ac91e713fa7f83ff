"""Reading a design from a TOML file and/or flags; writing it back as a mapping.

The file has the sections ``[plant]``, ``[sampling]``, ``[gains]``, ``[limits]``,
``[scaling]``, ``[pid]``, ``[zoh]`` (the ZOH law's gains given by hand) and ``[output]`` (see ``examples/plant.toml``), and for the
simulator ``[hysteresis]`` (Bouc-Wen) and ``[creep]``, which generation ignores. Flags
override the file key by key. The same mapping, serialised as JSON, is embedded in
every generated header, so ``dsmc-codegen verify DIR`` can rebuild the reference
from the files alone.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError
from ..inputs import read_text_file
from .model import (DEFAULT_BANDWIDTH_HZ, GAIN_PRESETS, PID_PRESETS, Design, Gains, Limits, PidGains, Plant,
                    Scaling, ZohGainOverrides, IoConverters, DEFAULT_DESIGN)

SCHEMA: dict[str, tuple[str, ...]] = {
    "plant": ("b", "k", "d", "M", "B", "K", "D", "num", "den"),
    "sampling": ("T",),
    "gains": ("preset", "lambda_p", "lambda_i", "lambda_s", "phi", "delta_p", "law", "bandwidth"),
    "limits": ("u_min", "u_max"),
    "scaling": ("x_fullscale", "u_fullscale"),
    "pid": ("preset", "kp", "ki", "kd"),
    "zoh": ("lambda_v", "lambda_p", "lambda_i", "sigma", "gamma_f", "eta", "phi", "kappa"),
    "io": ("adc_bits", "dac_bits", "adc_coding", "dac_coding", "adc_fullscale", "dac_fullscale"),
    "output": ("format", "prefix", "out", "acc", "rounding", "grouping", "target", "controller", "backend", "law"),
    # for `dsmc-codegen simulate` only (the plant simulator, not the controller)
    "hysteresis": ("alpha", "beta", "gamma", "normalise_gain"),
    "creep": ("fraction", "tau"),
}
_NOT_PRESET = ("law", "bandwidth", "delta_p")  # [gains] keys that a gain preset does not set
_PLANT_FORMS = (("b", "k", "d"), ("M", "B", "K", "D"), ("num", "den"))
# The value types of the design's and the options' keys: a number is a TOML integer or float
# (a boolean is not a number, nor is a string that spells one); the lists are of numbers.
_TEXT_KEYS = {"gains": ("preset", "law"), "pid": ("preset",), "io": ("adc_coding", "dac_coding"),
              "output": ("format", "prefix", "out", "rounding", "grouping", "target", "controller", "backend", "law")}
_LIST_KEYS = {"plant": ("num", "den")}
_INT_KEYS = {"output": ("acc",), "io": ("adc_bits", "dac_bits")}
_BOOL_KEYS = {"hysteresis": ("normalise_gain",)}
# The simulator's sections: typed here, their ranges checked by the plant elements
# (sim.plants.BoucWen, Creep), which take floats: an integer beyond binary64 is refused here.
_SIM_SECTIONS = ("hysteresis", "creep")


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, Mapping):
        return "a table"
    return f"a {type(value).__name__}"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _fits_float(value: int | float) -> bool:
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _shown(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (bool, str, int, float, list)) else repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


def check_types(data: Mapping[str, Any], source: str) -> None:
    """Every key of a known section has its type: numbers are int or float, never bool or
    text; text is a non-empty string; the acc width is an integer."""
    for section, body in data.items():
        for key, value in body.items():
            where = f"{source}: [{section}] {key}"
            if key in _TEXT_KEYS.get(section, ()):
                if not isinstance(value, str):
                    raise ConfigError(f"{where}: not a string but {_type_name(value)}; got {_shown(value)}; "
                                      "expected a quoted TOML string")
                if not value.strip():
                    raise ConfigError(f"{where}: empty; got {_shown(value)}; expected a value, or no {key} key "
                                      "for the default")
            elif key in _LIST_KEYS.get(section, ()):
                if not isinstance(value, (list, tuple)):
                    raise ConfigError(f"{where}: not an array but {_type_name(value)}; got {_shown(value)}; "
                                      "expected an array of numbers, e.g. [1, 126.8, 5.943e6]")
                for i, item in enumerate(value):
                    if not _is_number(item):
                        raise ConfigError(f"{where}[{i}]: not a number but {_type_name(item)}; got "
                                          f"{_shown(item)}; expected an integer or a float")
            elif key in _INT_KEYS.get(section, ()):
                if not isinstance(value, int) or isinstance(value, bool):
                    raise ConfigError(f"{where}: not an integer but {_type_name(value)}; got {_shown(value)}; "
                                      + ("expected 32 or 64" if section == "output" else "expected an integer"))
            elif key in _BOOL_KEYS.get(section, ()):
                if not isinstance(value, bool):
                    raise ConfigError(f"{where}: not a boolean but {_type_name(value)}; got {_shown(value)}; "
                                      "expected true or false")
            elif not _is_number(value):
                raise ConfigError(f"{where}: not a number but {_type_name(value)}; got {_shown(value)}; "
                                  "expected an integer or a float (unquoted)")
            elif section in _SIM_SECTIONS and not _fits_float(value):
                raise ConfigError(f"{where}: too large for a float; got {_shown(value)}; expected a number "
                                  "below 1.8e308 in magnitude")


def _did_you_mean(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1)
    return f" hint: did you mean '{close[0]}'?" if close else ""


def check_schema(data: Mapping[str, Any], source: str) -> None:
    for section, body in data.items():
        if section not in SCHEMA:
            raise ConfigError(f"{source}: unknown section [{section}]; expected one of "
                              f"{', '.join('[' + s + ']' for s in SCHEMA)}.{_did_you_mean(section, SCHEMA)}")
        if not isinstance(body, Mapping):
            raise ConfigError(f"{source}: [{section}] must be a table; got {body!r}")
        for key in body:
            if key not in SCHEMA[section]:
                raise ConfigError(f"{source}: unknown key '{key}' in [{section}]; expected one of "
                                  f"{', '.join(SCHEMA[section])}.{_did_you_mean(key, SCHEMA[section])}")
    check_types(data, source)


MAX_CONFIG_BYTES = 1024 * 1024  # a config is a few hundred bytes


def load_toml(path: str | Path) -> dict[str, dict[str, Any]]:
    p = Path(path)
    text = read_text_file(p, "--config", "a UTF-8 TOML file", MAX_CONFIG_BYTES, ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--config: {p.name} is not valid TOML; got {exc}; expected TOML as in "
                          "dsmc-codegen --example-config") from None
    except RecursionError:  # arrays or tables nested thousands deep
        raise ConfigError(f"--config: {p.name} nests arrays or tables too deep to parse; expected the flat "
                          "sections of a dsmc-codegen config ([plant], [gains], ...)") from None
    check_schema(data, p.name)
    return data


def merge(base: Mapping[str, Mapping[str, Any]], override: Mapping[str, Mapping[str, Any]]) -> dict:
    """Key-by-key override; giving any plant form in ``override`` replaces the plant of ``base``."""
    out = {s: dict(v) for s, v in base.items()}
    for section, body in override.items():
        if not body:
            continue
        if section == "plant":
            out["plant"] = dict(body) if _plant_form(body) else {**out.get("plant", {}), **body}
        elif section in ("gains", "pid") and "preset" in body:  # a preset replaces the gains, not the law
            kept = {k: v for k, v in out.get(section, {}).items() if k in _NOT_PRESET}
            out[section] = {**kept, **body}
        else:
            out.setdefault(section, {}).update(body)
    return out


def _plant_form(body: Mapping[str, Any]):
    for form in _PLANT_FORMS:
        if all(key in body for key in form):
            return form
    return None


def _default_form(form: tuple[str, ...]) -> dict[str, Any]:
    """The default model (the paper's actuator, eq. 30) in ``form``, where it has one: b, k, d
    (eq. 2) and num, den of d / (s^2 + b s + k). M, B, K, D has none (the paper gives no mass)."""
    p = DEFAULT_DESIGN.plant
    if form == ("b", "k", "d"):
        return {"b": p.b, "k": p.k, "d": p.d}
    if form == ("num", "den"):
        return {"num": [p.d], "den": [1.0, p.b, p.k]}
    return {}


def _plant(body: Mapping[str, Any]) -> Plant:
    """The plant from one model form; the keys of that form not given are the default
    model's (``--b 200`` alone: the paper's actuator with b = 200), except for M, B, K, D,
    which must be given in full."""
    if not body:
        return DEFAULT_DESIGN.plant
    given = sorted(body)
    forms = [form for form in _PLANT_FORMS if any(key in body for key in form)]
    if len(forms) > 1:
        raise ConfigError(f"plant: more than one model form given; got keys {given}; expected the keys of one of "
                          "b, k, d | M, B, K, D | num, den")
    form = forms[0]
    missing = [key for key in form if key not in body]
    if missing:
        default = _default_form(form)
        if not default:
            raise ConfigError(f"plant: incomplete model {', '.join(form)} (eq. 1); got {', '.join(given)}; missing "
                              f"{', '.join(missing)}; expected all four (or b, k, d, whose missing keys default to "
                              "the paper's actuator)")
        body = {**default, **body}
    if form == ("b", "k", "d"):
        return Plant(body["b"], body["k"], body["d"])
    if form == ("M", "B", "K", "D"):
        return Plant.from_mbkd(body["M"], body["B"], body["K"], body["D"])
    return Plant.from_tf(body["num"], body["den"])


def _preset(section: str, body: Mapping[str, Any], presets: Mapping[str, Any], default: str):
    """A gain set: the preset named in the section (or ``default``), its fields overridden
    by the section's keys."""
    preset = body.get("preset", default)
    if preset not in presets:
        raise ConfigError(f"{section}.preset: unknown preset; got {preset!r}; expected one of "
                          f"{', '.join(presets)}.{_did_you_mean(str(preset), presets)}")
    base = presets[preset]
    return replace(base, **{k: v for k, v in body.items() if k in base.__dataclass_fields__})


def _gains(body: Mapping[str, Any]) -> Gains:
    return _preset("gains", body, GAIN_PRESETS, "dsmc1")


def _pid(body: Mapping[str, Any]) -> PidGains:
    return _preset("pid", body, PID_PRESETS, "pid1")


def _io(body: Mapping[str, Any] | None) -> IoConverters | None:
    if not body:
        return None
    for key in ("adc_bits", "dac_bits"):
        if key not in body:
            raise ConfigError(f"io.{key}: missing; got [io] with {', '.join(sorted(body))}; expected adc_bits and "
                              "dac_bits (the converters' widths) with any other [io] key")
    return IoConverters(**body)


def design_from_mapping(data: Mapping[str, Mapping[str, Any]], source: str = "config") -> Design:
    check_schema(data, source)
    d = DEFAULT_DESIGN
    sampling, limits, scaling = data.get("sampling", {}), data.get("limits", {}), data.get("scaling", {})
    return Design(
        plant=_plant(data.get("plant", {})),
        T=sampling.get("T", d.T),
        gains=_gains(data.get("gains", {})),
        limits=Limits(limits.get("u_min", d.limits.u_min), limits.get("u_max", d.limits.u_max)),
        scaling=Scaling(scaling.get("x_fullscale", d.scaling.x_fullscale),
                        scaling.get("u_fullscale", d.scaling.u_fullscale)),
        delta_p=data.get("gains", {}).get("delta_p"),
        pid=_pid(data.get("pid", {})),
        bandwidth=data.get("gains", {}).get("bandwidth", d.bandwidth),
        zoh=ZohGainOverrides(**data.get("zoh", {})),
        io=_io(data.get("io")),
    )


def design_to_mapping(design: Design) -> dict[str, dict[str, Any]]:
    """The inverse of :func:`design_from_mapping` (plant in its b, k, d form)."""
    g, p = design.gains, design.pid
    gains: dict[str, Any] = {"lambda_p": g.lambda_p, "lambda_i": g.lambda_i, "lambda_s": g.lambda_s, "phi": g.phi}
    if design.delta_p is not None:
        gains["delta_p"] = design.delta_p
    if design.bandwidth != DEFAULT_BANDWIDTH_HZ:  # only the ZOH law reads it; the paper's files stay as they were
        gains["bandwidth"] = design.bandwidth
    zoh = {"zoh": design.zoh.given()} if design.zoh.given() else {}  # likewise
    if design.io is not None:
        zoh["io"] = {k: v for k, v in vars(design.io).items() if v is not None}
    return {
        "plant": {"b": design.plant.b, "k": design.plant.k, "d": design.plant.d},
        "sampling": {"T": design.T},
        "gains": gains,
        "limits": {"u_min": design.limits.u_min, "u_max": design.limits.u_max},
        "scaling": {"x_fullscale": design.scaling.x_fullscale, "u_fullscale": design.scaling.u_fullscale},
        "pid": {"kp": p.kp, "ki": p.ki, "kd": p.kd},
        **zoh,
    }


def design_to_json(design: Design, output: Mapping[str, Any] | None = None) -> str:
    data = design_to_mapping(design)
    if output:
        data["output"] = dict(output)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))
