"""Locating the package data: the Jinja2 templates, the C runtime and the CMake package.

In a wheel, ``templates/``, ``c_runtime/``, ``docs/`` and ``examples/plant.toml`` are installed as
the data packages ``dsmc_codegen.templates``, ``.c_runtime``, ``.docs`` and ``.examples`` (see
pyproject.toml). From a
source checkout (tests run with the repository on sys.path) they are the top-level
folders beside the package.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

_SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the checkout: dsmc_codegen/render/ -> ../../


def _folder(name: str):
    try:
        folder = importlib.resources.files(f"dsmc_codegen.{name}")
        if folder.is_dir():
            return folder
    except ModuleNotFoundError:
        pass
    return _SOURCE_ROOT / name


def read_template(filename: str) -> str:
    return (_folder("templates") / filename).read_text(encoding="utf-8")


def read_runtime(filename: str) -> str:
    return (_folder("c_runtime") / filename).read_text(encoding="utf-8")


# The notes of docs/ that the generated files cite and the wheel carries; the rest of docs/ is the
# documentation site's (mkdocs.yml), which is not package data.
NOTES = ("architecture", "law")


def docs() -> dict[str, str]:
    """``{name: text}`` of the notes the generated files cite (``docs/NAME.md`` for NAME in
    :data:`NOTES`; ``dsmc-codegen --doc NAME``)."""
    folder = _folder("docs")
    return {name: (folder / f"{name}.md").read_text(encoding="utf-8") for name in NOTES}


def example_config() -> str:
    """The annotated default configuration (``examples/plant.toml``; ``dsmc-codegen --example-config``)."""
    return (_folder("examples") / "plant.toml").read_text(encoding="utf-8")


def cmake_dir() -> Path:
    """The folder of the CMake package (``DsmcCodegenConfig.cmake``), inside the package in a
    wheel and in a checkout alike."""
    return Path(__file__).resolve().parents[1] / "cmake"
