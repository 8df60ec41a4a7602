"""Locate the package's share files: through the ament index when installed, the source tree if not.

Order of search for ``share_path("urdf/kuka_lwr4plus.urdf")``:

1. the ament index (``ament_index_python.get_package_share_directory``), i.e. a colcon install
   with ``install/setup.bash`` sourced, or a Jazzy install;
2. the source tree this module was imported from (``<repo>/urdf/...``): a checkout, an editable
   pip install, the tests;
3. ``<sys.prefix>/share/smooth_constraint_control`` (a plain, non-editable ``pip install .``, whose
   data_files land there without registering the prefix in ``AMENT_PREFIX_PATH``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from smooth_constraint_control import PACKAGE_NAME

SOURCE_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_URDF = "urdf/kuka_lwr4plus.urdf"


def _ament_share() -> Path | None:
    try:
        # lazy: optional, ament_index_python is a ROS package and the core runs without it
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PACKAGE_NAME))
    except (PackageNotFoundError, ValueError, LookupError, OSError):  # OSError: no AMENT_PREFIX_PATH
        return None


def share_candidates() -> list[Path]:
    """The share directories searched, in order (see module docstring)."""
    found = [p for p in (_ament_share(),) if p is not None]
    found.append(SOURCE_ROOT)
    found.append(Path(sys.prefix) / "share" / PACKAGE_NAME)
    return found


def share_path(relative: str) -> Path:
    """Absolute path of a share file such as ``urdf/kuka_lwr4plus.urdf`` or ``config/x.yaml``.

    Raises FileNotFoundError naming every place that was searched.
    """
    rel = Path(relative)
    if rel.is_absolute():
        if rel.exists():
            return rel
        raise FileNotFoundError(f"{rel}: no such file")
    tried = []
    for base in share_candidates():
        candidate = base / rel
        if candidate.exists():
            return candidate
        tried.append(str(candidate))
    raise FileNotFoundError(f"{relative}: not found in any of: {', '.join(tried)}")


def default_urdf() -> Path:
    """The package's LWR 4+ URDF."""
    return share_path(DEFAULT_URDF)


def config_path(name: str) -> Path:
    """A file of ``config/`` by name (``controller.yaml``) or an explicit path."""
    p = Path(name)
    if p.is_absolute() or p.exists():
        return p.resolve() if p.exists() else p
    return share_path(str(Path("config") / name))
