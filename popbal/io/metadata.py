"""Run metadata: the configuration and the versions of popbal and its dependencies."""

from __future__ import annotations

import platform
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from typing import Any

#: Distributions whose versions are recorded with every output.
DEPENDENCIES = ("popbal", "numpy", "scipy", "numba", "py-pde", "meshio", "pyvista", "matplotlib")


def package_versions() -> dict[str, str]:
    """Installed versions of popbal and its dependencies (``"not installed"`` if absent)."""
    versions = {}
    for name in DEPENDENCIES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "not installed"
    versions["python"] = platform.python_version()
    return versions


def run_metadata(configuration: dict[str, Any], field_metadata: dict[str, Any]) -> dict[str, Any]:
    """Everything needed to reproduce an output: configuration, field provenance, versions, time."""
    return {
        "configuration": configuration,
        "field": field_metadata,
        "versions": package_versions(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
