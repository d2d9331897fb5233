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
        impulse_friction_margin: The landing impulse must satisfy
            |Lambda_x| <= (mu - impulse_friction_margin) Lambda_z [-]. At 0 (the paper's
            constraint) the preferred gait lands with its impulse on the friction cone's edge,
            where a rigid and a compliant contact disagree most; a margin moves it inside.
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
    impulse_friction_margin: float = 0.0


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
class MuJoCoConfig:
    """MuJoCo as an independent physics engine (``sim.mujoco.MuJoCoPlant``, ``docs/engines.md``).

    The robot itself (masses, lengths, feet, torque bounds) still comes from the URDF; these
    are the settings an engine with a compliant contact needs and the rigid plant does not.

    Attributes:
        timestep: MuJoCo's physics step [s]; ``SimConfig.dt`` must be a whole multiple of it.
            0.1 ms (ten per 1 kHz tick): the outcomes of walks and pushes agree with 0.05 ms,
            while at 0.2-0.5 ms a foot rocking on its toe chatters and slides and pure
            tracking falls within 20 steps.
        solref: Contact softness (time constant [s], damping ratio [-]) of the foot-floor
            contact, critically damped. With 2 ms a landing lasts 4 ms and slides 2.2 mm, and
            the sole sinks 4.5 um under the robot's weight; stiffer contacts approach the
            rigid plant (1 ms: tracking error halved) but need a proportionally smaller
            timestep (MuJoCo's guideline: time constant >= 2 timesteps).
        solimp: MuJoCo's impedance curve (dmin, dmax, width [m], midpoint, power) [-]; the default.
        integrator: 'implicitfast' (velocity-dependent forces, the contact's and the servo's
            damping, integrated implicitly), 'implicit', 'euler' or 'rk4'.
        cone: Friction cone, 'elliptic' (exact |f_t| <= mu f_n in the plane) or 'pyramidal'.
        foot_mass: Mass of each foot [kg], at its ankle. The model's feet are massless, which
            MuJoCo refuses; 0.05 kg (0.1 % of the robot, the mass matrix 0.25 % off) is the
            lightest whose push outcomes agree with 0.1 kg: at 0.02 kg a loaded foot chatters
            and slides 3-5 cm.
        foot_width: Extent of the foot boxes across the plane [m]; it does not enter the
            planar dynamics (the contact points' moments about x act on no degree of freedom).
        start_depth: The stance sole starts this far inside the floor [m]: MuJoCo does not
            count a contact at distance 0.
        swing_ankle_omega: Natural frequency of the servo that holds the swing foot flat
            [rad/s] (critically damped; gains scaled by the foot's own inertia): ten times the
            tracking's omega_n, and 0.02 rad per physics step.
        touchdown_force: Normal force on the swing foot above which it has landed [N]; a
            lighter graze is not a touchdown.
        velocity_estimate: What the controller is told the joint rates are (``docs/engines.md``):
            'projection' (the measured velocities projected, in the kinetic-energy metric,
            onto the controller's model, stance ankle still: the impact law (6) applied
            continuously), 'impact_law' (the impact law's post-impact velocity held from first
            contact until the landing sole has settled), or 'raw' (the measured joint rates).
            The projection is the only one with no relaxed QP in 20 steps of walking under
            every strategy, and pure tracking survives 201 N with it against 68-78 N.
        settle_speed: A landing has settled once the landing sole moves slower than this
            [m/s] (the 'landing' event then reports the measured impulse; 'impact_law' holds
            its estimate until then) ...
        settle_time: ... or after this long at most [s].
    """

    timestep: float = 1e-4
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    foot_mass: float = 0.05
    foot_width: float = 0.07
    start_depth: float = 1e-5
    swing_ankle_omega: float = 200.0
    touchdown_force: float = 20.0
    velocity_estimate: str = "projection"
    settle_speed: float = 0.05
    settle_time: float = 0.01


@dataclass(frozen=True)
class PhysicalVerdict:
    """Thresholds of the *physical* push verdict (``experiments.verdict``, ``docs/protocols.md``).

    The commanded verdict (the paper's) judges what the controller commands; this one judges
    what the simulated robot does. On an engine that measures the stance foot (MuJoCo) the
    foot must neither tip nor slip beyond these; on the rigid plant, whose foot is glued
    flat, the simulated torques and wrench must comply with (11) instead.

    Attributes:
        foot_tilt: Largest |pitch| of the stance foot [rad] (11.5 deg: the heel or toe 4.4 cm
            off the floor, the foot on its edge). On MuJoCo, walking peaks at 0.04 rad, the
            maximum pushes at 0.17 rad, and a foot that tips over passes 0.5 rad.
        slip: Largest horizontal slide of the stance foot since it landed [m]. On MuJoCo,
            walking slides up to 4.5 mm (2.2 mm of it at landing), the maximum pushes 22 mm.
        trunk_pitch: Largest |trunk pitch| from upright [rad] (60 deg): beyond it the robot falls.
        step_gap: Longest time without a touchdown, from the push's end on, in units of T* [-]:
            the steps must keep coming.
    """

    foot_tilt: float = 0.2
    slip: float = 0.03
    trunk_pitch: float = 1.0471975511965976
    step_gap: float = 2.0


@dataclass(frozen=True)
class Config:
    """All defaults, grouped by the part of the pipeline that uses them."""

    contact: ContactConfig = field(default_factory=ContactConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    push: PushProtocol = field(default_factory=PushProtocol)
    mujoco: MuJoCoConfig = field(default_factory=MuJoCoConfig)
    physical: PhysicalVerdict = field(default_factory=PhysicalVerdict)


DEFAULT = Config()
