"""What a run was made with: git commit, FMU identity, package versions."""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Sequence

PACKAGES = ("numpy", "scipy", "pandas", "pyarrow", "pyzmq", "fmpy", "rumoca", "pydantic")
REPO_DIR = Path(__file__).resolve().parents[2]


def git_commit() -> dict[str, object]:
    """HEAD of the repository this package runs from, and whether the tree is dirty."""
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", "-C", str(REPO_DIR), *args], capture_output=True,
                                 text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(status) if status is not None else None}


def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    """Python's version and those of the packages ``names`` (None: not installed), as this
    process imported them (read once per process: 16 ms)."""
    return dict(_versions(tuple(names)))


@functools.cache
def _versions(names: tuple[str, ...]) -> tuple[tuple[str, str | None], ...]:
    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return tuple(versions.items())


def provenance(fmu_path: Path, guid: str) -> dict[str, object]:
    digest = hashlib.sha256(Path(fmu_path).read_bytes()).hexdigest()
    return {"git": git_commit(), "versions": package_versions(),
            "fmu": {"path": str(fmu_path), "guid": guid, "sha256": digest}}
