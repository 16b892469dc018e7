"""The pinned toolchain: rumoca (Modelica to C) and gcc (C to shared object).

Only rumoca 0.9.x wheels emit FMI, and the post-processing of this package is
written against 0.9.13's output (``fmus/rumoca_0_9_13``), so any other version is refused.
"""

from __future__ import annotations

import shutil
import subprocess
from importlib import metadata

from .build_error import BuildError
from .rumoca_0_9_13 import VERSION as RUMOCA_VERSION


def rumoca_version() -> str:
    """The installed rumoca version; BuildError unless it is the pinned one."""
    try:
        installed = metadata.version("rumoca")
    except metadata.PackageNotFoundError:
        raise BuildError(
            f"rumoca is not installed: pip install rumoca=={RUMOCA_VERSION}"
        ) from None
    if installed != RUMOCA_VERSION:
        raise BuildError(
            f"rumoca {installed} is installed, the build is pinned to "
            f"{RUMOCA_VERSION}: pip install rumoca=={RUMOCA_VERSION}"
        )
    return installed


def gcc_path() -> str:
    """Path of the C compiler (``$CC`` is not honoured: the build is pinned to gcc)."""
    path = shutil.which("gcc")
    if path is None:
        raise BuildError("gcc was not found on PATH: install it (apt-get install gcc)")
    return path


def gcc_version() -> str:
    """First line of ``gcc --version`` (part of the build's staleness key)."""
    out = subprocess.run([gcc_path(), "--version"], capture_output=True, text=True, check=True)
    return out.stdout.splitlines()[0].strip()


def optimisation_flags(cpuinfo: str = "/proc/cpuinfo") -> tuple[str, ...]:
    """gcc's optimisation flags for an FMU (part of the build key).

    ``-O2`` with ``-ffp-contract=off``: gcc never fuses ``a * b + c`` into one
    FMA, whose single rounding would change results with the instruction set.
    ``-mavx`` where this machine's CPU has AVX: the same IEEE operations in the
    VEX encoding, bit-identical results, and a RoverPlant step about 20 % shorter
    (``benchmarks/bench_plant_passes.py``, docs/modelica-toolchain.md). Such an
    FMU runs on CPUs with AVX only (x86-64 since 2011), like the machine that built it.
    """
    try:
        with open(cpuinfo) as f:
            features = next((line.split(":", 1)[1].split() for line in f
                             if line.startswith("flags")), [])
    except OSError:
        features = []
    return ("-O2", "-ffp-contract=off") + (("-mavx",) if "avx" in features else ())
