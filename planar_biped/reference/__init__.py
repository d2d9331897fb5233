"""The reference trajectories: optimal gaits (section 4.2) and the family q1d(p) (12).

``family`` evaluates the family at run time (numpy and numba only); ``storage`` saves and
loads it; ``fitting`` builds it from nine gaits; ``gait`` is one optimal step as data;
``optimiser`` and ``optimize`` solve the gait NLPs with CasADi/IPOPT (imported on demand).
"""

from .family import Family, family_eval
from .gait import Gait
from .protocol import ReferenceFamily
from .storage import FORMAT_VERSION, load_family, save_family

__all__ = ["FORMAT_VERSION", "Family", "Gait", "ReferenceFamily", "family_eval", "load_family", "save_family"]
