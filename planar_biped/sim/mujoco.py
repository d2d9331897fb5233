"""MuJoCo as an independent physics engine behind the ``Plant`` seam (``docs/engines.md``).

The built-in plant shares the controller's exact model and holds the stance foot glued flat.
This plant does not: it generates a MuJoCo model at run time from the same URDF (every mass,
length and inertia read from it; the feet's boxes from the heel, toe and sole frames that
Pinocchio reads), stands it on a compliant floor with Coulomb friction, and lets the feet
tip, slip and bounce. What the controller then needs, a single-support ``State``, is
*estimated* from MuJoCo's state:

* the stance side from the contact forces: the swing foot has landed when its normal force
  exceeds ``MuJoCoConfig.touchdown_force`` after it has risen ``SimConfig.touchdown_rise``;
* q1 from the absolute pitch of the heavy links (the stance ankle's coordinate is minus the
  stance shank's pitch), so that a tilted foot does not corrupt the pose of the body;
* q1's rates by ``MuJoCoConfig.velocity_estimate``: by default the measured velocities
  projected, in the kinetic-energy metric, onto the controller's model (stance ankle still).
  That projection *is* the impact law (6) when applied to a pre-impact velocity, so through
  a 4 ms soft landing the controller sees the post-impact velocity its model predicts
  instead of a half-finished impact (``StanceProjection``).

Per tick the plant also measures what the rigid model cannot represent (``PlantStep.plant``):
the stance foot's pitch and slip, the swing foot's normal force, the torque clipped by the
actuators' limits, and how far the velocity estimate moved the measured rates. At the end of
each soft landing it reports a ``'landing'`` event with the measured impulse.

Torques are held for the control period (``SimConfig.dt``), over whole MuJoCo steps of
``MuJoCoConfig.timestep``; each actuator saturates at the torque bound of (10). The swing
ankle is a servo that keeps the swing foot flat, as the model's slaved massless foot. A push
acts at the trunk's centre of mass, averaged over each physics step it overlaps, so that its
impulse is exact. The URDF's joint ranges are MuJoCo's joint limits (the knee's stop at 0).

``mujoco`` is imported by this module only: the rest of the package never needs it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
from numba import njit

from ..config import DEFAULT, MuJoCoConfig, SimConfig
from ..errors import ParameterError, RobotModelError, StateError
from ..model.biped import Biped
from ..model.coordinates import NQ1, SIDES, other_side
from ..model.state import State
from ..model.urdf import FOOT_POINTS
from .types import Event, PlantStep, Push, Touchdown

#: MuJoCo's integrators and friction cones by the names ``MuJoCoConfig`` uses.
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
#: The ways of estimating q1's rates (``MuJoCoConfig.velocity_estimate``).
VELOCITY_ESTIMATES = ("projection", "impact_law", "raw")
#: The planar root added on the trunk (the URDF's root is welded to the world otherwise).
ROOT_JOINTS = ("root_x", "root_z", "root_pitch")
#: Names of the per-tick measurements (``PlantStep.plant``, ``SimLog.plant``).
MEASUREMENTS = ("foot_pitch", "slip", "swing_force", "torque_excess", "velocity_correction", "configuration")
#: The state MuJoCo needs to continue exactly (``snapshot``): time, positions, velocities,
#: the constraint solver's warm start, controls and applied forces.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _copy(value: tuple | None) -> tuple | None:
    """A copy of a tuple whose arrays are copied too (the plant's saved state must not alias its live one)."""
    return None if value is None else tuple(x.copy() if isinstance(x, np.ndarray) else x for x in value)


def check_config(config: MuJoCoConfig, dt: float) -> int:
    """Validate ``config`` for a control period ``dt`` [s]; return the physics steps per period.

    Raises:
        ParameterError: an unknown integrator, cone or estimate, a non-positive setting, or a
            control period that is not a whole number of physics steps.
    """
    if config.integrator not in INTEGRATORS:
        raise ParameterError(f"unknown MuJoCo integrator {config.integrator!r}: choose one of {', '.join(INTEGRATORS)}")
    if config.cone not in CONES:
        raise ParameterError(f"unknown friction cone {config.cone!r}: choose one of {', '.join(CONES)}")
    if config.velocity_estimate not in VELOCITY_ESTIMATES:
        raise ParameterError(f"unknown velocity estimate {config.velocity_estimate!r}: choose one of "
                             f"{', '.join(VELOCITY_ESTIMATES)}")
    for name in ("timestep", "foot_mass", "foot_width", "swing_ankle_omega", "settle_speed", "settle_time"):
        value = getattr(config, name)
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"MuJoCoConfig.{name} must be positive, got {value}")
    if not (np.isfinite(config.start_depth) and config.start_depth >= 0):
        raise ParameterError(f"MuJoCoConfig.start_depth must be >= 0, got {config.start_depth}")
    if not (np.isfinite(config.touchdown_force) and config.touchdown_force >= 0):
        raise ParameterError(f"MuJoCoConfig.touchdown_force must be >= 0, got {config.touchdown_force}")
    if len(config.solref) != 2 or len(config.solimp) != 5:
        raise ParameterError(f"MuJoCoConfig.solref needs 2 numbers and solimp 5, got {config.solref} and "
                             f"{config.solimp}")
    substeps = int(round(dt / config.timestep))
    if substeps < 1 or abs(substeps * config.timestep - dt) > 1e-12:
        raise ParameterError(f"the control period {dt} s must be a whole multiple of MuJoCo's timestep "
                             f"{config.timestep} s")
    return substeps


def build_model(biped: Biped, config: MuJoCoConfig = DEFAULT.mujoco) -> mujoco.MjModel:
    """The MuJoCo model of ``biped``, generated from its URDF.

    MuJoCo loads the URDF itself (links, joints, masses, inertias, joint ranges); what a URDF
    cannot say is added here: a planar root on the trunk (slide x, slide z, hinge y: the
    URDF's root is welded to the world), a floor, a box under each foot from heel to toe and
    from the sole up to the ankle (from the frames Pinocchio reads, ``Biped.foot``), sites at
    the sole, heel and toe instead of the URDF's massless frame links, a mass for the
    massless feet (MuJoCo refuses massless moving bodies), one motor per joint, a flat-foot
    servo per ankle (``servo_gains``), and the friction, contact softness, integrator and
    cone of ``config``. Its coordinates are those
    of the trunk-rooted Pinocchio model ``Biped.full``: [x, z, pitch, left hip, knee, ankle,
    right hip, knee, ankle].

    Raises:
        ParameterError: invalid settings.
        RobotModelError: MuJoCo's joints do not match Pinocchio's.
    """
    check_config(config, config.timestep)
    planar_names = {f"{s}_{j}" for s in SIDES for j in ("hip", "knee", "ankle")}
    if biped.massive_feet or set(biped.spec.joint_names()) != planar_names:
        # A 3D URDF reduced by its description (G1) would need the same reduction in MuJoCo.
        raise RobotModelError(f"the MuJoCo plant builds robots whose URDF is planar with the project's joint names and "
                              f"massless feet (biped7); {biped.name} is reduced from its URDF by its description, "
                              "which the MuJoCo plant does not do: use the built-in engine (--engine rigid)")
    spec = mujoco.MjSpec.from_file(str(biped.urdf_path))
    foot = biped.foot
    mu = biped.contact.mu
    solref, solimp = list(config.solref), list(config.solimp)
    half = [0.5 * foot.length, 0.5 * config.foot_width, 0.5 * foot.ankle_height]
    for side in SIDES:
        body = spec.body(f"{side}_foot")
        for point in FOOT_POINTS:
            frame = spec.body(f"{side}_{point}")
            if frame is not None:
                spec.delete(frame)
        for point, x in (("sole", 0.0), ("heel", foot.heel_x), ("toe", foot.toe_x)):
            body.add_site(name=f"{side}_{point}", pos=[x, 0.0, -foot.ankle_height])
        if body.mass <= 0.0:
            # A uniform box's rotational inertia, its mass at the ankle: the foot's rotation
            # stays decoupled from the leg's motion, as the model's slaved foot.
            body.explicitinertial = True
            body.mass = config.foot_mass
            body.ipos = [0.0, 0.0, 0.0]
            body.inertia = np.full(3, config.foot_mass * (foot.length**2 + foot.ankle_height**2) / 12.0)
        body.add_geom(name=f"{side}_foot", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                      pos=[0.5 * (foot.heel_x + foot.toe_x), 0.0, -0.5 * foot.ankle_height],
                      friction=[mu, 0.0, 0.0], solref=solref, solimp=solimp, condim=3,
                      contype=0, conaffinity=1)  # the feet touch the floor, not each other
    trunk = spec.body(biped.full.frames[biped.full.getFrameId("trunk")].name)
    for name, kind, axis in zip(ROOT_JOINTS, (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE,
                                              mujoco.mjtJoint.mjJNT_HINGE), ([1, 0, 0], [0, 0, 1], [0, 1, 0]),
                                strict=True):
        trunk.add_joint(name=name, type=kind, axis=axis)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                            friction=[mu, 0.0, 0.0], solref=solref, solimp=solimp, condim=3,
                            contype=1, conaffinity=0)
    joints = [biped.full.names[i] for i in range(2, biped.full.njoints)]
    for name in joints:
        # The actuators saturate in step(), where the saturation is also measured.
        spec.joint(name).actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=name)
    for group, side in enumerate(SIDES, start=1):
        # The swing foot's servo: torque kp (target - ankle) - kv ankle_rate, its target an
        # activation that ramps at the rate it is given (MuJoCo integrates it, and the
        # damping implicitly, within the physics steps). Off while the foot is the stance
        # foot (its actuator group disabled); gains set below, from the compiled foot.
        spec.add_actuator(name=f"{side}_ankle_servo", trntype=mujoco.mjtTrn.mjTRN_JOINT, target=f"{side}_ankle",
                          dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, group=group)
    spec.option.timestep = config.timestep
    spec.option.integrator = INTEGRATORS[config.integrator]
    spec.option.cone = CONES[config.cone]
    spec.option.gravity = np.asarray(biped.full.gravity.linear, dtype=float)
    model = spec.compile()
    names = [model.joint(i).name for i in range(model.njnt)]
    if names != [*ROOT_JOINTS, *joints] or model.nq != biped.full.nq:
        raise RobotModelError(f"MuJoCo's joints {names} do not match Pinocchio's {joints} after the planar root")
    for side in SIDES:
        kp, kv = servo_gains(model, side, config.swing_ankle_omega)
        servo = model.actuator(f"{side}_ankle_servo").id
        model.actuator_gainprm[servo, 0] = kp
        model.actuator_biasprm[servo, :3] = (0.0, -kp, -kv)
    return model


def servo_gains(model: mujoco.MjModel, side: str, omega: float) -> tuple[float, float]:
    """(kp [N m/rad], kv [N m s/rad]) of a critically damped servo of natural frequency ``omega`` on ``side``'s foot.

    Scaled by the foot's own inertia about its ankle, so that the servo's speed does not
    depend on the foot's mass.
    """
    body = model.body(f"{side}_foot").id
    offset = model.body_ipos[body][[0, 2]]  # the foot's COM from its ankle
    inertia = float(model.body_inertia[body][1] + model.body_mass[body] * offset @ offset)
    return inertia * omega**2, 2.0 * inertia * omega


class StanceProjection:
    """The velocity of the controller's model closest to a measured one: the stance ankle still.

    Minimises the kinetic energy of the difference, (v' - v)^T M (v' - v), subject to the
    stance ankle's (x, z) velocity J v' being zero, over the heavy links' coordinates of the
    trunk-rooted model (its feet are massless): the KKT system

        [M  J^T] [v']   [M v]
        [J   0 ] [nu] = [ 0 ],

    that is v' = v - M^-1 J^T (J M^-1 J^T)^-1 J v. Applied to the velocity just before a
    touchdown, with the landing ankle, this is the impact law (6) (the old stance foot free,
    the impulse a force at the landing ankle); applied to a state the model can represent,
    it changes nothing.

    Args:
        biped: the robot (its trunk-rooted model ``full`` gives M and J).
    """

    def __init__(self, biped: Biped):
        self.full = biped.full
        self.data = biped.full.createData()
        ankles = {self.full.joints[self.full.getJointId(f"{s}_ankle")].idx_v for s in SIDES}
        self.heavy = np.array([i for i in range(self.full.nv) if i not in ankles])
        self.ankle = {s: self.full.getJointId(f"{s}_ankle") for s in SIDES}

    def __call__(self, side: str, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``v`` [m/s, rad/s] projected with ``side``'s ankle held still, at configuration ``q``; ankle rates kept."""
        M = pin.crba(self.full, self.data, q)
        pin.computeJointJacobians(self.full, self.data, q)
        J = pin.getJointJacobian(self.full, self.data, self.ankle[side], pin.LOCAL_WORLD_ALIGNED)
        return project(M, J, v, self.heavy)


@njit(cache=True)
def project(M, J, v, heavy):
    """``StanceProjection``'s KKT solve, from ``pin.crba``'s upper triangle M and the ankle's 6 x nv Jacobian J."""
    n = heavy.shape[0]
    kkt = np.zeros((n + 2, n + 2))
    rhs = np.zeros(n + 2)
    for a in range(n):
        i = heavy[a]
        for b in range(n):
            j = heavy[b]
            kkt[a, b] = M[i, j] if i <= j else M[j, i]
        kkt[a, n], kkt[a, n + 1] = J[0, i], J[2, i]
        kkt[n, a], kkt[n + 1, a] = J[0, i], J[2, i]
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += kkt[a, b] * v[heavy[b]]
        rhs[a] = acc
    sol = np.linalg.solve(kkt, rhs)
    out = v.copy()
    for a in range(n):
        out[heavy[a]] = sol[a]
    return out


@njit(cache=True)
def contact_wrenches(geom, frame, pos, force, floor, feet, sole):
    """Per foot, the floor's wrench on it from MuJoCo's contacts, about the point ``sole``.

    Args:
        geom: (n, 2) geom ids of each contact.
        frame: (n, 9) contact frames, row-major; the first row is the normal, from geom1 to geom2.
        pos: (n, 3) contact points [m].
        force: (n, 3) contact forces in their frames (normal, two tangents) [N]; the force
            acts on geom2, its opposite on geom1.
        floor: the floor's geom id.
        feet: (2,) the feet's geom ids.
        sole: (3,) the point the moments are taken about [m].

    Returns:
        (2, 3): per foot (f_t [N], f_n [N], m_y [N m]) in the world's x-z plane.
    """
    out = np.zeros((2, 3))
    for c in range(geom.shape[0]):
        sign = -1.0 if geom[c, 1] == floor else 1.0
        foot = geom[c, 0] if geom[c, 1] == floor else geom[c, 1]
        k = 0 if foot == feet[0] else 1
        fx = sign * (frame[c, 0] * force[c, 0] + frame[c, 3] * force[c, 1] + frame[c, 6] * force[c, 2])
        fz = sign * (frame[c, 2] * force[c, 0] + frame[c, 5] * force[c, 1] + frame[c, 8] * force[c, 2])
        rx, rz = pos[c, 0] - sole[0], pos[c, 2] - sole[2]
        out[k, 0] += fx
        out[k, 1] += fz
        out[k, 2] += rz * fx - rx * fz
    return out


class MuJoCoPlant:
    """MuJoCo behind the ``Plant`` protocol: a compliant floor, real feet, an estimated state.

    Each control period is a whole number of MuJoCo steps. When nothing can happen inside
    the period (no push starts or ends, no landing is settling, the swing foot cannot reach
    the floor) MuJoCo runs them in one call; otherwise one by one, so that a push's start
    and end and a touchdown are resolved to one physics step.

    Args:
        biped: the robot (its URDF is what MuJoCo loads).
        config: MuJoCo's settings.
        sim: the control period ``dt`` and the touchdown and fall rules.

    Attributes:
        model, data: MuJoCo's model and data.
        dt: the control period [s].
        h: MuJoCo's timestep [s].
        total_mass: the MuJoCo model's mass, feet included [kg].

    Raises:
        ParameterError: invalid settings.
    """

    #: A period runs in one MuJoCo call only if the swing foot stays at least this high [m],
    #: extrapolating twice its last period's descent.
    FLOOR_CLEARANCE = 1e-3

    def __init__(self, biped: Biped, config: MuJoCoConfig = DEFAULT.mujoco, sim: SimConfig = DEFAULT.sim):
        self.substeps = check_config(config, sim.dt)
        self.biped, self.config, self.sim = biped, config, sim
        self.dt, self.h = sim.dt, config.timestep
        self.model = build_model(biped, config)
        self.data = mujoco.MjData(self.model)
        self.projection = StanceProjection(biped)
        m = self.model
        jid = {m.joint(i).name: i for i in range(m.njnt)}
        self.index = {s: {j: int(m.jnt_qposadr[jid[f"{s}_{j}"]]) for j in ("hip", "knee", "ankle")} for s in SIDES}
        self.actuator = {s: {j: m.actuator(f"{s}_{j}").id for j in ("hip", "knee", "ankle")} for s in SIDES}
        self.servo = {s: m.actuator(f"{s}_ankle_servo").id for s in SIDES}
        self.servo_off = {s: 1 << int(m.actuator_group[self.servo[s]]) for s in SIDES}
        self.servo_lag = {s: float(-m.actuator_biasprm[self.servo[s], 2] / m.actuator_gainprm[self.servo[s], 0])
                          for s in SIDES}
        self.foot_geom = {s: m.geom(f"{s}_foot").id for s in SIDES}
        self.floor = m.geom("floor").id
        self.feet = np.array([self.foot_geom[s] for s in SIDES])
        self.elliptic = config.cone == "elliptic"
        self.site = {s: {p: m.site(f"{s}_{p}").id for p in FOOT_POINTS} for s in SIDES}
        self.trunk = m.body(biped.full.frames[biped.full.getFrameId("trunk")].name).id
        self.shank = {s: m.body(f"{s}_shank").id for s in SIDES}
        self.limit = biped.torque_limit
        self.total_mass = float(np.sum(m.body_mass))
        self._state = np.empty(mujoco.mj_stateSize(m, _STATE))
        self._force = np.zeros(6)
        self._velocity = np.zeros(6)
        self._no_force = {s: np.zeros(3) for s in SIDES}
        self.pushes: tuple[Push, ...] = ()

    # -- the Plant protocol ---------------------------------------------------------
    def reset(self, state: State, pushes: Sequence[Push] = ()) -> None:
        """Start at ``state`` at t = 0: the stance sole ``start_depth`` inside the floor, the swing foot flat."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q, v = self.biped.full_state(state.side, state.x_sole, state.q1, state.dq1)
        q[1] -= self.config.start_depth
        d.qpos[:], d.qvel[:] = q, v
        self.pushes = tuple(pushes)
        self.n = 0
        self.side = state.side
        self.x_landed = state.x_sole
        self.fallen = False
        self.settling: tuple | None = None  # a soft landing in progress: (t, impulse, x0, held velocity)
        mujoco.mj_step1(m, d)
        self.swing_low = self.peak = self.low_before = self._lowest(other_side(state.side))
        self.correction = 0.0

    def snapshot(self) -> tuple:
        """The plant's state, for ``sim.loop.run_until`` (pushes are not part of it)."""
        mujoco.mj_getState(self.model, self.data, self._state, _STATE)
        return (self._state.copy(), self.n, self.side, self.x_landed, self.peak, self.low_before, self.fallen,
                _copy(self.settling), self.correction)

    def restore(self, snapshot: tuple, pushes: Sequence[Push] = ()) -> None:
        """Continue from a ``snapshot()``, with ``pushes`` to apply from then on."""
        (state, self.n, self.side, self.x_landed, self.peak, self.low_before, self.fallen, settling,
         self.correction) = snapshot
        self.settling = _copy(settling)
        self.pushes = tuple(pushes)
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_setState(self.model, self.data, state, _STATE)
        mujoco.mj_step1(self.model, self.data)
        self.swing_low = self._lowest(other_side(self.side))

    @property
    def t(self) -> float:
        """The current time [s]."""
        return self.n * self.h

    def step(self, u: np.ndarray, t_end: float) -> PlantStep:
        """Hold ``u`` [N m] from ``self.t`` until ``t_end`` [s], or until the swing foot lands."""
        u = np.asarray(u, dtype=float)
        if u.shape != (NQ1,) or not np.isfinite(u.sum()):
            raise StateError(f"the controller returned invalid torques {u!r} at t = {self.t:.6f} s")
        n_end = int(round(t_end / self.h))
        if n_end <= self.n:
            raise ParameterError(f"t_end = {t_end} s is not after the plant's time {self.t} s")
        m, d = self.model, self.data
        measured = self._measure(float(np.max(np.abs(u) - self.limit)))
        self._hold(np.clip(u, -self.limit, self.limit))
        push0 = self._push(self.t, self.t)
        t_start = self.t
        rise, landing = self.sim.touchdown_rise, self.config.touchdown_force
        descent = max(self.low_before - self.swing_low, 0.0)
        quiet = (self.settling is None and not self._push_changes(t_start, t_end)
                 and (self.peak < rise or self.swing_low - 2.0 * descent > self.FLOOR_CLEARANCE))
        events: list[Event] = []
        wrench = None
        self.low_before = self.swing_low
        while self.n < n_end:
            d.xfrc_applied[self.trunk, 0], d.xfrc_applied[self.trunk, 2] = self._push(self.t, self.t + self.h)
            mujoco.mj_step2(m, d)
            swing = other_side(self.side)
            # The contact forces MuJoCo just solved act from the state before the step; the
            # swing foot's can only be non-zero if it was touching the floor then.
            forces = None
            if wrench is None or self.settling is not None or (self.swing_low <= 0.0 and self.peak >= rise):
                forces = self._foot_forces()
            if wrench is None:
                assert forces is not None
                wrench, measured["swing_force"] = forces[self.side], float(forces[swing][1])
            self.n += 1
            if quiet and self.n < n_end:
                # Nothing can happen before t_end: the rest of the period in one call.
                mujoco.mj_step(m, d, n_end - self.n)
                self.n = n_end
            mujoco.mj_step1(m, d)
            if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                raise StateError(f"MuJoCo's solver diverged at t = {self.t:.4f} s (bad accelerations; "
                                 "try a smaller MuJoCoConfig.timestep or a softer solref)")
            if self.settling is not None and forces is not None:
                events += self._settle(forces[self.side])
            if forces is not None and forces[swing][1] > landing and self.peak >= rise:
                touchdown = self._touchdown(self.t - self.h)
                return PlantStep(self.t, self._estimate(), wrench, push0, touchdown, tuple(events), plant=measured)
            self.swing_low = self._lowest(swing)
            self.peak = max(self.peak, self.swing_low)
        if not self.fallen:
            fall = self._fall_check()
            if fall is not None:
                events.append(fall)
                self.fallen = True
        assert wrench is not None  # the loop ran at least once
        return PlantStep(t_end, self._estimate(), wrench, push0, None, tuple(events), plant=measured)

    # -- actuation --------------------------------------------------------------------
    def _hold(self, u: np.ndarray) -> None:
        """The controller's torques on the massive joints, and the swing ankle's flat-foot servo, for this period.

        The servo's target is the ankle angle that holds the swing foot flat, minus(shank's
        pitch), extrapolated through the period at the shank's current rate and led by the
        servo's damping lag (kv / kp times that rate), so that its torque is
        -kp pitch - kv pitch_rate of the foot's own pitch.
        """
        m, d, a = self.model, self.data, self.actuator
        s, w = self.side, other_side(self.side)
        ctrl, qpos, qvel, iw = d.ctrl, d.qpos, d.qvel, self.index[w]
        ctrl[a[s]["ankle"]], ctrl[a[s]["knee"]], ctrl[a[s]["hip"]] = u[0], u[1], u[2]
        ctrl[a[w]["hip"]], ctrl[a[w]["knee"]], ctrl[a[w]["ankle"]] = u[3], u[4], 0.0
        shank = qpos[2] + qpos[iw["hip"]] + qpos[iw["knee"]]
        rate = qvel[2] + qvel[iw["hip"]] + qvel[iw["knee"]]
        servo = self.servo[w]
        d.act[m.actuator_actadr[servo]] = -shank - self.servo_lag[w] * rate
        ctrl[servo], ctrl[self.servo[s]] = -rate, 0.0
        m.opt.disableactuator = self.servo_off[s]

    def _push(self, t0: float, t1: float) -> np.ndarray:
        """The pushes' force (fx, fz) [N]: at t0 if t1 == t0, else averaged over [t0, t1] (an exact impulse)."""
        total = np.zeros(2)
        for p in self.pushes:
            if t1 == t0:
                if p.start <= t0 < p.end:
                    total += p.vector
            else:
                overlap = min(t1, p.end) - max(t0, p.start)
                if overlap > 0.0:
                    total += p.vector * (overlap / (t1 - t0))
        return total

    def _push_changes(self, t0: float, t1: float) -> bool:
        """Does a push start or end inside (t0, t1)?"""
        return any(t0 < b < t1 for p in self.pushes for b in (p.start, p.end))

    # -- measurements --------------------------------------------------------------------
    def _foot_forces(self) -> dict[str, np.ndarray]:
        """Per foot, the floor's wrench (f_t [N], f_n [N], m_y [N m] about the stance sole) from the last solve."""
        d = self.data
        n = d.ncon
        if n == 0:
            return self._no_force
        contact = d.contact
        if self.elliptic:  # the solver's own variables are the contact-frame forces
            address = contact.efc_address
            force = np.stack([d.efc_force[address], d.efc_force[address + 1], d.efc_force[address + 2]], axis=1)
        else:
            force = np.empty((n, 3))
            for i in range(n):
                mujoco.mj_contactForce(self.model, d, i, self._force)
                force[i] = self._force[:3]
        both = contact_wrenches(contact.geom, contact.frame, contact.pos, force, self.floor, self.feet,
                                d.site_xpos[self.site[self.side]["sole"]])
        return {SIDES[0]: both[0], SIDES[1]: both[1]}

    def _lowest(self, side: str) -> float:
        """Height of the lowest point of ``side``'s sole above the floor [m]."""
        xpos, site = self.data.site_xpos, self.site[side]
        return float(min(xpos[site["heel"]][2], xpos[site["toe"]][2]))

    def _measure(self, excess: float) -> dict[str, Any]:
        """What the plant measures at the start of a hold interval, as the log's rows are (``MEASUREMENTS``)."""
        d, i = self.data, self.index[self.side]
        qpos = d.qpos
        return {"foot_pitch": float(qpos[2] + qpos[i["hip"]] + qpos[i["knee"]] + qpos[i["ankle"]]),
                "slip": float(d.site_xpos[self.site[self.side]["sole"]][0] - self.x_landed),
                "swing_force": 0.0, "torque_excess": max(excess, 0.0), "velocity_correction": self.correction,
                "configuration": qpos.copy()}

    def _fall_check(self) -> Event | None:
        d = self.data
        hip = float(d.xpos[self.trunk][2])
        if hip < self.sim.hip_min_height:
            return Event(self.t, "fall", {"why": f"hip at {hip:.3f} m, below {self.sim.hip_min_height} m"})
        knee = min(float(d.xpos[self.shank[s]][2]) for s in SIDES)
        if knee < 0.0:
            return Event(self.t, "fall", {"why": f"a knee touches the ground (z = {knee:.3f} m)"})
        return None

    # -- touchdowns and the soft landing ----------------------------------------------------
    def _touchdown(self, t_contact: float) -> Touchdown:
        """The swing foot has landed: it becomes the stance foot; a soft landing starts."""
        d = self.data
        old, new = self.side, other_side(self.side)
        x_old = float(d.site_xpos[self.site[old]["sole"]][0])
        x_new = float(d.site_xpos[self.site[new]["sole"]][0])
        self.side = new
        self.x_landed = x_new
        self.swing_low = self.peak = self._lowest(old)
        held = None
        if self.config.velocity_estimate == "impact_law":
            held = self.projection(new, d.qpos.copy(), d.qvel.copy())
        self.settling = (t_contact, np.zeros(2), x_new, held)
        return Touchdown(t_contact, new, x_new - x_old)

    def _settle(self, landing: np.ndarray) -> list[Event]:
        """Integrate the landing foot's impulse; report the landing once its sole has settled."""
        assert self.settling is not None
        t0, impulse, x0, held = self.settling
        impulse += self.h * landing[:2]
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.site[self.side]["sole"],
                                 self._velocity, 0)
        speed = float(np.hypot(self._velocity[3], self._velocity[5]))
        if speed >= self.config.settle_speed and self.t - t0 < self.config.settle_time:
            return []
        self.settling = None
        slide = float(self.data.site_xpos[self.site[self.side]["sole"]][0] - x0)
        ratio = abs(impulse[0]) / impulse[1] if impulse[1] > 0 else float("inf")
        return [Event(self.t, "landing", {"impulse": impulse.copy(), "friction_ratio": float(ratio), "slide": slide,
                                          "duration": self.t - t0, "speed": speed})]

    # -- the state the controller sees ---------------------------------------------------
    def _estimate(self) -> State:
        """The single-support state estimated from MuJoCo's; ``correction`` is the largest change made to the rates."""
        d = self.data
        q, v_raw = d.qpos.copy(), d.qvel.copy()
        mode = self.config.velocity_estimate
        if mode == "projection":
            v = self.projection(self.side, q, v_raw)
        elif mode == "impact_law" and self.settling is not None and self.settling[3] is not None:
            v = self.settling[3]
        else:
            v = v_raw
        i, k = self.index[self.side], self.index[other_side(self.side)]
        q1 = np.array([-(q[2] + q[i["hip"]] + q[i["knee"]]), q[i["knee"]], q[i["hip"]], q[k["hip"]], q[k["knee"]]])
        dq1 = np.array([-(v[2] + v[i["hip"]] + v[i["knee"]]), v[i["knee"]], v[i["hip"]], v[k["hip"]], v[k["knee"]]])
        raw = np.array([-(v_raw[2] + v_raw[i["hip"]] + v_raw[i["knee"]]), v_raw[i["knee"]], v_raw[i["hip"]],
                        v_raw[k["hip"]], v_raw[k["knee"]]])
        self.correction = float(np.max(np.abs(dq1 - raw)))
        # x_sole is where the stance foot landed (its slide since is measured as 'slip').
        return State(self.side, self.x_landed, q1, dq1)
