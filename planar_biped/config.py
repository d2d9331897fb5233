"""Every modelling default of the project, in one typed, documented place.

Robot geometry and inertia are *not* here: they live in the robot's URDF
(``planar_biped/robots/biped7.urdf``) and are read through Pinocchio. What is here are the
choices the paper leaves open (friction, margins, gains, protocol numbers), each with its
unit; ``docs/modelling.md`` and ``docs/protocols.md`` give their sources and reasons. Change a
default by building a new object, e.g. ``Config(contact=ContactConfig(mu=0.5))``, or from a
script's command line (``--set contact.mu=0.5``, ``--config FILE.toml``: ``config_io``);
nothing else in the library hard-codes these numbers.

How to add a setting (the command line, TOML files, ``--print-config`` and the provenance of
every result pick it up with no other change):

- a field of a section: ``name: type = setting(default, "unit", ge=..., gt=..., le=..., lt=...)``
  and a line ``name: what it is [unit].`` under ``Attributes:`` in the section's docstring.
  Supported types: ``float``, ``int``, ``bool``, ``str``, ``Literal[...]``, ``tuple[float, ...]``,
  ``tuple[float, float]`` and any of them ``| None`` (spelt ``"none"`` in TOML). The bounds
  (all optional) apply to each number; ``min_items=`` and ``increasing=True`` constrain tuples.
  A dimensionless number has the unit ``"-"``; booleans and strings take none.
- a section: a frozen dataclass deriving from ``Section``, and a field of ``Config`` whose
  name is the section's name on the command line (``[name]`` in TOML).

Values are checked when an object is built (``Section.__post_init__``): a wrong type or an
out-of-range value raises ``ConfigError`` with one line naming the setting, its unit and the
allowed range, from Python exactly as from the command line. Integers are accepted for
floats and lists for tuples (stored as float and tuple, so configurations stay hashable).
"""

from __future__ import annotations

import math
import numbers
import types
import typing
from dataclasses import dataclass, field, fields
from typing import Any, Literal, TypeVar

from .errors import ConfigError

T = TypeVar("T")


def setting(default: T, unit: str = "", *, ge: float | None = None, gt: float | None = None,
            le: float | None = None, lt: float | None = None, min_items: int | None = None,
            increasing: bool = False) -> T:
    """A documented field of a section: its default, unit and allowed range.

    Args:
        default: the default value (immutable: a number, a bool, a string, a tuple or None).
        unit: the unit, as written in the docstring's ``[...]``; ``"-"`` when dimensionless.
        ge: each number must be >= ``ge``.
        gt: each number must be > ``gt``.
        le: each number must be <= ``le``.
        lt: each number must be < ``lt``.
        min_items: a tuple holds at least this many numbers.
        increasing: a tuple's numbers are strictly increasing.

    Returns:
        A ``dataclasses.field`` (typed as the default, so that annotations stay exact).
    """
    meta = {"unit": unit, "ge": ge, "gt": gt, "le": le, "lt": lt, "min_items": min_items, "increasing": increasing}
    return field(default=default, metadata=meta)


def _range_text(meta: typing.Mapping[str, Any]) -> str:
    """'> 0', 'in [0, 1)', ... or '' when unbounded."""
    lo = ("[", meta["ge"]) if meta.get("ge") is not None else ("(", meta["gt"]) if meta.get("gt") is not None else None
    hi = ("]", meta["le"]) if meta.get("le") is not None else (")", meta["lt"]) if meta.get("lt") is not None else None
    if lo and hi:
        return f"in {lo[0]}{lo[1]:g}, {hi[1]:g}{hi[0]}"
    if lo:
        return f"{'>=' if lo[0] == '[' else '>'} {lo[1]:g}"
    if hi:
        return f"{'<=' if hi[0] == ']' else '<'} {hi[1]:g}"
    return ""


def describe(hint: Any, meta: typing.Mapping[str, Any]) -> str:
    """What a field accepts, in words, e.g. ``a number > 0 [rad/s]`` (for errors and ``--print-config``)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    unit = meta.get("unit") or ""
    unit_text = f" [{unit}]" if unit and unit != "-" else ""
    bounds = _range_text(meta)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return f'{describe(inner[0], meta)} or "none"'
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            count = f"at least {meta['min_items']} " if meta.get("min_items") else ""
            what = f"a list of {count}{_kind(args[0])}s"
        else:
            what = f"a list of {len(args)} {_kind(args[0])}s"
        extra = [f"each {bounds}" if bounds else "", "increasing" if meta.get("increasing") else ""]
        extra_text = ", ".join(e for e in extra if e)
        return what + unit_text + (f", {extra_text}" if extra_text else "")
    if hint is bool:
        return "true or false"
    if hint is str:
        return "a string"
    return f"{'an' if hint is int else 'a'} {_kind(hint)}" + (f" {bounds}" if bounds else "") + unit_text


def _kind(hint: Any) -> str:
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(hint, getattr(hint, "__name__", "?"))


class _Mismatch(Exception):
    """A value does not fit a field's type (``Section.__post_init__`` turns it into a ConfigError)."""


def _coerce(hint: Any, value: Any) -> Any:
    """``value`` as the type ``hint`` names (int -> float, list -> tuple), or raise _Mismatch."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if type(None) in args and (value is None or (isinstance(value, str) and value.lower() == "none")):
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) != 1:
            raise TypeError(f"unsupported setting type {hint}: one type or one type | None")
        return _coerce(inner[0], value)
    if origin is Literal:
        if value in args and not isinstance(value, bool):
            return value
        raise _Mismatch
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise _Mismatch
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v) for v in value)
        if len(value) != len(args):
            raise _Mismatch
        return tuple(_coerce(a, v) for a, v in zip(args, value, strict=True))
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise _Mismatch
    if hint is int:
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value)
        raise _Mismatch
    if hint is float:
        if isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
        raise _Mismatch
    if hint is str:
        if isinstance(value, str):
            return value
        raise _Mismatch
    raise TypeError(f"unsupported setting type {hint}; see the module docstring of planar_biped.config")


def _in_range(value: Any, meta: typing.Mapping[str, Any]) -> bool:
    """Every number of ``value`` (a scalar or a tuple) within the field's bounds, and a tuple's length and order."""
    values = [v for v in (value if isinstance(value, tuple) else (value,))
              if isinstance(v, (int, float)) and not isinstance(v, bool)]
    for v in values:
        if ((meta.get("ge") is not None and not v >= meta["ge"]) or (meta.get("gt") is not None and not v > meta["gt"])
                or (meta.get("le") is not None and not v <= meta["le"])
                or (meta.get("lt") is not None and not v < meta["lt"])):
            return False
    if isinstance(value, tuple):
        if meta.get("min_items") and len(value) < meta["min_items"]:
            return False
        if meta.get("increasing") and any(b <= a for a, b in zip(value, value[1:], strict=False)):
            return False
    return True


_HINTS: dict[type, dict[str, Any]] = {}


def type_hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of a dataclass (``typing.get_type_hints``, once per class)."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def setting_key(cls: type, name: str) -> str:
    """``section.field`` as the command line spells it, e.g. ``control.omega_n`` (``Class.field`` outside Config)."""
    hints = type_hints(Config)
    for f in fields(Config):
        if hints[f.name] is cls:
            return f"{f.name}.{name}"
    return f"{cls.__name__}.{name}"


@dataclass(frozen=True)
class Section:
    """Base of the configuration's sections: validates and normalises every field on construction.

    Raises:
        ConfigError: a field of the wrong type, or out of its range (one line: the setting, what
            it accepts with its unit and range, and the value given).
    """

    def __post_init__(self) -> None:
        hints = type_hints(type(self))
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                coerced = _coerce(hints[f.name], value)
                ok = _in_range(coerced, f.metadata)
            except _Mismatch:
                ok = False
            if not ok:
                raise ConfigError(f"{setting_key(type(self), f.name)} must be {describe(hints[f.name], f.metadata)}, "
                                  f"got {value!r}")
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)  # frozen: normalise in place, once


@dataclass(frozen=True)
class ContactConfig(Section):
    """Contact and actuation limits, the inequalities (9)-(10).

    Attributes:
        mu: Coulomb friction coefficient [-].
        torque_limit: Bound on |u_i| [N m] for every actuated joint; ``None`` takes the
            URDF's ``effort`` limits, so that the robot file stays the one source.
        min_normal_force: Smallest admissible normal force [N] (unilaterality).
    """

    mu: float = setting(0.7, "-", gt=0.0)
    torque_limit: float | None = setting(None, "N m", gt=0.0)
    min_normal_force: float = setting(0.0, "N", ge=0.0)


@dataclass(frozen=True)
class GaitConfig(Section):
    """Offline optimisation of one periodic step (section 4.2).

    Attributes:
        speed: Average walking speed of the preferred motion [m/s].
        cop_margin: CoP distance inside the foot edges for the optimal gaits [m].
        trunk_limit: Largest trunk pitch away from upright [rad] (30 deg).
        clearance: Peak of the swing-foot clearance profile ``clearance * 4 s (1 - s)`` [m].
        n_nodes: Collocation nodes at which the path constraints are enforced [-].
        check_factor: The dense check uses ``check_factor`` times more points [-].
        step_lengths: The eight fixed-duration gaits' step lengths [m] (at least four, since
            the 4th-degree fit in p1 needs five distinct step lengths with p1*).
        touchdown_speed_cap: Optional cap on the landing foot's horizontal speed [m/s].
        cost_per_metre: Use int(sum u^2) / L instead of int(sum u^2) (an option, off).
        tol: IPOPT tolerance and the dense-check tolerance on violations [-].
        overrun: The path constraints (9)-(10), the trunk and the joint limits also hold this
            long past the step's end [s], on the polynomials extended. The controller
            evaluates the reference at mid-interval, up to half a control period past the
            touchdown it does not know about yet; a gait whose wrench ends on a bound (G1's
            friction) needs this. 0: only on [0, T] (biped7's family).
        impulse_friction_margin: The landing impulse must satisfy
            |Lambda_x| <= (mu - impulse_friction_margin) Lambda_z [-]. At 0 (the paper's
            constraint) the preferred gait lands with its impulse on the friction cone's edge,
            where a rigid and a compliant contact disagree most; a margin moves it inside.
    """

    speed: float = setting(1.0, "m/s", gt=0.0)
    cop_margin: float = setting(0.02, "m", ge=0.0)
    trunk_limit: float = setting(0.5235987755982988, "rad", gt=0.0, le=math.pi / 2)
    clearance: float = setting(0.02, "m", ge=0.0)
    n_nodes: int = setting(40, "-", ge=3)
    check_factor: int = setting(10, "-", ge=1)
    step_lengths: tuple[float, ...] = setting((0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65), "m", gt=0.0,
                                              min_items=4)
    touchdown_speed_cap: float | None = setting(None, "m/s", ge=0.0)
    cost_per_metre: bool = setting(False)
    tol: float = setting(1e-8, "-", gt=0.0, lt=1.0)
    overrun: float = setting(0.0, "s", ge=0.0)
    impulse_friction_margin: float = setting(0.0, "-", ge=0.0, lt=1.0)


@dataclass(frozen=True)
class ControlConfig(Section):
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
        min_pace: Smallest admissible virtual-time rate p2_dot [-], below the nominal 1.
        zoh_midpoint: Evaluate (13)-(14) at the middle of each torque-hold interval, on the
            predicted state, which removes the half-tick lag of a zero-order hold.
        impact_window: Tracking errors within this time after an impact count as
            "at impacts", later ones as "between impacts" [s].
    """

    omega_n: float = setting(20.0, "rad/s", gt=0.0)
    cop_margin: float = setting(0.01, "m", ge=0.0)
    k1: float = setting(100.0, "1/s^2", ge=0.0)
    k2: float = setting(20.0, "1/s", ge=0.0)
    k3: float = setting(10.0, "1/s", ge=0.0)
    p1_domain: tuple[float, float] = setting((0.30, 0.65), "m", gt=0.0, increasing=True)
    domain_rate: float = setting(20.0, "1/s", gt=0.0)
    min_pace: float = setting(0.2, "-", gt=0.0, lt=1.0)
    zoh_midpoint: bool = setting(True)
    impact_window: float = setting(0.15, "s", ge=0.0)


@dataclass(frozen=True)
class SimConfig(Section):
    """The fixed-step simulator.

    Attributes:
        dt: Integration step and control period [s] (1 kHz).
        hip_min_height: Below this hip height [m] the robot has fallen.
        touchdown_rise: The swing foot must rise this much [m] before a touchdown counts.
        event_tol: Touchdown times are located to this accuracy [s]. 1e-12 s, not coarser: the
            Illinois iteration's last bracket ends on either side of the tolerance depending
            on round-off, and at 1e-9 s that moved the state after an impact by ~1e-9 rad,
            which made two implementations of the same plant (Pinocchio, compiled) disagree
            in the 4th digit of steady walking's tracking error; at 1e-12 s they agree to 7.
    """

    dt: float = setting(1e-3, "s", gt=0.0)
    hip_min_height: float = setting(0.5, "m", ge=0.0)
    touchdown_rise: float = setting(0.01, "m", ge=0.0)
    event_tol: float = setting(1e-12, "s", gt=0.0)


@dataclass(frozen=True)
class PushProtocol(Section):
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

    duration: float = setting(0.025, "s", gt=0.0)
    step: int = setting(3, "-", ge=1)
    phase: float = setting(0.5, "-", ge=0.0, lt=1.0)
    grid: float = setting(25.0, "N", gt=0.0)
    resolution: float = setting(1.0, "N", gt=0.0)
    max_steps_after: int = setting(10, "-", ge=1)
    p1_tol: float = setting(2e-3, "m", gt=0.0)
    pace_tol: float = setting(0.02, "-", gt=0.0)


#: The leg length, hip axis to sole [m], for which the size-dependent defaults are given
#: (biped7's); ``RobotSpec.configure`` scales them to another robot's leg.
REFERENCE_LEG_LENGTH = 0.85


@dataclass(frozen=True)
class MuJoCoConfig(Section):
    """MuJoCo as an independent physics engine (``sim.mujoco.MuJoCoPlant``, ``docs/engines.md``).

    The robot itself (masses, lengths, feet, torque bounds) still comes from the URDF; these
    are the settings an engine with a compliant contact needs and the rigid plant does not.

    Attributes:
        timestep: MuJoCo's physics step [s]; ``SimConfig.dt`` must be a whole multiple of it.
            0.1 ms (ten per 1 kHz tick): the outcomes of walks and pushes agree with 0.05 ms,
            while at 0.2-0.5 ms a foot rocking on its toe chatters and slides and pure
            tracking falls within 20 steps.
        solref: Contact softness (time constant [s], damping ratio [-]) of the foot-floor [-]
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

    timestep: float = setting(1e-4, "s", gt=0.0)
    solref: tuple[float, float] = setting((0.002, 1.0), "-", gt=0.0)
    solimp: tuple[float, float, float, float, float] = setting((0.9, 0.95, 0.001, 0.5, 2.0), "-", ge=0.0)
    integrator: Literal["implicitfast", "implicit", "euler", "rk4"] = setting("implicitfast")
    cone: Literal["elliptic", "pyramidal"] = setting("elliptic")
    foot_mass: float = setting(0.05, "kg", gt=0.0)
    foot_width: float = setting(0.07, "m", gt=0.0)
    start_depth: float = setting(1e-5, "m", ge=0.0)
    swing_ankle_omega: float = setting(200.0, "rad/s", gt=0.0)
    touchdown_force: float = setting(20.0, "N", ge=0.0)
    velocity_estimate: Literal["projection", "impact_law", "raw"] = setting("projection")
    settle_speed: float = setting(0.05, "m/s", gt=0.0)
    settle_time: float = setting(0.01, "s", gt=0.0)


@dataclass(frozen=True)
class PhysicalVerdict(Section):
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

    foot_tilt: float = setting(0.2, "rad", gt=0.0)
    slip: float = setting(0.03, "m", gt=0.0)
    trunk_pitch: float = setting(1.0471975511965976, "rad", gt=0.0)
    step_gap: float = setting(2.0, "-", gt=0.0)


@dataclass(frozen=True)
class RandomPushes(Section):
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

    max_force: float = setting(3000.0, "N", gt=0.0)
    min_duration: float = setting(0.005, "s", gt=0.0)
    max_duration: float = setting(0.2, "s", gt=0.0)


@dataclass(frozen=True)
class Calibration(Section):
    """Fitting the gains of (14) and (16) to the paper's maximum pushes (``experiments.calibration``).

    The objective is J = sum_s w_s log(F_s / F_s_paper)^2 over the strategies s, plus
    ``prior_weight`` times sum_i log(g_i / g_i_default)^2 over the fitted gains g_i; the
    search is a grid over omega_n (the other gains at their defaults), then a pattern search
    in log-gain space (``docs/protocols.md``, "Calibrating the gains").

    Attributes:
        weight_none: Weight w of ``none`` in the objective [-].
        weight_p1: Weight of ``p1`` [-].
        weight_p2: Weight of ``p2`` [-].
        weight_both: Weight of ``both`` [-]. Weighed like the others: it is the only maximum
            that depends on k3 (``p2``'s barely: not at all at omega_n = 20 or 40 rad/s for k3
            from 0.31 to 40 1/s, measured), so fitting it costs the other three little; 0 fits
            the other three alone (``both`` is then only explained, ``experiments.fidelity``).
        prior_weight: Weight of the squared log-distance of the gains from their defaults [-]:
            among gains that fit as well, the nearest to the defaults. At 1e-3 a factor 2 on
            one gain costs what a 2 % error on one maximum does.
        fit_cop_margin: Also fit ``ControlConfig.cop_margin`` (off: the paper gives it, 1 cm).
        omega_n_grid: First stage: these omega_n [rad/s], the other gains at their defaults.
        initial_step: The pattern search's first step, a factor on one gain [-].
        min_step: The search stops once its step, halved in log each time no poll
            improves, is below this factor [-].
        max_tables: At most this many gain sets are measured by the fit, grid included [-].
        omega_n_bounds: Range searched for omega_n [rad/s].
        k1_bounds: Range searched for k1 [1/s^2].
        k2_bounds: Range searched for k2 [1/s].
        k3_bounds: Range searched for k3 [1/s].
        cop_margin_bounds: Range searched for the QP's CoP margin [m].
        sensitivity_factors: The sensitivity study multiplies one gain at a time by each of
            these, around the fit and around the defaults [-].
    """

    weight_none: float = setting(1.0, "-", ge=0.0)
    weight_p1: float = setting(1.0, "-", ge=0.0)
    weight_p2: float = setting(1.0, "-", ge=0.0)
    weight_both: float = setting(1.0, "-", ge=0.0)
    prior_weight: float = setting(1e-3, "-", ge=0.0)
    fit_cop_margin: bool = setting(False)
    omega_n_grid: tuple[float, ...] = setting((20.0, 28.0, 40.0, 56.0, 80.0), "rad/s", gt=0.0, min_items=1,
                                              increasing=True)
    initial_step: float = setting(2.0, "-", gt=1.0)
    min_step: float = setting(1.09, "-", gt=1.0)
    max_tables: int = setting(40, "-", ge=1)
    omega_n_bounds: tuple[float, float] = setting((5.0, 200.0), "rad/s", gt=0.0, increasing=True)
    k1_bounds: tuple[float, float] = setting((1.0, 1e4), "1/s^2", gt=0.0, increasing=True)
    k2_bounds: tuple[float, float] = setting((0.5, 500.0), "1/s", gt=0.0, increasing=True)
    k3_bounds: tuple[float, float] = setting((0.5, 500.0), "1/s", gt=0.0, increasing=True)
    cop_margin_bounds: tuple[float, float] = setting((0.002, 0.04), "m", gt=0.0, increasing=True)
    sensitivity_factors: tuple[float, ...] = setting((0.25, 0.5, 1.0, 2.0, 4.0), "-", gt=0.0, min_items=1,
                                                     increasing=True)


@dataclass(frozen=True)
class Config:
    """All defaults, grouped by the part of the pipeline that uses them.

    Each field is a ``Section``; its name is the section's name on the command line
    (``--set control.omega_n=30``) and in TOML files (``[control]``).

    The settings measured in metres or tied to the robot's size (``GaitConfig.speed`` and
    ``step_lengths``, ``ControlConfig.p1_domain``, ``SimConfig.hip_min_height``) are given
    for a robot whose leg, hip axis to sole, is ``REFERENCE_LEG_LENGTH`` (biped7's);
    ``RobotSpec.configure`` / ``Biped.configure`` scale them to another robot.

    Raises:
        ConfigError: a field is not an instance of its section's class.
    """

    contact: ContactConfig = field(default_factory=ContactConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    push: PushProtocol = field(default_factory=PushProtocol)
    mujoco: MuJoCoConfig = field(default_factory=MuJoCoConfig)
    physical: PhysicalVerdict = field(default_factory=PhysicalVerdict)
    random: RandomPushes = field(default_factory=RandomPushes)
    calibration: Calibration = field(default_factory=Calibration)

    def __post_init__(self) -> None:
        hints = type_hints(type(self))
        for f in fields(self):
            if not isinstance(getattr(self, f.name), hints[f.name]):
                raise ConfigError(f"Config.{f.name} must be a {hints[f.name].__name__}, "
                                  f"got {type(getattr(self, f.name)).__name__}")


DEFAULT = Config()
