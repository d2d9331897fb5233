"""planar_biped: online adaptation of reference trajectories for a 7-link planar biped.

Reproduces Wieber & Chevallereau, "Online adaptation of reference trajectories for the
control of walking systems", on a Pinocchio model built from ``robots/biped7.urdf``.
"""

__version__ = "0.1.0"
