"""The robot and its reference family, loaded once per process (scripts, workers, tests)."""

from __future__ import annotations

from functools import lru_cache

from ..config import DEFAULT, Config, ContactConfig
from ..model.biped import Biped
from ..reference.family import Family
from ..reference.storage import load_family


@lru_cache(maxsize=8)
def build_biped(robot: str = "biped7", contact: ContactConfig = DEFAULT.contact) -> Biped:
    """The robot built once per process, robot and contact settings.

    Raises:
        RobotModelError: the description or URDF is missing or invalid.
    """
    return Biped(robot, contact)


@lru_cache(maxsize=4)
def load_setup(robot: str = "biped7", family_path: str | None = None,
               config: Config = DEFAULT) -> tuple[Biped, Family]:
    """(biped, family) built once per process and arguments.

    Args:
        robot: a built-in robot's name, a description (.toml) or a URDF (``model.load_spec``).
        family_path: the family file (default: the robot's own, ``RobotSpec.family_path``).
        config: the settings, the robot's (``Biped.configure``) for any robot but biped7.

    Raises:
        RobotModelError: the description or URDF is missing or invalid.
        FamilyError: the family file is missing, corrupt, or made for another robot or settings.
    """
    biped = build_biped(robot, config.contact)
    return biped, load_family(family_path, biped, config.gait)
