"""The version of dsmc-codegen (the bottom floor: every stage may read it)."""

__version__ = "0.1.0"
