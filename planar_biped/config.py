"""Every modelling default of the project, in one typed, documented place.

Robot geometry and inertia are *not* here: they live in the robot's URDF
(``planar_biped/robots/biped7.urdf``) and are read through Pinocchio. What is here are the
choices the paper leaves open (friction, margins, gains, protocol numbers), each with its
unit; ``docs/modelling.md`` and ``docs/protocols.md`` give their sources and reasons. Change a
default by building a new object, e.g. ``Config(contact=ContactConfig(mu=0.5))``; nothing
else in the library hard-codes these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ContactConfig:
    """Contact and actuation limits, the inequalities (9)-(10).

    Attributes:
        mu: Coulomb friction coefficient [-].
        torque_limit: Bound on |u_i| [N m] for every actuated joint; ``None`` takes the
            URDF's ``effort`` limits, so that the robot file stays the one source.
        min_normal_force: Smallest admissible normal force [N] (unilaterality).
    """

    mu: float = 0.7
    torque_limit: float | None = None
    min_normal_force: float = 0.0


@dataclass(frozen=True)
class GaitConfig:
    """Offline optimisation of one periodic step (section 4.2).

    Attributes:
        speed: Average walking speed of the preferred motion [m/s].
        cop_margin: CoP distance inside the foot edges for the optimal gaits [m].
        trunk_limit: Largest trunk pitch away from upright [rad] (30 deg).
        clearance: Peak of the swing-foot clearance profile ``clearance * 4 s (1 - s)`` [m].
        n_nodes: Collocation nodes at which the path constraints are enforced [-].
        check_factor: The dense check uses ``check_factor`` times more points [-].
        step_lengths: The eight fixed-duration gaits' step lengths [m].
        touchdown_speed_cap: Optional cap on the landing foot's horizontal speed [m/s].
        cost_per_metre: Use int(sum u^2) / L instead of int(sum u^2) (an option, off).
        tol: IPOPT tolerance and the dense-check tolerance on violations [-].
    """

    speed: float = 1.0
    cop_margin: float = 0.02
    trunk_limit: float = 0.5235987755982988
    clearance: float = 0.02
    n_nodes: int = 40
    check_factor: int = 10
    step_lengths: tuple[float, ...] = (0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65)
    touchdown_speed_cap: float | None = None
    cost_per_metre: bool = False
    tol: float = 1e-8


@dataclass(frozen=True)
class ControlConfig:
    """Computed torque (13)-(14), regulation (16) and the QP (17).

    Attributes:
        omega_n: Natural frequency of the tracking error dynamics [rad/s]; the PD (14)
            uses K = omega_n^2 and Lambda = 2 omega_n (critically damped).
        cop_margin: CoP margin inside the foot for the QP, the a' of (15) [m].
        k1: Step-length stiffness of (16) [1/s^2].
        k2: Step-length damping of (16) [1/s].
        k3: Pace gain of (16) [1/s].
        p1_domain: The family's step-length domain [m]; the QP keeps p1 inside it.
        domain_rate: Rate of the second-order barrier that keeps p1 in its domain [1/s].
        min_pace: Smallest admissible virtual-time rate p2_dot [-].
        zoh_midpoint: Evaluate (13)-(14) at the middle of each torque-hold interval, on the
            predicted state, which removes the half-tick lag of a zero-order hold.
        impact_window: Tracking errors within this time after an impact count as
            "at impacts", later ones as "between impacts" [s].
    """

    omega_n: float = 20.0
    cop_margin: float = 0.01
    k1: float = 100.0
    k2: float = 20.0
    k3: float = 10.0
    p1_domain: tuple[float, float] = (0.30, 0.65)
    domain_rate: float = 20.0
    min_pace: float = 0.2
    zoh_midpoint: bool = True
    impact_window: float = 0.15


@dataclass(frozen=True)
class SimConfig:
    """The fixed-step simulator.

    Attributes:
        dt: Integration step and control period [s] (1 kHz).
        hip_min_height: Below this hip height [m] the robot has fallen.
        touchdown_rise: The swing foot must rise this much [m] before a touchdown counts.
        event_tol: Touchdown times are located to this accuracy [s].
    """

    dt: float = 1e-3
    hip_min_height: float = 0.5
    touchdown_rise: float = 0.01
    event_tol: float = 1e-9


@dataclass(frozen=True)
class PushProtocol:
    """The push experiment (``docs/protocols.md``).

    Attributes:
        duration: Push duration [s].
        step: The push starts during this step (1-based) [-].
        phase: Start of the push as a fraction of T* within the step [-].
        grid: Force grid of the upward scan [N].
        resolution: Bisection resolution [N].
        max_steps_after: A run ends this many steps after the push [-].
        p1_tol: Recovered means |p1 - p1*| below this at the end [m].
        pace_tol: ... and |p2_dot - 1| below this [-].
    """

    duration: float = 0.025
    step: int = 3
    phase: float = 0.5
    grid: float = 25.0
    resolution: float = 1.0
    max_steps_after: int = 10
    p1_tol: float = 2e-3
    pace_tol: float = 0.02


@dataclass(frozen=True)
class RandomPushes:
    """The random-push test (``docs/protocols.md``): pushes far outside the protocol's.

    It shows that every run ends in a verdict. Each push is drawn uniformly: force in
    [0, ``max_force``], start anywhere in the protocol's step (phase in [0, 1)), direction
    at any angle in the x-z plane, duration in [``min_duration``, ``max_duration``],
    strategy among those asked for.

    Attributes:
        max_force: Largest push drawn [N].
        min_duration: Shortest push drawn [s].
        max_duration: Longest push drawn [s].
    """

    max_force: float = 3000.0
    min_duration: float = 0.005
    max_duration: float = 0.2


@dataclass(frozen=True)
class Config:
    """All defaults, grouped by the part of the pipeline that uses them."""

    contact: ContactConfig = field(default_factory=ContactConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    push: PushProtocol = field(default_factory=PushProtocol)
    random: RandomPushes = field(default_factory=RandomPushes)


DEFAULT = Config()
