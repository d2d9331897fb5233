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


class FamilySettingsError(FamilyError):
    """A family file was made with other gait or contact settings than the ones asked for.

    Attributes:
        path: the family file.
        differences: (``section.field``, value in the file, value asked for) of each setting that differs.
    """

    def __init__(self, message: str, path: str = "", differences: tuple[tuple[str, object, object], ...] = ()):
        super().__init__(message)
        self.path = path
        self.differences = differences

    def __reduce__(self):  # keep the attributes across processes (a sweep's workers)
        return type(self), (str(self), self.path, self.differences)


class OptimisationError(PlanarBipedError):
    """A gait optimisation failed to converge or returned a gait that violates a constraint."""


class ConfigError(ParameterError):
    """A setting is unknown, of the wrong type or out of range, or a configuration file is malformed."""


class CalibrationError(PlanarBipedError):
    """A calibration cannot go on: a trial of its push tables raised, or its file cannot be continued."""
