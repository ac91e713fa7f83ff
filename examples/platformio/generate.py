# PlatformIO pre-build script: generate the controller's C into lib/dsmc/ (a library folder),
# only rewriting files whose text changed, so that PlatformIO rebuilds nothing after a no-op.
import shutil
import subprocess
import sys
from pathlib import Path

try:
    Import("env")  # noqa: F821 -- PlatformIO's SCons environment, when run by PlatformIO
    root = Path(env["PROJECT_DIR"])  # noqa: F821
except NameError:  # run by hand: python generate.py
    root = Path(__file__).resolve().parent

out = root / "lib" / "dsmc"
out.mkdir(parents=True, exist_ok=True)
# dsmc-codegen on PATH (PlatformIO runs this with its own Python), else this Python's copy
tool = [shutil.which("dsmc-codegen")] if shutil.which("dsmc-codegen") else [sys.executable, "-m", "dsmc_codegen.cli"]
subprocess.run([*tool, "--config", str(root / "controller.toml"), "--out", str(out), "-q"], check=True)
