"""The package's architecture, checked: the folder tree is the pipeline and imports only
run down it (docs/architecture.md). Read from the source with ``ast``, so a new module is
covered the day it is added."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "dsmc_codegen"

# The floor of each stage; a module may import from its own floor or below, never above.
FLOORS = {
    "version": 0, "errors": 0, "contract": 0, "inputs": 0,
    "design": 1, "fixed": 2, "render": 3, "controllers": 4, "prove": 5, "sim": 6,
    "cli": 7, "api": 7, "verify": 7,
    "dsmc_codegen": 8,  # the package's front door: re-exports the API
}
# Inside controllers/: the plug-ins see only the interface; the registry sees the plug-ins.
CONTROLLER_LAYERS = {"base": 0, "dsmc": 1, "pid": 1, "zoh": 1, "registry": 2, "options": 3, "generate": 4}


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = p.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, int, bool]]:
    """(imported dsmc_codegen module, line, whether inside a function) of one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    in_function = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                   for n in ast.walk(f)}
    found = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        for t in targets:
            if t.split(".")[0] == "dsmc_codegen" and t != name:
                found.append((t, node.lineno, id(node) in in_function))
    return found


def _stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _floor(module: str) -> int:
    return FLOORS[_stage(module)]


def test_every_module_belongs_to_a_stage():
    assert {_stage(m) for m in MODULES} <= FLOORS.keys()
    stages = {_stage(m) for m in MODULES if (PKG / _stage(m)).is_dir()}
    assert len(stages) >= 4, stages


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_only_run_down_the_pipeline(name):
    for target, line, _ in _imports(name, MODULES[name]):
        assert _floor(target) <= _floor(name), f"{name}:{line} imports {target}, a higher floor"
        if _stage(name) == _stage(target) == "controllers":
            src, dst = name.split(".")[2], target.split(".")[2] if target.count(".") >= 2 else "base"
            if src in ("dsmc", "pid") and dst in ("dsmc", "pid"):
                assert src == dst, f"{name}:{line}: a plug-in imports another plug-in ({target})"
            else:
                assert CONTROLLER_LAYERS[dst] <= CONTROLLER_LAYERS[src], f"{name}:{line} imports {target} (up)"


# The one place imports wait for their use: the command imports the proofs and the simulator
# only some subcommands run when one runs them (a command's start is mostly its imports, 0.45 s,
# these 0.1 s of it, and most commands are a generate or a host verify). Still counted above:
# they run down the pipeline like any other.
DEFERRED = {"dsmc_codegen.cli.main": {"dsmc_codegen.prove.formal", "dsmc_codegen.prove.on_target",
                                      "dsmc_codegen.prove.pil.runner", "dsmc_codegen.sim.study",
                                      "dsmc_codegen.cli.simulate"}}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_import_hidden_in_a_function(name):
    hidden = [(t, line) for t, line, inside in _imports(name, MODULES[name]) if inside
              and t not in DEFERRED.get(name, ())]
    assert not hidden, f"{name}: imports inside functions {hidden}"


def test_no_import_circle():
    graph = {n: {t for t, _, _ in _imports(n, p) if t in MODULES} for n, p in MODULES.items()}
    seen: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(n, stack):
        seen[n] = 1
        for m in sorted(graph[n]):
            assert seen.get(m) != 1, "import circle: " + " -> ".join(stack[stack.index(m):] + [m])
            if m not in seen:
                visit(m, stack + [m])
        seen[n] = 2

    for n in sorted(graph):
        if n not in seen:
            visit(n, [n])


def _kind_literals(path: Path) -> list[int]:
    """Lines that compare something with a controller kind's name."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for c in [node.left, *node.comparators]:
                if isinstance(c, ast.Constant) and c.value in ("pid", "dsmc"):
                    lines.append(node.lineno)
    return lines


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not n.startswith(("dsmc_codegen.controllers.dsmc",
                                                                                "dsmc_codegen.controllers.pid"))))
def test_no_controller_kind_branch_outside_the_plug_ins(name):
    assert not _kind_literals(MODULES[name]), f"{name} branches on a controller's name"


def test_the_checks_catch_what_they_forbid(tmp_path):
    """Not vacuous: an upward import, a hidden import and a kind branch are each found."""
    bad = tmp_path / "bad.py"
    bad.write_text("from ..prove.verify import verify\n\ndef f(k):\n    from ..sim import study\n"
                   "    return k == 'pid'\n")
    found = _imports("dsmc_codegen.design.bad", bad)
    assert [(t, inside) for t, _, inside in found] == [("dsmc_codegen.prove.verify", False),
                                                      ("dsmc_codegen.sim.study", True)]
    assert _floor(found[0][0]) > _floor("dsmc_codegen.design.bad")
    assert _kind_literals(bad) == [5]


def test_every_subpackage_is_in_the_wheel():
    """pyproject.toml lists its packages by hand: a new subpackage left out would be missing from
    an installed wheel while every test from the checkout passes."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(root).parts) for p in (root / "dsmc_codegen").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
