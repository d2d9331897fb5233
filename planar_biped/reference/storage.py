"""Saving and loading a reference family (.npz), checked against the robot and the settings.

A family file records the URDF's SHA-256, that of the robot description's model-shaping
entries (``Biped.description_hash``: which joints and frames make the planar biped), and
every gait and contact setting it was made with; loading it for another robot or other
settings is an error that says what differs and how to regenerate it. A file written
before the description hash existed is checked by its URDF hash alone. It also records its
provenance (``provenance.provenance``: the command, versions and commit that made it);
files written before that are read as before, with ``Family.provenance`` None.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..config import DEFAULT, ContactConfig, GaitConfig
from ..errors import FamilyError, FamilySettingsError
from ..model.biped import Biped
from ..provenance import provenance as make_provenance
from ..robots import BIPED7_URDF
from .family import Family
from .fitting import settings_record
from .gait import Gait

#: Version of the file layout; files of another version are refused.
FORMAT_VERSION = 1
_REGENERATE = "Regenerate it with `python scripts/optimize_gaits.py`."


def _regenerate(biped: Biped) -> str:
    """How to rebuild ``biped``'s family: the script, with ``--robot`` for any robot but biped7."""
    spec = biped.spec
    if spec.name == "biped7":
        return _REGENERATE
    robot = spec.name if spec.source is None or spec.source.parent == BIPED7_URDF.parent else spec.source
    return f"Regenerate it with `python scripts/optimize_gaits.py --robot {robot}`."


def save_family(family: Family, path: str | Path, provenance: dict[str, Any] | None = None) -> Path:
    """Write a versioned .npz: coefficients, the nine gaits, the URDF hash, the settings, the provenance.

    Args:
        family: the family to write (unchanged: ``load_family`` of the file gives its ``path`` and
            ``provenance``).
        path: the file to write; parent directories are created.
        provenance: what made the family (``provenance.provenance``, e.g. with the command
            line); by default the versions and commit of this process.

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = provenance if provenance is not None else make_provenance(None)
    g = family.gaits
    np.savez(
        path,
        provenance=np.array(json.dumps(record, sort_keys=True)),
        format_version=np.array(FORMAT_VERSION),
        urdf_sha256=np.array(family.urdf_sha256),
        description_sha256=np.array(family.description_sha256),
        settings=np.array(json.dumps(family.settings, sort_keys=True)),
        coefficients=family.coefficients,
        p1_star=np.array(family.p1_star), T_star=np.array(family.T_star),
        p1_domain=np.array(family.domain[0]),
        gait_coefficients=np.array([x.coefficients for x in g]),
        gait_step_lengths=np.array([x.step_length for x in g]),
        gait_durations=np.array([x.duration for x in g]),
        gait_costs=np.array([x.cost for x in g]),
        gait_max_violation=np.array([x.max_violation for x in g]),
        gait_solve_seconds=np.array([x.solve_seconds for x in g]),
        gait_touchdown_velocity=np.array([x.touchdown_velocity for x in g]),
        gait_impulse=np.array([x.impulse for x in g]),
        gait_info=np.array(json.dumps([{"active": list(x.active), "status": x.status} for x in g])),
        fit_errors=family.fit_errors, fit_velocity_errors=family.fit_velocity_errors,
    )
    return path


def _with_defaults(saved: dict) -> dict:
    """The settings of a file, completed with the defaults of settings added since it was written.

    A setting added to ``GaitConfig`` or ``ContactConfig`` keeps the old behaviour at its
    default, so a file that predates it was made with that default; files stay readable.
    """
    defaults = json.loads(json.dumps({"gait": asdict(GaitConfig()), "contact": asdict(ContactConfig())}))
    return {group: {**defaults.get(group, {}), **values} for group, values in saved.items()}


def load_family(path: str | Path | None = None, biped: Biped | None = None,
                config: GaitConfig = DEFAULT.gait) -> Family:
    """Load a family saved by ``Family.save`` and check it was made for this robot and settings.

    Args:
        path: the family file (default: the robot's own, ``RobotSpec.family_path``).
        biped: the robot (default: biped7).
        config: the gait settings the family must have been made with (the robot's, see
            ``Biped.configure``).

    Raises:
        FamilyError: the file is missing or corrupt, of another format version, made for
            another URDF or description (by SHA-256) or with other gait/contact settings.
    """
    biped = biped if biped is not None else Biped()
    path = Path(path) if path is not None else biped.spec.family_path
    if not path.is_file():
        raise FamilyError(f"family file {path} not found. {_regenerate(biped)}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # a truncated zip, a non-npz file...
        raise FamilyError(f"family file {path} is corrupt ({type(exc).__name__}: {exc}). {_regenerate(biped)}") from exc
    try:
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise FamilyError(f"family file {path} has format version {version}, this code reads "
                              f"{FORMAT_VERSION}. {_regenerate(biped)}")
        urdf = str(data["urdf_sha256"])
        if urdf != biped.urdf_hash():
            raise FamilyError(f"family file {path} was made for another robot: URDF sha256 {urdf[:12]}... "
                              f"but {biped.urdf_path} has {biped.urdf_hash()[:12]}.... {_regenerate(biped)}")
        described = str(data["description_sha256"]) if "description_sha256" in data else None
        if described is not None and described != biped.description_hash():
            raise FamilyError(f"family file {path} was made for another description of this URDF (other joints, "
                              f"trunk or feet: sha256 {described[:12]}... vs {biped.description_hash()[:12]}...). "
                              f"{_regenerate(biped)}")
        saved = _with_defaults(json.loads(str(data["settings"])))
        wanted = settings_record(biped, config)
        if saved != wanted:
            differences = tuple((f"{group}.{key}", saved.get(group, {}).get(key), value)
                                for group, values in wanted.items() for key, value in values.items()
                                if saved.get(group, {}).get(key) != value)
            diffs = [f"{key}: file {was!r} vs now {now!r}" for key, was, now in differences]
            raise FamilySettingsError(f"family file {path} was made with other settings "
                                      f"({'; '.join(diffs) or 'layout'}). {_regenerate(biped)}", str(path),
                                      differences)
        info = json.loads(str(data["gait_info"]))
        gaits = [Gait(coefficients=data["gait_coefficients"][i], duration=float(data["gait_durations"][i]),
                      step_length=float(data["gait_step_lengths"][i]), cost=float(data["gait_costs"][i]),
                      max_violation=float(data["gait_max_violation"][i]),
                      solve_seconds=float(data["gait_solve_seconds"][i]), active=tuple(info[i]["active"]),
                      status=info[i]["status"],
                      touchdown_velocity=_pair(data["gait_touchdown_velocity"][i]),
                      impulse=_pair(data["gait_impulse"][i]))
                 for i in range(len(info))]
        family = Family(data["coefficients"], float(data["p1_star"]), float(data["T_star"]),
                        tuple(data["p1_domain"]), gaits, urdf, saved, described or biped.description_hash())
        family.path = path
        family.provenance = json.loads(str(data["provenance"])) if "provenance" in data else None
    except FamilyError:
        raise
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise FamilyError(f"family file {path} is corrupt or incomplete ({type(exc).__name__}: {exc}). "
                          f"{_regenerate(biped)}") from exc
    if not np.all(np.isfinite(family.coefficients)):
        raise FamilyError(f"family file {path} holds non-finite coefficients. {_regenerate(biped)}")
    return family


def _pair(row: np.ndarray) -> tuple[float, float]:
    """A stored (x, z) row as a 2-tuple of floats; a row of another length is a ValueError (a corrupt file)."""
    x, z = row
    return float(x), float(z)
