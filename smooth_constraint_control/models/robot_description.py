"""Where a robot comes from: the description a scenario or a node names → the URDF file, its meshes
found on disk, and the URDF text Pinocchio and MuJoCo are given.

A description is one of

- ``""``: the package's KUKA LWR 4+ (``urdf/kuka_lwr4plus.urdf``);
- a path to a URDF file (``~`` expanded; a relative one from the scenario file's folder, else the
  working directory) or a ``file://`` URI;
- ``package://<package>/<path>``: the file in that ament package's share folder (the ament index
  of a sourced workspace), else under each of the mesh paths;
- ``example-robot-data:<name>``: the stock URDF of that robot of the example-robot-data install
  (``example-robot-data:panda``, ``example-robot-data:ur5``; fixed-base robots only).

A URDF's meshes (``package://``, ``file://`` or relative file names) are looked up in order under
the ``mesh_paths`` given (each a folder holding package folders, as ``ROS_PACKAGE_PATH``'s), every
folder above the URDF (the install a URDF came with: example-robot-data's ``share/``), the share
folders of ``AMENT_PREFIX_PATH`` and the folders of ``ROS_PACKAGE_PATH``. :func:`prepared_urdf`
gives the URDF text both models are built from: every mesh as an absolute path (a mesh not found
is a :class:`ModelError` naming it and the folders searched), each ``continuous`` joint as a
``revolute`` one with limits ±:data:`CONTINUOUS_RANGE` (q is an angle in the whole package), and
for MuJoCo (``for_mujoco``) also each locked joint welded (``fixed``, its locked position folded
into the joint's origin: the lock Pinocchio's reduced model makes), the visual geometry dropped
(the simulation needs only the collision geometry), the collision meshes MuJoCo cannot read left
out, listed in ``left_out`` (it reads STL, OBJ and MSH, not Collada) and the compiler told to keep
the absolute mesh paths.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence
from urllib.parse import unquote, urlparse

import numpy as np
import pinocchio as pin

from smooth_constraint_control.contract.errors import ModelError
from smooth_constraint_control.contract.paths import default_urdf

ERD = "example-robot-data:"
#: the position range [rad] given to a continuous joint (a URDF continuous joint has none)
CONTINUOUS_RANGE = 4.0 * np.pi
#: mesh formats MuJoCo's compiler reads
MUJOCO_MESHES = (".stl", ".obj", ".msh")


def _erd_urdf(name: str) -> Path:
    try:
        import example_robot_data  # lazy: an optional package, only for these descriptions
    except ImportError:
        raise ModelError(f"{ERD}{name}: example-robot-data is not installed "
                         "(pip install example-robot-data-loaders)") from None
    loader = example_robot_data.ROBOTS.get(name)
    if loader is None:
        raise ModelError(f"{ERD}{name}: no such robot in example-robot-data (known: "
                         f"{', '.join(sorted(example_robot_data.ROBOTS))})")
    if getattr(loader, "free_flyer", False) or not getattr(loader, "urdf_filename", ""):
        raise ModelError(f"{ERD}{name}: a floating-base or SDF robot; only fixed-base URDF arms")
    rel = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    base = loader.model_path or example_robot_data.getModelPath(rel)
    return Path(base) / rel


def _ament_shares() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) / "share" for p in prefixes] + \
        [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]


def resolve_description(description: str, base_dir: str | Path | None = None,
                        mesh_paths: Sequence[str] = ()) -> Path:
    """The URDF file of ``description`` (module docstring); ModelError naming it if none."""
    d = (description or "").strip()
    if not d:
        return default_urdf()
    if d.startswith(ERD):
        path = _erd_urdf(d[len(ERD):])
    elif d.startswith("package://"):
        path = _find_package_file(d, [*map(Path, mesh_paths), *_ament_shares()])
        if path is None:
            raise ModelError(f"robot description {d!r}: no package folder with that file in the "
                             f"ament index or the mesh paths {list(mesh_paths)}")
    else:
        p = Path(unquote(urlparse(d).path) if d.startswith("file://") else d).expanduser()
        if not p.is_absolute() and base_dir is not None and (Path(base_dir) / p).exists():
            p = Path(base_dir) / p
        path = p
    path = path.resolve()
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found (robot description {d!r})")
    return path


def _find_package_file(uri: str, roots: Sequence[Path]) -> Path | None:
    rest = uri[len("package://"):]
    for root in roots:
        if (root / rest).exists():
            return root / rest
    return None


def mesh_roots(urdf: Path, mesh_paths: Sequence[str] = ()) -> list[Path]:
    """The folders package:// meshes are looked for in (module docstring), in order."""
    return [*(Path(p).expanduser() for p in mesh_paths), *urdf.resolve().parents, *_ament_shares()]


def resolve_mesh(filename: str, urdf: Path, roots: Sequence[Path]) -> Path | None:
    """The file of one mesh reference of ``urdf``, or None."""
    if filename.startswith("package://"):
        return _find_package_file(filename, roots)
    p = Path(unquote(urlparse(filename).path) if filename.startswith("file://") else filename)
    p = p if p.is_absolute() else urdf.parent / p
    return p if p.exists() else None


@dataclass(frozen=True)
class PreparedUrdf:
    """The URDF text both models are built from, and what was left out of it (MuJoCo)."""

    xml: str
    left_out: tuple[str, ...] = ()


def prepared_urdf(urdf: Path, mesh_paths: Sequence[str] = (),
                  locked: Mapping[str, float] | None = None, *, for_mujoco: bool = False
                  ) -> PreparedUrdf:
    """The URDF of the module docstring (ModelError naming a mesh not found or a malformed file)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{urdf}: malformed URDF (XML error: {exc})") from None
    roots = mesh_roots(urdf, mesh_paths)
    left_out = []
    for link in root.iter("link"):
        for elem in [e for e in link if e.tag in ("visual", "collision")]:
            mesh = elem.find("geometry/mesh")
            if mesh is not None:
                name = mesh.get("filename", "")
                found = resolve_mesh(name, urdf, roots)
                if found is None:
                    shown = ", ".join(str(r) for r in roots[:6]) + (", …" if len(roots) > 6 else "")
                    raise ModelError(f"{urdf}: mesh {name!r} of link {link.get('name')!r} not "
                                     f"found (looked in {shown}); give the folder holding its "
                                     "package in robot.mesh_paths")
                mesh.set("filename", str(found.resolve()))
            if for_mujoco and elem.tag == "visual":
                link.remove(elem)                  # the simulation needs no visual geometry
            elif for_mujoco and mesh is not None and found.suffix.lower() not in MUJOCO_MESHES:
                link.remove(elem)
                left_out.append(f"{link.get('name')}: {found.name}")
    for j in root.iter("joint"):
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            limit = j.find("limit") if j.find("limit") is not None else ET.SubElement(j, "limit")
            limit.set("lower", repr(-CONTINUOUS_RANGE))
            limit.set("upper", repr(CONTINUOUS_RANGE))
    if for_mujoco:
        _weld(root, dict(locked or {}), urdf)
        for old in root.findall("mujoco"):
            root.remove(old)
        extension = ET.SubElement(root, "mujoco")
        ET.SubElement(extension, "compiler", strippath="false", discardvisual="true")
    return PreparedUrdf(ET.tostring(root, encoding="unicode"), tuple(left_out))


def _weld(root: ET.Element, locked: dict[str, float], urdf: Path) -> None:
    """Each locked joint made ``fixed`` at its locked position (folded into its <origin>)."""
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type")}
    for name, value in locked.items():
        j = joints.get(name)
        if j is None:
            raise ModelError(f"{urdf}: joint to lock {name!r} not in the URDF")
        kind = j.get("type")
        origin = j.find("origin") if j.find("origin") is not None else ET.SubElement(j, "origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        R = pin.rpy.rpyToMatrix(*[float(v) for v in origin.get("rpy", "0 0 0").split()])
        axis_el = j.find("axis")
        axis = np.array([float(v) for v in (axis_el.get("xyz", "1 0 0") if axis_el is not None
                                            else "1 0 0").split()])
        axis = axis / np.sqrt(np.einsum("i,i->", axis, axis))   # einsum: no BLAS (fixed_order)
        if kind == "prismatic":
            xyz = xyz + np.einsum("ij,j->i", R, axis * float(value))
        elif kind == "revolute":
            R = np.einsum("ij,jk->ik", R, pin.AngleAxis(float(value), axis).matrix())
        elif kind != "fixed":
            raise ModelError(f"{urdf}: joint {name!r} of type {kind!r} cannot be locked")
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(R)))
        j.set("type", "fixed")
        for child in [c for c in j if c.tag in ("axis", "limit", "dynamics", "mimic",
                                                "safety_controller", "calibration")]:
            j.remove(child)
