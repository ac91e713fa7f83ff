"""Integer I/O ([io]): the header's P_x_from_adc and P_u_to_dac, compiled with the contract's flags
and run over every code and every output word, equal the integer twins of fixed.converters; the
twins equal the exact conversion rounded to nearest and saturated; an 8-bit firmware that uses
them links no float code."""

from __future__ import annotations

import math
import subprocess
from fractions import Fraction

import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.design.model import IoConverters
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.fixed.converters import plan_converters
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.prove.build import STRICT_CFLAGS

from conftest import have, write

CASES = {  # name: (format, IoConverters): shifts both ways, multiplies, both codings, an 8-bit word
    "12-offset-shift": ("q15", IoConverters(12, 12)),
    "16-twos-identity": ("q15", IoConverters(16, 16, "twos", "twos")),
    "12-mul": ("q15", IoConverters(12, 14, adc_fullscale=80.0, dac_fullscale=12.0)),
    "10-twos-mul": ("Q2.13", IoConverters(10, 10, "twos", "offset", adc_fullscale=50.0, dac_fullscale=7.5)),
    "q7-8": ("q7", IoConverters(8, 8)),
}

DRIVER = r"""
#include <stdio.h>
#include "dsmc.h"
int main(void)
{
    long c;
    for (c = ADC_LO; c <= ADC_HI; c++) printf("%ld\n", (long)dsmc_x_from_adc((ADC_T)c));
    for (c = U_LO; c <= U_HI; c++) printf("%ld\n", (long)dsmc_u_to_dac((dsmc_u_t)c));
    return 0;
}
"""


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_code_and_every_word(tmp_path, name):
    fmt_name, io = CASES[name]
    fmt = parse_format(fmt_name)
    design = Design(io=io)
    files = generate(design, Options(fmt_name)).files
    d = write(dict(files), tmp_path / "g")
    conv = plan_converters(fmt, design.scaling.x_fullscale, design.scaling.u_fullscale, io)
    b = io.adc_bits
    # every code of the type the function takes, including those past the converter's range
    adc_lo, adc_hi, adc_t = ((0, 65535, "uint16_t") if io.adc_coding == "offset" else (-32768, 32767, "int16_t"))
    (d / "drv.c").write_text(DRIVER)
    exe = d / "drv"
    subprocess.run(["cc", *STRICT_CFLAGS, f"-DADC_LO={adc_lo}L", f"-DADC_HI={adc_hi}L", f"-DADC_T={adc_t}",
                    f"-DU_LO={fmt.min_int}L", f"-DU_HI={fmt.max_int}L", "-I", str(d), str(d / "drv.c"), "-o",
                    str(exe)], check=True)
    got = [int(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    n_adc = adc_hi - adc_lo + 1
    assert got[:n_adc] == [conv.x_from_adc(c) for c in range(adc_lo, adc_hi + 1)]
    assert got[n_adc:] == [conv.u_to_dac(u) for u in range(fmt.min_int, fmt.max_int + 1)]
    # the twins against the exact conversion: rounded to nearest (ties up), saturated
    r = conv.adc.ratio
    for code in range(0, (1 << b)) if io.adc_coding == "offset" else range(-(1 << (b - 1)), 1 << (b - 1)):
        s = code - (1 << (b - 1)) if io.adc_coding == "offset" else code
        want = min(max(math.floor(s * r + Fraction(1, 2)), fmt.min_int), fmt.max_int)
        assert conv.x_from_adc(code) == want
    exact = Fraction(io.adc_fullscale or 64.0) / 64 * Fraction(2) ** (fmt.frac_bits - b + 1)
    assert abs(r - exact) <= exact * Fraction(1, 1 << 14)  # the ratio of the full scales, to 15 bits at least


def test_an_8_bit_firmware_links_no_float(tmp_path):
    if not have("avr-gcc"):
        pytest.skip("avr-gcc not installed (CI installs it)")
    files = generate(Design(io=IoConverters(12, 12, adc_fullscale=80.0)), Options("q15")).files
    d = write(dict(files), tmp_path / "g")
    (d / "fw.c").write_text('#include "dsmc.h"\nstatic dsmc_state_t st;\nvolatile uint16_t adc, dac;\n'
                            "int main(void) { dsmc_init(&st, 0, 0); for (;;) { "
                            "dac = dsmc_u_to_dac(dsmc_step(&st, dsmc_x_from_adc(adc), 1000)); } }\n")
    subprocess.run(["avr-gcc", "-mmcu=atmega328p", "-Os", *STRICT_CFLAGS, "-I", str(d), str(d / "fw.c"),
                    str(d / "dsmc.c"), "-o", str(d / "fw.elf")], check=True)
    syms = subprocess.run(["avr-nm", str(d / "fw.elf")], capture_output=True, text=True, check=True).stdout
    assert "dsmc_step" in syms and not any(f in syms for f in ("__addsf3", "__mulsf3", "__fixsfsi", "__floatsisf"))


def test_the_config_line_keeps_io(tmp_path):
    from dsmc_codegen.prove.verify import verify
    files = generate(Design(io=IoConverters(12, 12, "offset", "twos")), Options("q15")).files
    assert '"io":{"adc_bits":12,"adc_coding":"offset","dac_bits":12,"dac_coding":"twos"}' in files["dsmc.h"]
    assert verify(write(dict(files), tmp_path / "g"), n=2000).n_steps == 2000  # rendered again the same


@pytest.mark.parametrize("io, fmt, msg", [
    (IoConverters(12, 12), "f32", "io: integer converter I/O is for the fixed-point formats"),
    (IoConverters(18, 12), "q15", "io: integer I/O is built for converters and words of up to 16 bits"),
])
def test_refusals(io, fmt, msg):
    with pytest.raises(DsmcError, match=msg):
        generate(Design(io=io), Options(fmt))
    with pytest.raises(DsmcError, match="io.adc_bits: the converter's width"):
        IoConverters(1, 12)
    with pytest.raises(DsmcError, match="io.dac_coding: unknown coding"):
        IoConverters(12, 12, dac_coding="gray")


def test_the_report_says_which_full_scales_make_a_shift():
    import json
    files = generate(Design(io=IoConverters(12, 12, adc_fullscale=80.0)), Options("q15")).files
    io = json.loads(files["dsmc_report.json"])["io"]
    assert io[0].startswith("io: ADC conversion a multiply") and "adc_fullscale = 64 um times a power of two" in io[0]
    assert io[1] == "io: DAC conversion a rounded right shift by 4"
    assert "## Integer I/O" in files["dsmc_report.md"]
    assert "io" not in json.loads(generate(Design(), Options("q15")).files["dsmc_report.json"])  # no [io]: unchanged


@pytest.mark.parametrize("name", sorted(CASES))
def test_static_asserts_and_cxx98(tmp_path, name):
    """The conversions' range proof is in the header as static assertions the compiler checks
    (a nudged bound fails to compile), and the header stays C++98 and 16-bit-int clean."""
    fmt_name, io = CASES[name]
    files = dict(generate(Design(io=io), Options(fmt_name)).files)
    header = files["dsmc.h"]
    assert "DSMC_STATIC_ASSERT(" in header and ("_offset_sum_fits" in header or "_shift_fits" in header)
    d = write(files, tmp_path / "g")
    (d / "use.c").write_text('#include "dsmc.h"\nint use(void);\nint use(void) { return dsmc_x_from_adc(0); }\n')
    subprocess.run(["cc", *STRICT_CFLAGS, "-fsyntax-only", "-I", str(d), str(d / "use.c")], check=True)
    subprocess.run(["g++", "-std=c++98", "-pedantic", "-Wall", "-Wextra", "-Werror", "-x", "c++", "-fsyntax-only",
                    "-I", str(d), str(d / "use.c")], check=True)
    if have("avr-gcc"):  # 16-bit int, 32-bit long
        subprocess.run(["avr-gcc", "-mmcu=atmega328p", *STRICT_CFLAGS, "-fsyntax-only", "-I", str(d), str(d / "use.c")],
                       check=True)
        subprocess.run(["avr-g++", "-mmcu=atmega328p", "-std=c++98", "-pedantic", "-Wall", "-Wextra", "-Werror", "-x",
                        "c++", "-fsyntax-only", "-I", str(d), str(d / "use.c")], check=True)
    broken = header.replace("<= 4294967295UL", "<= 4UL", 1) if "4294967295UL" in header else \
        header.replace("<= 1073741824L", "<= 1L", 1)
    (d / "dsmc.h").write_text(broken)
    r = subprocess.run(["cc", *STRICT_CFLAGS, "-fsyntax-only", "-I", str(d), str(d / "use.c")], capture_output=True,
                       text=True)
    assert r.returncode != 0 and "dsmc_static_assert" in r.stderr
