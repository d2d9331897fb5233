"""Exceptions raised by planar_biped. Each message says what went wrong and what to do."""


class PlanarBipedError(Exception):
    """Base class of every error the library raises on purpose."""


class RobotModelError(PlanarBipedError):
    """The URDF is missing, malformed, or lacks a link, joint or frame the biped needs."""


class StateError(PlanarBipedError, ValueError):
    """A state, configuration or input vector has the wrong size or a non-finite value."""


class ParameterError(PlanarBipedError, ValueError):
    """A parameter (force, duration, phase, step length, strategy...) is out of range."""


class FamilyError(PlanarBipedError):
    """A reference-family file is missing, corrupt, or made for another robot or settings."""


class OptimisationError(PlanarBipedError):
    """A gait optimisation failed to converge or returned a gait that violates a constraint."""
