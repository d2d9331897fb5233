"""The robot and its reference family, loaded once per process (scripts, workers, tests)."""

from __future__ import annotations

from functools import lru_cache

from ..config import DEFAULT, Config
from ..model.biped import Biped
from ..reference.family import Family
from ..reference.storage import load_family
from ..robots import BIPED7_FAMILY, BIPED7_URDF


@lru_cache(maxsize=4)
def load_setup(urdf: str = str(BIPED7_URDF), family_path: str = str(BIPED7_FAMILY),
               config: Config = DEFAULT) -> tuple[Biped, Family]:
    """(biped, family) built once per process and arguments.

    Raises:
        RobotModelError: the URDF is missing or invalid.
        FamilyError: the family file is missing, corrupt, or made for another robot or settings.
    """
    biped = Biped(urdf, config.contact)
    return biped, load_family(family_path, biped, config.gait)
