"""Build the compiled core (native/) into services/native/, against this Python's `pin` wheel.

Run by `make install` (after pip has installed the wheels); CMake rebuilds only what changed.
`build()` builds any CMake project that includes native/extension.cmake the same way
(bench/kinematics.py's reference evaluation, bench/reference/).

    python native/build.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import cmeel  # the prefix where the pin, coal, eigenpy and cmeel-eigen wheels keep their C++ side

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BUILD = ROOT / "build" / "native"
DEST = ROOT / "services" / "native"


def tool(name: str) -> str:
    """CMake and Ninja from this environment's wheels (pyproject's `native` extra)."""
    local = Path(sys.executable).parent / name
    found = str(local) if local.exists() else shutil.which(name)
    if found is None:
        sys.exit(f"native/build.py: {name} not found (pip install -e '.[native]')")
    return found


def build(source: Path, build_dir: Path, dest: Path, quiet: bool = False) -> None:
    """Configure (the first time), build and install the CMake project `source` into `dest`,
    against the pin wheel's prefix, with the compiler flags of native/extension.cmake."""
    if shutil.which("c++") is None and shutil.which("g++") is None:
        sys.exit("native/build.py: no C++ compiler (Debian: apt-get install g++)")
    prefix = Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix"
    if not prefix.is_dir():
        prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    cmake = tool("cmake")
    out = subprocess.DEVNULL if quiet else None
    subprocess.run([
        cmake, "-S", str(source), "-B", str(build_dir), "-G", "Ninja",
        f"-DCMAKE_MAKE_PROGRAM={tool('ninja')}",
        f"-DCMAKE_PREFIX_PATH={prefix}",
        f"-DPython3_EXECUTABLE={sys.executable}",
        f"-DCMAKE_INSTALL_PREFIX={dest}",
        "-DCMAKE_BUILD_TYPE=Release", "-Wno-author", "-Wno-deprecated",
    ], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([cmake, "--build", str(build_dir)], check=True, stdout=out)
    subprocess.run([cmake, "--install", str(build_dir)], check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    build(HERE, BUILD, DEST)


if __name__ == "__main__":
    main()
