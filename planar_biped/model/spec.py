"""Robot descriptions (``RobotSpec``) and the loader that reduces a URDF to its sagittal plane.

A description names, in a robot's own URDF, what the toolkit needs: the trunk (the URDF's
root link), each side's hip, knee and ankle pitch joints, and each foot's sole, heel and
toe (as URDF frames, or read from the foot's collision spheres or boxes). It is a small
TOML file beside the robot (``planar_biped/robots/biped7.toml``, ``g1.toml``)::

    name = "g1"
    urdf = "package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"
    trunk = "pelvis"
    [legs.left]
    hip = "left_hip_pitch_joint"
    knee = "left_knee_joint"
    ankle = "left_ankle_pitch_joint"
    [feet.left]
    contact = "collision"
    ...

``urdf`` is a path relative to the description, or ``package://NAME/...``, found in the
installed Python distribution NAME (e.g. ``example-robot-data``, whose files live under
``cmeel.prefix/share/NAME``). The robot's numbers stay in its URDF and are read through
Pinocchio; nothing is copied.

``load_full_model`` builds the trunk-rooted planar model: the URDF with a planar root
(x, z, pitch) at the trunk, every joint the description does not name locked at zero with
``pin.buildReducedModel`` (locked bodies are lumped into their parents: a humanoid's arms,
at their zero pose, become part of its trunk), then checked: the six kept joints form two trunk-hip-knee-ankle chains,
each rotates about the world's +y axis at the zero pose, the legs are identical within
``SYMMETRY_TOL``. The visual geometry is reduced the same way (``visual_model``).

``RobotSpec.configure`` derives a robot's settings from ``Config``'s defaults, which are
given for a leg of ``config.REFERENCE_LEG_LENGTH``: the speed by Froude scaling, step
lengths, the family's domain and the fall height in proportion to the leg.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, fields, replace
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..config import DEFAULT, REFERENCE_LEG_LENGTH, Config
from ..errors import RobotModelError
from ..robots import BUILTIN_ROBOTS, resource
from .coordinates import SIDES

#: Roles of each leg's joints, from the trunk down.
JOINT_ROLES = ("hip", "knee", "ankle")
#: Points of each foot.
FOOT_POINTS = ("sole", "heel", "toe")
#: The robots shipped with the package, by name (their descriptions are package data).
BUILTIN = BUILTIN_ROBOTS
#: Two legs, two feet or two rotations agree when they differ by less than this
#: [m, kg, kg m^2, rad, N m, relative for efforts]: mirrored URDFs agree only to rounding.
SYMMETRY_TOL = 1e-9
#: The leg length used to scale the settings, rounded to this many decimals of a metre (1 nm),
#: so that the reference robot's own leg gives exactly ``Config``'s defaults.
LEG_DECIMALS = 9
#: Contact points of a foot's collision geometry within this height of its lowest point [m]
#: form its sole (sphere bottoms and box corners of a flat foot).
SOLE_FLATNESS = 1e-6


@dataclass(frozen=True)
class LegNames:
    """One leg's joint names in the URDF, from the trunk down."""

    hip: str
    knee: str
    ankle: str

    def role(self, role: str) -> str:
        """The URDF name of joint ``role`` ('hip', 'knee' or 'ankle')."""
        return str(getattr(self, role))


@dataclass(frozen=True)
class FootSpec:
    """Where a foot's sole, heel and toe are.

    Attributes:
        sole: URDF frame straight below the ankle on the sole (None with ``contact``).
        heel: URDF frame at the back of the sole.
        toe: URDF frame at the front of the sole.
        contact: 'collision': the lowest points of the foot's collision spheres and boxes
            (of every link lumped into the foot; meshes are not read) are the sole, the
            rearmost and foremost of them the heel and toe.
    """

    sole: str | None = None
    heel: str | None = None
    toe: str | None = None
    contact: str | None = None


@dataclass(frozen=True)
class RobotSpec:
    """A robot description: which parts of its URDF the planar biped is made of.

    Attributes:
        name: the robot's name (reports, the viewer).
        urdf: the URDF file.
        trunk: the URDF's root link, everything above the hips.
        legs: each side's joint names, in the order of ``coordinates.SIDES``.
        feet: each side's foot points, in the same order.
        package_dirs: directories that ``package://`` mesh paths are relative to.
        source: the description file, if it came from one.
        settings: (group, name, value) of ``Config`` settings the description fixes for its
            robot (its ``[settings.GROUP]`` tables), applied after the leg-length scaling.
    """

    name: str
    urdf: Path
    trunk: str
    legs: tuple[LegNames, LegNames]
    feet: tuple[FootSpec, FootSpec]
    package_dirs: tuple[Path, ...] = ()
    source: Path | None = None
    settings: tuple[tuple[str, str, Any], ...] = ()

    # -- names -------------------------------------------------------------------------
    def joint(self, side: str, role: str) -> str:
        """URDF name of ``side``'s joint ``role`` ('hip', 'knee' or 'ankle')."""
        return self.legs[SIDES.index(side)].role(role)

    def joint_names(self) -> list[str]:
        """The six kept joints, left leg first, each leg from the hip down."""
        return [self.joint(side, role) for side in SIDES for role in JOINT_ROLES]

    def foot_frame(self, side: str, point: str) -> str:
        """Name of the frame at ``side``'s foot ``point`` ('sole', 'heel' or 'toe') in the full model."""
        named = getattr(self.feet[SIDES.index(side)], point)
        return named if named is not None else f"{side}_{point}"

    @property
    def family_path(self) -> Path:
        """The robot's reference family file: ``NAME_family.npz`` beside its description (or its URDF)."""
        folder = self.source.parent if self.source is not None else self.urdf.parent
        return folder / f"{self.name}_family.npz"

    def record(self) -> dict[str, Any]:
        """What of the description shapes the model, as plain data (hashed into a family file)."""
        return {"name": self.name, "urdf": self.urdf.name, "trunk": self.trunk,
                "legs": {s: [self.joint(s, r) for r in JOINT_ROLES] for s in SIDES},
                "feet": {s: [self.feet[i].sole, self.feet[i].heel, self.feet[i].toe, self.feet[i].contact]
                         for i, s in enumerate(SIDES)}}

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, urdf: str | Path) -> RobotSpec:
        """A URDF that uses the project's own names (those of ``biped7.urdf``).

        The trunk link ``trunk``; joints ``{side}_hip``, ``{side}_knee``, ``{side}_ankle``;
        frames ``{side}_sole``, ``{side}_heel``, ``{side}_toe``.
        """
        path = Path(urdf)
        legs = tuple(LegNames(f"{s}_hip", f"{s}_knee", f"{s}_ankle") for s in SIDES)
        feet = tuple(FootSpec(f"{s}_sole", f"{s}_heel", f"{s}_toe") for s in SIDES)
        return cls(path.stem, path, "trunk", legs, feet, (path.parent,))  # type: ignore[arg-type]

    @classmethod
    def from_toml(cls, path: str | Path) -> RobotSpec:
        """Read a description file (see the module docstring).

        Raises:
            RobotModelError: the file is missing, is not TOML, or lacks an entry.
        """
        path = Path(path)
        if not path.is_file():
            raise RobotModelError(f"robot description not found: {path}. Pass one of {', '.join(BUILTIN)}, "
                                  "a description (.toml) or a URDF.")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise RobotModelError(f"robot description {path} is not valid TOML: {exc}") from exc
        try:
            name, trunk, urdf_ref = str(data["name"]), str(data["trunk"]), str(data["urdf"])
            legs = tuple(LegNames(**{r: str(data["legs"][s][r]) for r in JOINT_ROLES}) for s in SIDES)
            feet = tuple(_foot_spec(data["feet"][s], f"feet.{s}") for s in SIDES)
            settings = _settings(data.get("settings", {}))
        except KeyError as exc:
            raise RobotModelError(f"robot description {path} lacks {exc.args[0]!r}: it needs name, urdf, trunk, "
                                  "[legs.left] and [legs.right] (hip, knee, ankle), [feet.left] and [feet.right] "
                                  "(sole, heel, toe frames, or contact = \"collision\")") from None
        except (TypeError, ValueError) as exc:
            raise RobotModelError(f"robot description {path}: {exc}") from None
        urdf, package_dirs = _resolve_urdf(urdf_ref, path)
        return cls(name, urdf, trunk, legs, feet, package_dirs, path, settings)  # type: ignore[arg-type]

    # -- settings ----------------------------------------------------------------------
    def configure(self, base: Config = DEFAULT, leg_length: float | None = None) -> Config:
        """``base`` with the length-dependent settings scaled to this robot's leg.

        ``base``'s speed, step lengths, p1 domain and fall height are those of a robot whose
        leg (hip to sole) is ``REFERENCE_LEG_LENGTH``. With r the ratio of this robot's
        leg to that one: the speed scales as sqrt(r) (equal Froude number v^2 / (g l)), the
        step lengths, the domain and the hip's fall height as r. The reference robot's own
        leg gives r = 1 and ``base`` unchanged. The description's own ``settings`` come last.

        Args:
            base: the settings to scale (``Config``'s defaults unless given).
            leg_length: the leg [m] (default: measured on this robot's model).
        """
        leg = leg_length_of(load_full_model(self), self) if leg_length is None else leg_length
        r = round(leg, LEG_DECIMALS) / REFERENCE_LEG_LENGTH
        gait = replace(base.gait, speed=base.gait.speed * math.sqrt(r),
                       step_lengths=tuple(x * r for x in base.gait.step_lengths))
        lo, hi = base.control.p1_domain
        control = replace(base.control, p1_domain=(lo * r, hi * r))
        sim = replace(base.sim, hip_min_height=base.sim.hip_min_height * r)
        config = replace(base, gait=gait, control=control, sim=sim)
        groups: dict[str, dict[str, Any]] = {}
        for group, key, value in self.settings:
            groups.setdefault(group, {})[key] = value
        return replace(config, **{g: replace(getattr(config, g), **values) for g, values in groups.items()})


def _settings(table: Any) -> tuple[tuple[str, str, Any], ...]:
    """A description's ``[settings.GROUP]`` tables as (group, name, value), checked against ``Config``."""
    if not isinstance(table, dict):
        raise TypeError("settings must be a table of [settings.GROUP] tables")
    out = []
    for group, values in table.items():
        if group not in {f.name for f in fields(Config)} or not isinstance(values, dict):
            raise TypeError(f"settings.{group} is not a group of Config (contact, gait, control, sim, push)")
        defaults = getattr(DEFAULT, group)
        for key, value in values.items():
            if key not in {f.name for f in fields(defaults)}:
                raise TypeError(f"settings.{group}.{key} is not a setting of {type(defaults).__name__}")
            default = getattr(defaults, key)
            if isinstance(default, tuple):
                if not isinstance(value, list) or not all(isinstance(v, (int, float)) for v in value):
                    raise TypeError(f"settings.{group}.{key} must be a list of numbers, got {value!r}")
                value = tuple(float(v) for v in value)
            elif isinstance(default, bool) or isinstance(value, bool):
                value = bool(value)
            elif isinstance(default, (int, float)) and not isinstance(value, (int, float)):
                raise TypeError(f"settings.{group}.{key} must be a number, got {value!r}")
            elif isinstance(default, float):
                value = float(value)
            out.append((group, key, value))
    return tuple(out)


def _foot_spec(table: Any, where: str) -> FootSpec:
    if not isinstance(table, dict):
        raise TypeError(f"{where} must be a table")
    unknown = set(table) - {"sole", "heel", "toe", "contact"}
    if unknown:
        raise TypeError(f"{where} has unknown entries {sorted(unknown)}")
    if "contact" in table:
        if table["contact"] != "collision" or len(table) > 1:
            raise TypeError(f"{where}: contact must be \"collision\", alone")
        return FootSpec(contact="collision")
    return FootSpec(**{p: str(table[p]) for p in FOOT_POINTS})


def package_share(name: str) -> Path:
    """Where the installed distribution ``name`` keeps its ROS-style package ``name``.

    Distributions built with cmeel (``example-robot-data``, ...) install their share
    directory as ``cmeel.prefix/share/NAME`` in site-packages.

    Raises:
        RobotModelError: the distribution is not installed, or has no such directory.
    """
    try:
        dist = distribution(name)
    except PackageNotFoundError:
        raise RobotModelError(f"package {name!r} is not installed: `python -m pip install {name}` "
                              "(it provides the robot's URDF and meshes)") from None
    share = Path(str(dist.locate_file(f"cmeel.prefix/share/{name}")))
    if not share.is_dir():
        raise RobotModelError(f"the installed {name} has no {share}: cannot resolve package://{name}/")
    return share


def _resolve_urdf(ref: str, description: Path) -> tuple[Path, tuple[Path, ...]]:
    """(URDF path, package directories for its meshes) of a description's ``urdf`` entry."""
    if ref.startswith("package://"):
        name, _, rest = ref[len("package://"):].partition("/")
        share = package_share(name)
        return share / rest, (share.parent,)
    path = (description.parent / ref).resolve()
    return path, (path.parent,)


def load_spec(robot: str | Path | RobotSpec) -> RobotSpec:
    """The description of ``robot``: a ``RobotSpec``, a built-in name, a ``.toml`` file or a ``.urdf``.

    A URDF on its own must use the project's names (``RobotSpec.from_urdf``).

    Raises:
        RobotModelError: an unknown name, or a file that cannot be read.
    """
    if isinstance(robot, RobotSpec):
        return robot
    text = str(robot)
    if text in BUILTIN:
        return RobotSpec.from_toml(resource(f"{text}.toml"))
    path = Path(text)
    if path.suffix == ".toml":
        return RobotSpec.from_toml(path)
    if path.suffix == ".urdf" or path.exists():
        return RobotSpec.from_urdf(path)
    raise RobotModelError(f"unknown robot {text!r}: give one of {', '.join(BUILTIN)}, a description (.toml) "
                          "or a URDF path")


# -- the loader ---------------------------------------------------------------------------
def planar_root() -> pin.JointModelComposite:
    """A planar joint in the x-z plane: PX, PZ, then RY (``JointModelPlanar`` is the x-y plane)."""
    root = pin.JointModelComposite(3)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


def _parse(spec: RobotSpec, geometry: pin.GeometryType | None = None):
    path = spec.urdf
    if not path.is_file():
        raise RobotModelError(f"URDF not found: {path}. Pass the path of a biped URDF "
                              f"(the project's is {resource('biped7.urdf')}).")
    try:
        model = pin.buildModelFromUrdf(str(path), planar_root())
        geom = (None if geometry is None else
                pin.buildGeomFromUrdf(model, str(path), geometry, package_dirs=[str(d) for d in spec.package_dirs]))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"could not parse URDF {path}: {exc}") from exc
    return model, geom


def _locked(model: pin.Model, spec: RobotSpec) -> list[int]:
    """Joints of ``model`` the description does not keep (the root is always kept)."""
    keep = set(spec.joint_names())
    return [jid for jid in range(2, model.njoints) if model.names[jid] not in keep]


def load_full_model(robot: str | Path | RobotSpec) -> pin.Model:
    """The trunk-rooted planar model of a robot (module docstring), checked.

    Args:
        robot: a ``RobotSpec``, a built-in robot's name, a description or a URDF (``load_spec``).

    Returns:
        The model; its joints keep the URDF's names and signs, and each foot has the frames
        ``spec.foot_frame(side, point)``.

    Raises:
        RobotModelError: the file is missing or invalid, lacks a named link, joint or frame,
            or the kept joints are not a planar biped (chains, axes, masses).
    """
    spec = load_spec(robot)
    model, _ = _parse(spec)
    _check_names(model, spec)
    locked = _locked(model, spec)
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    _check_structure(model, spec)
    for side in SIDES:
        if spec.feet[SIDES.index(side)].contact == "collision":
            _add_collision_foot(model, spec, side)
    return model


def visual_model(full: pin.Model, spec: RobotSpec) -> pin.GeometryModel:
    """The visual geometry of ``spec``'s URDF on its reduced model ``full`` (meshes from ``package_dirs``)."""
    model, geom = _parse(spec, pin.GeometryType.VISUAL)
    locked = _locked(model, spec)
    if not locked:
        return geom
    reduced, (geom,) = pin.buildReducedModel(model, [geom], locked, pin.neutral(model))
    if reduced.njoints != full.njoints:
        raise RobotModelError("the visual model's reduction does not match the dynamic model's")
    return geom


def _check_names(model: pin.Model, spec: RobotSpec) -> None:
    path = spec.urdf
    missing = [name for name in spec.joint_names() if not model.existJointName(name)]
    missing += [spec.foot_frame(side, p) for i, side in enumerate(SIDES) for p in FOOT_POINTS
                if spec.feet[i].contact is None and not model.existFrame(spec.foot_frame(side, p))]
    trunk = model.getFrameId(spec.trunk) if model.existFrame(spec.trunk) else None
    if trunk is None:
        missing.append(spec.trunk)
    if missing:
        raise RobotModelError(f"URDF {path} lacks {', '.join(missing)}: the biped needs a trunk "
                              "and, per side, hip/knee/ankle joints and sole/heel/toe frames "
                              "(or a description naming them).")
    frame = model.frames[trunk]
    if frame.parentJoint != 1 or not frame.placement.isIdentity():
        raise RobotModelError(f"URDF {path}: the trunk {spec.trunk!r} must be the URDF's root link")


def _check_structure(model: pin.Model, spec: RobotSpec) -> None:
    path = spec.urdf
    jid = model.getJointId
    for side in SIDES:
        names = [spec.joint(side, r) for r in JOINT_ROLES]
        parents = [model.names[model.parents[jid(n)]] for n in names]
        if parents != ["root_joint", names[0], names[1]]:
            raise RobotModelError(f"URDF {path}: the {side} leg must be the chain trunk-hip-knee-ankle "
                                  f"({', '.join(names)}), found parents {parents}")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for name in spec.joint_names():
        joint = model.joints[jid(name)]
        R = data.oMi[jid(name)].rotation
        kind = joint.shortname()
        local = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}.get(kind)
        if kind == "JointModelRevoluteUnaligned":
            local = tuple(joint.extract().axis)
        if local is None:
            raise RobotModelError(f"URDF {path}: joint {name!r} is a {kind}, not a revolute joint")
        axis = R @ np.asarray(local, dtype=float)
        if abs(abs(axis[1]) - 1.0) > SYMMETRY_TOL:
            raise RobotModelError(f"URDF {path}: joint {name!r} rotates about {np.round(axis, 4)} in the world "
                                  "at the zero pose, not about y: it is not a sagittal (pitch) joint")
        if kind != "JointModelRY" or axis[1] < 0 or abs(R[1, 1] - 1.0) > SYMMETRY_TOL:
            how = (f"a {kind}" if abs(R[1, 1] - 1.0) <= SYMMETRY_TOL
                   else f"a {kind} in a frame rotated about another axis than y")
            raise RobotModelError(f"URDF {path}: joint {name!r} rotates about the world's "
                                  f"{'-' if axis[1] < 0 else '+'}y through {how}; the planar model needs "
                                  "revolute joints about +y (axis \"0 1 0\") in frames rotated about y only: "
                                  "express the joint that way in the URDF")
    trunk_mass = model.inertias[1].mass
    massive = [model.inertias[jid(spec.joint(s, r))].mass for s in SIDES for r in ("hip", "knee")]
    if min(massive) <= 0.0 or trunk_mass <= 0.0:
        raise RobotModelError(f"URDF {path}: trunk, thighs and shanks need a positive mass")
    feet = [model.inertias[jid(spec.joint(s, "ankle"))].mass for s in SIDES]
    if min(feet) < 0.0:
        raise RobotModelError(f"URDF {path}: a foot has a negative mass")
    _check_legs_identical(model, spec)


def _planar_inertia(inertia: pin.Inertia) -> np.ndarray:
    return np.array([inertia.mass, inertia.lever[0], inertia.lever[2], inertia.inertia[1, 1]])


def _check_legs_identical(model: pin.Model, spec: RobotSpec) -> None:
    """The family serves both stance sides: the legs must agree in everything planar."""
    jid = model.getJointId
    for role in JOINT_ROLES:
        a, b = (jid(spec.joint(s, role)) for s in SIDES)
        pa, pb = model.jointPlacements[a], model.jointPlacements[b]
        what = {
            "placement (x, z) [m]": (pa.translation[[0, 2]], pb.translation[[0, 2]]),
            "inertia (mass, COM x, z, Iyy)": (_planar_inertia(model.inertias[a]), _planar_inertia(model.inertias[b])),
            "position range [rad]": ([model.lowerPositionLimit[model.joints[a].idx_q],
                                      model.upperPositionLimit[model.joints[a].idx_q]],
                                     [model.lowerPositionLimit[model.joints[b].idx_q],
                                      model.upperPositionLimit[model.joints[b].idx_q]]),
        }
        for label, (x, y) in what.items():
            if not np.allclose(x, y, rtol=0.0, atol=SYMMETRY_TOL):
                raise RobotModelError(f"URDF {spec.urdf}: the legs differ at the {role}: {label} {np.round(x, 9)} "
                                      f"vs {np.round(y, 9)}; the family assumes identical legs")
        ea, eb = model.effortLimit[model.joints[a].idx_v], model.effortLimit[model.joints[b].idx_v]
        if not math.isclose(ea, eb, rel_tol=SYMMETRY_TOL):
            raise RobotModelError(f"URDF {spec.urdf}: the legs' effort limits differ at the {role} ({ea} vs {eb} "
                                  "N m): the family assumes identical legs")


def _collision_points(spec: RobotSpec, links: set[str]) -> dict[str, list[tuple[Any, str, dict[str, str]]]]:
    """Per link of ``links``: (placement in the link, geometry tag, its attributes) of each collision element."""
    root = ET.parse(spec.urdf).getroot()
    out: dict[str, list[tuple[Any, str, dict[str, str]]]] = {}
    for link in root.iter("link"):
        name = link.get("name", "")
        if name not in links:
            continue
        for col in link.iter("collision"):
            origin = col.find("origin")
            xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
            rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
            geometry = col.find("geometry")
            shape = None if geometry is None else next(iter(geometry), None)
            if shape is None:
                continue
            out.setdefault(name, []).append((pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz), shape.tag, shape.attrib))
    return out


def _add_collision_foot(model: pin.Model, spec: RobotSpec, side: str) -> None:
    """Sole, heel and toe frames of ``side``'s foot from the lowest points of its collision spheres or boxes."""
    ankle = model.getJointId(spec.joint(side, "ankle"))
    bodies = {f.name: f.placement for f in model.frames if f.parentJoint == ankle and f.type == pin.FrameType.BODY}
    points = []
    for link, elements in _collision_points(spec, set(bodies)).items():
        for placement, tag, attrib in elements:
            M = bodies[link] * placement
            if tag == "sphere":
                r = float(attrib["radius"])
                points.append(M.translation - np.array([0.0, 0.0, r]))
            elif tag == "box":
                half = 0.5 * np.array([float(v) for v in attrib["size"].split()])
                corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
                points += [M.act(c) for c in corners]
    if not points:
        raise RobotModelError(f"URDF {spec.urdf}: the {side} foot ({', '.join(sorted(bodies))}) has no collision "
                              "spheres or boxes to read its sole from; name sole, heel and toe frames instead")
    pts = np.array(points)
    sole_z = pts[:, 2].min()
    sole = pts[pts[:, 2] <= sole_z + SOLE_FLATNESS]
    heel_x, toe_x = sole[:, 0].min(), sole[:, 0].max()
    if not heel_x < 0.0 < toe_x:
        raise RobotModelError(f"URDF {spec.urdf}: the {side} foot's lowest collision points run from x = {heel_x:.4f} "
                              f"to {toe_x:.4f} m about the ankle: the heel must be behind it and the toe ahead")
    for point, x in (("sole", 0.0), ("heel", heel_x), ("toe", toe_x)):
        name = spec.foot_frame(side, point)
        if model.existFrame(name):
            raise RobotModelError(f"URDF {spec.urdf} already has a frame {name!r}: name the {side} foot's frames "
                                  "in the description instead of contact = \"collision\"")
        placement = pin.SE3(np.eye(3), np.array([x, 0.0, sole_z]))
        model.addFrame(pin.Frame(name, ankle, 0, placement, pin.FrameType.OP_FRAME))


def leg_length_of(full: pin.Model, spec: RobotSpec) -> float:
    """Hip axis to sole [m], vertically at the zero pose (both legs are identical)."""
    data = full.createData()
    pin.framesForwardKinematics(full, data, pin.neutral(full))
    hip = data.oMi[full.getJointId(spec.joint("left", "hip"))].translation[2]
    sole = data.oMf[full.getFrameId(spec.foot_frame("left", "sole"))].translation[2]
    return float(hip - sole)
