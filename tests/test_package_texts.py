"""What the installed package shows of itself: --example-config (a configuration --config reads),
--doc NAME (the notes the generated files cite), and the licence every generated file states."""

from __future__ import annotations


from dsmc_codegen.api import Options, generate
from dsmc_codegen.design.model import Design

from conftest import REPO, run_cli


_cli = run_cli  # the command in this process (conftest)


def test_example_config_is_the_default_design(tmp_path):
    r = _cli("--example-config")
    assert r.returncode == 0 and "[plant]" in r.stdout
    (tmp_path / "plant.toml").write_text(r.stdout)
    a = _cli("--config", "plant.toml", "--out", "a", "--no-verify", "-q", cwd=tmp_path)
    b = _cli("--out", "b", "--no-verify", "-q", cwd=tmp_path)
    assert a.returncode == 0 and b.returncode == 0, a.stderr
    assert (tmp_path / "a" / "dsmc.c").read_text() == (tmp_path / "b" / "dsmc.c").read_text()


def test_the_cited_notes_are_shown():
    header = generate(Design(), Options("q15")).files["dsmc.h"]
    assert "section 3 of dsmc-codegen --doc law" in header
    r = _cli("--doc", "law")
    assert r.returncode == 0 and "## 3" in r.stdout
    r = _cli("--doc", "nope")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "expected one of architecture, law" in r.stderr


def test_every_file_states_its_licence():
    assert "MIT License" in (REPO / "LICENSE").read_text()
    for options in (Options("q15"), Options("f32"), Options("q15", controller="pid"), Options("q15", law="zoh"),
                    Options("q15", backend="verilog")):
        for name, text in generate(Design(), options).files.items():
            if name.endswith((".c", ".h", ".v")):
                assert "SPDX-License-Identifier: MIT" in text.split("\n", 3)[1] + text[:2000], (options, name)


def test_no_file_cites_what_the_wheel_lacks():
    """The generated files name no repository path (bench/, docs/, examples/, tests/): what they
    cite is a command of the installed tool (--doc law, --example-config, verify --target)."""
    import re
    from dsmc_codegen.design.model import IoConverters
    for design, options in ((Design(), Options("q15")), (Design(), Options("q15", target="avr")),
                            (Design(), Options("q15", acc_bits=64)), (Design(), Options("f32", target="cortex-m0")),
                            (Design(T=1e-4), Options("q15", law="zoh", target="cortex-m4")),
                            (Design(io=IoConverters(12, 12)), Options("q15")),
                            (Design(), Options("q15", controller="pid", target="avr")),
                            (Design(), Options("q15", backend="verilog"))):
        for name, text in generate(design, options).files.items():
            cited = re.findall(r"\b(?:bench|docs|examples|tests)/[\w./-]+", text)
            assert not cited, (options, name, cited)
