"""The stance model's planar dynamics as numba kernels, generated at run time from its Pinocchio tree.

The built-in simulator needs, every control period, four forward-dynamics stages of RK4,
the simulated contact wrench (8) and the heights of the swing sole, the hip and the knees.
Through Pinocchio's Python binding each of these is a call of about a microsecond plus the
numpy glue between them, which made the simulator cost several times its arithmetic.
``CompiledStance`` reads the stance model's own parameters once (``planar.PlanarElements``:
the parents, joint placements, inertias and gravity of ``StanceModel.floating``, the frames
of the trunk's centre of mass, the swing ankle, the hip and the knees) into arrays, and
``plant_step`` does all of one period in one compiled call. Nothing here is a second copy
of the robot: change the URDF and these arrays change with it. The tests check every kernel
against ``pin.rnea``, ``pin.crba`` and ``pin.aba`` / ``StanceModel.accelerations`` to 1e-9.

The algorithms are the planar ones of ``casadi_twin`` (point velocities and accelerations,
forces and moments about each joint's origin, world axes), in plain loops:

* ``rnea``: recursive Newton-Euler, gravity as an upward acceleration of the world;
* ``crba_joints``: the composite-rigid-body algorithm in world coordinates,
  M_ij = s_i . (I^c_i s_j) for j an ancestor of i, with the planar motion subspace
  s = (1, -z_o, x_o) of a revolute joint at o (the velocity it gives the point at the
  world's origin) and s = (0, e_x, e_z) of a prismatic one along e;
* ``accelerations``: M q'' = tau - rnea(q, q', 0) by Cholesky on the joints (the base, the
  still stance foot, is at rest), and with a massive swing foot the slaved ankle's
  constraint torque exactly as ``StanceModel.accelerations`` computes it.

Coordinates are the stance model's signed ones, q' = STANCE_SIGN * q1, like ``pin.aba`` on
``StanceModel.fixed``; ``plant_step`` also returns q1 and its rates in URDF signs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import RobotModelError
from .coordinates import NQ1, STANCE_SIGN
from .planar import PlanarElements
from .stance import StanceModel

#: Elementary joint kinds, as the kernels number them.
PX, PZ, RY = 0, 1, 2
_KIND_CODE = {"PX": PX, "PZ": PZ, "RY": RY}
# Columns of ``CompiledStance.tree``.
_KIND, _PARENT, _IV = range(3)
# Columns of ``CompiledStance.geometry``: placement (x, z, angle), then the body hanging there.
_PX, _PZ, _ANGLE, _MASS, _LX, _LZ, _INERTIA = range(7)
# Entries of ``CompiledStance.meta``.
_NB, _NJ, _TRUNK, _ANKLE, _HIP, _STANCE_KNEE, _SWING_KNEE = range(7)
# Entries of ``CompiledStance.consts``; the swing-ankle row follows them.
_GX, _GZ, _TRUNK_X, _TRUNK_Z, _ANKLE_X, _ANKLE_Z, _ANKLE_HEIGHT, _ROW = range(8)
# Columns of the per-element workspace: the frame (angle, origin, cos, sin), the velocity and
# acceleration of the origin's point, the force and moment transmitted, the composite inertia.
_TH, _X, _Z, _C, _S, _W, _AL, _VX, _VZ, _AX, _AZ, _FX, _FZ, _MY, _CM, _CMX, _CMZ, _CJ, _NWS = range(19)
# Rows of the per-coordinate workspace.
_Q, _V, _A, _TAU, _RHS, _SOL, _E, _NVEC = range(8)


class CompiledStance:
    """One stance model's parameters as arrays, and its workspaces, for the kernels of this module.

    Args:
        stance: the Pinocchio stance model (its ``floating`` tree is read).

    Attributes:
        tree: (n, 3) ints per elementary joint: kind (``PX``/``PZ``/``RY``), parent's index
            (-1: the world), velocity index.
        geometry: (n, 7) per elementary joint: its placement (x [m], z [m], angle [rad]) in
            its parent's frame, then the body hanging from it: mass [kg], centre of mass
            (x, z) in the joint's frame [m], inertia about y at the centre of mass [kg m^2].
        meta: ints: base coordinates nb, joints nj (5, or 6 with a massive swing foot), then
            the elementary indices of the trunk, the swing ankle's, the hip and the two knees.
        consts: gravity (x, z) [m/s^2], the trunk's centre of mass and the swing ankle in their
            elements' frames (x, z) [m], the sole below the ankle [m], then the swing-ankle row
            (``StanceModel.swing_row``).
        nb, nj, nv: base coordinates, joints, nb + nj.
        ws, vecs, mats: workspaces (per element, per coordinate, two nj x nj matrices); the
            kernels overwrite them, so one ``CompiledStance`` serves one caller at a time.

    Raises:
        RobotModelError: a stance model these kernels cannot represent.
    """

    def __init__(self, stance: StanceModel):
        tree = PlanarElements(stance.floating)
        model = stance.floating
        n = len(tree.elements)
        self.tree = np.array([(_KIND_CODE[e.kind], e.parent, e.iv) for e in tree.elements], dtype=np.int64)
        self.geometry = np.zeros((n, 7))
        for i, e in enumerate(tree.elements):
            self.geometry[i, :3] = (e.placement.x, e.placement.z, e.placement.angle)
            if e.body:
                inertia = model.inertias[e.body]
                self.geometry[i, 3:] = (inertia.mass, inertia.lever[0], inertia.lever[2], inertia.inertia[1, 1])
        self.nj, self.nv = stance.nj, model.nv
        self.nb = model.nv - stance.nj
        joints = [e for e in tree.elements if e.iv >= self.nb]
        if (any(e.kind != "RY" for e in joints) or [e.iv for e in joints] != list(range(self.nb, model.nv))
                or len(tree.elements) != model.nv):
            raise RobotModelError("the compiled stance dynamics need one elementary joint per coordinate and "
                                  "revolute joints about y after the base, in velocity order")
        (trunk, trunk_at), (ankle, ankle_at) = tree.frame("trunk_com"), tree.frame("swing_ankle")
        self.meta = np.array([self.nb, self.nj, trunk, ankle, *(tree.joint_end[j] for j in (
            stance.hip_joint, stance.stance_knee_joint, stance.swing_knee_joint))], dtype=np.int64)
        self.consts = np.array([*tree.gravity, trunk_at.x, trunk_at.z, ankle_at.x, ankle_at.z,
                                stance.foot.ankle_height, *stance.swing_row], dtype=float)
        self.ws = np.zeros((n, _NWS))
        self.vecs = np.zeros((_NVEC, self.nv))
        self.mats = np.zeros((2, self.nj, self.nj))

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``pin.rnea`` on ``StanceModel.floating``: generalised forces (nv,) [N, N m] at (q, v, a)."""
        self._frames(q)
        out = np.empty(self.nv)
        rnea(self.tree, self.geometry, self.consts, self.ws, v, a, out)
        return out

    def crba(self, q: np.ndarray) -> np.ndarray:
        """The joints' block of ``pin.crba`` on ``StanceModel.floating`` at q, symmetric (nj, nj) [kg m^2]."""
        self._frames(q)
        M = np.empty((self.nj, self.nj))
        crba_joints(self.tree, self.geometry, self.nb, self.ws, M)
        return M

    def crba_columns(self, q: np.ndarray) -> np.ndarray:
        """The joints' columns of ``pin.crba`` on ``StanceModel.floating`` at q (nv, nj) [kg m^2]."""
        self._frames(q)
        M = np.zeros((self.nv, self.nv))
        crba_columns(self.tree, self.geometry, self.nb, self.ws, M)
        return M[:, self.nb:]

    def accelerations(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                      push: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """``StanceModel.accelerations`` (signed q'_1..5, their rates, nj torques), a push (fx, fz) [N] added."""
        f = np.zeros(2) if push is None else np.asarray(push, dtype=float)
        a = np.empty(NQ1)
        ankle = accelerations(self.tree, self.geometry, self.meta, self.consts, self.ws, self.vecs, self.mats,
                              q, v, tau, f[0], f[1], push is not None, a)
        return a, ankle

    def _frames(self, q: np.ndarray) -> None:
        frames(self.tree, self.geometry, np.asarray(q, dtype=float), self.ws)


@njit(cache=True)
def frames(tree, geometry, q, ws):
    """World angle [rad], origin (x, z) [m], cos and sin of every elementary joint's frame at q, into ``ws``."""
    n = tree.shape[0]
    for i in range(n):
        p = tree[i, _PARENT]
        if p < 0:
            t0, x0, z0, c, s = 0.0, 0.0, 0.0, 1.0, 0.0
        else:
            t0, x0, z0, c, s = ws[p, _TH], ws[p, _X], ws[p, _Z], ws[p, _C], ws[p, _S]
        px, pz = geometry[i, _PX], geometry[i, _PZ]
        xi = x0 + c * px + s * pz
        zi = z0 - s * px + c * pz
        ti = t0 + geometry[i, _ANGLE]
        if geometry[i, _ANGLE] != 0.0:
            c, s = np.cos(ti), np.sin(ti)
        qi = q[tree[i, _IV]]
        kind = tree[i, _KIND]
        if kind == RY:
            if qi != 0.0:
                ti += qi
                c, s = np.cos(ti), np.sin(ti)
        elif kind == PX:
            xi += c * qi
            zi -= s * qi
        else:
            xi += s * qi
            zi += c * qi
        ws[i, _TH], ws[i, _X], ws[i, _Z], ws[i, _C], ws[i, _S] = ti, xi, zi, c, s


@njit(cache=True)
def _axis(kind, c, s):
    """World unit axis (x, z) of a prismatic joint whose frame has (cos, sin) (c, s)."""
    return (c, -s) if kind == PX else (s, c)


@njit(cache=True)
def rnea(tree, geometry, consts, ws, v, a, tau):
    """Generalised forces tau = M a + C v + g [N, N m] (``pin.rnea``) at the frames ``frames`` left in ``ws``."""
    n = tree.shape[0]
    for i in range(n):
        p = tree[i, _PARENT]
        if p < 0:
            # Gravity as an upward acceleration of the world.
            w0, al0, vx0, vz0, ax0, az0 = 0.0, 0.0, 0.0, 0.0, -consts[_GX], -consts[_GZ]
            x0, z0 = 0.0, 0.0
        else:
            w0, al0, vx0, vz0, ax0, az0 = ws[p, _W], ws[p, _AL], ws[p, _VX], ws[p, _VZ], ws[p, _AX], ws[p, _AZ]
            x0, z0 = ws[p, _X], ws[p, _Z]
        rx, rz = ws[i, _X] - x0, ws[i, _Z] - z0
        # The parent body's point at this origin: v + w x r, a + al x r + w x (w x r).
        wx, wz = w0 * rz, -w0 * rx
        vxi, vzi = vx0 + wx, vz0 + wz
        axi = ax0 + al0 * rz + w0 * wz
        azi = az0 - al0 * rx - w0 * wx
        k = tree[i, _IV]
        qd, qdd = v[k], a[k]
        if tree[i, _KIND] == RY:
            ws[i, _W], ws[i, _AL] = w0 + qd, al0 + qdd
        else:
            ex, ez = _axis(tree[i, _KIND], ws[i, _C], ws[i, _S])
            vxi += qd * ex
            vzi += qd * ez
            # Coriolis: 2 w x v_rel.
            axi += qdd * ex + 2.0 * w0 * (qd * ez)
            azi += qdd * ez - 2.0 * w0 * (qd * ex)
            ws[i, _W], ws[i, _AL] = w0, al0
        ws[i, _VX], ws[i, _VZ], ws[i, _AX], ws[i, _AZ] = vxi, vzi, axi, azi
        ws[i, _FX] = ws[i, _FZ] = ws[i, _MY] = 0.0
    for i in range(n - 1, -1, -1):
        m = geometry[i, _MASS]
        if m != 0.0 or geometry[i, _INERTIA] != 0.0:
            c, s = ws[i, _C], ws[i, _S]
            lx, lz = geometry[i, _LX], geometry[i, _LZ]
            cx, cz = c * lx + s * lz, -s * lx + c * lz
            wi, ali = ws[i, _W], ws[i, _AL]
            acx = ws[i, _AX] + ali * cz - wi * wi * cx
            acz = ws[i, _AZ] - ali * cx - wi * wi * cz
            Fx, Fz = m * acx, m * acz
            ws[i, _FX] += Fx
            ws[i, _FZ] += Fz
            ws[i, _MY] += geometry[i, _INERTIA] * ali + cz * Fx - cx * Fz
        p = tree[i, _PARENT]
        if p >= 0:
            fx, fz = ws[i, _FX], ws[i, _FZ]
            ws[p, _FX] += fx
            ws[p, _FZ] += fz
            ws[p, _MY] += ws[i, _MY] + (ws[i, _Z] - ws[p, _Z]) * fx - (ws[i, _X] - ws[p, _X]) * fz
    for i in range(n):
        if tree[i, _KIND] == RY:
            tau[tree[i, _IV]] = ws[i, _MY]
        else:
            ex, ez = _axis(tree[i, _KIND], ws[i, _C], ws[i, _S])
            tau[tree[i, _IV]] = ws[i, _FX] * ex + ws[i, _FZ] * ez


@njit(cache=True)
def crba_joints(tree, geometry, nb, ws, M):
    """The joints' block M[nb:, nb:] of the mass matrix [kg m^2] (``pin.crba``, symmetric) into ``M``, at ``frames``."""
    _crba(tree, geometry, nb, ws, M, False)


@njit(cache=True)
def crba_columns(tree, geometry, nb, ws, M):
    """The joints' columns M[:, nb:] of the mass matrix (nv, nv) [kg m^2] into ``M``, at ``frames``.

    The joints' block symmetric, the base's rows above it filled, as ``pin.crba`` fills its
    upper triangle (the base's own block M[:nb, :nb] is left as it was: the controller's
    affine maps (7)-(8) never read it, the base being at rest).
    """
    _crba(tree, geometry, nb, ws, M, True)


@njit(cache=True)
def _crba(tree, geometry, nb, ws, M, full):
    """``crba_joints`` into ``M`` (nj, nj), or with ``full`` into the joints' columns of ``M`` (nv, nv)."""
    n = tree.shape[0]
    off = 0 if full else nb
    # Composite inertias about the world's origin: mass, first moment (x, z), rotational inertia.
    for i in range(n):
        ws[i, _CM] = ws[i, _CMX] = ws[i, _CMZ] = ws[i, _CJ] = 0.0
    for i in range(n - 1, -1, -1):
        m = geometry[i, _MASS]
        if m != 0.0 or geometry[i, _INERTIA] != 0.0:
            c, s = ws[i, _C], ws[i, _S]
            lx, lz = geometry[i, _LX], geometry[i, _LZ]
            wx = ws[i, _X] + c * lx + s * lz
            wz = ws[i, _Z] - s * lx + c * lz
            ws[i, _CM] += m
            ws[i, _CMX] += m * wx
            ws[i, _CMZ] += m * wz
            ws[i, _CJ] += geometry[i, _INERTIA] + m * (wx * wx + wz * wz)
        p = tree[i, _PARENT]
        if p >= 0:
            ws[p, _CM] += ws[i, _CM]
            ws[p, _CMX] += ws[i, _CMX]
            ws[p, _CMZ] += ws[i, _CMZ]
            ws[p, _CJ] += ws[i, _CJ]
    for i in range(n):
        if tree[i, _IV] < nb:
            continue
        # s_i = (1, -z, x), a revolute joint's (CompiledStance checks that joints are).
        s1, s2 = -ws[i, _Z], ws[i, _X]
        # I^c_i s_i: the momentum (x, z), then the moment about the world's origin.
        cm, cmx, cmz = ws[i, _CM], ws[i, _CMX], ws[i, _CMZ]
        px = cm * s1 + cmz
        pz = cm * s2 - cmx
        L = ws[i, _CJ] + cmz * s1 - cmx * s2
        j = i
        while j >= 0 and tree[j, _IV] >= nb:
            value = L - ws[j, _Z] * px + ws[j, _X] * pz
            M[tree[i, _IV] - off, tree[j, _IV] - off] = value
            M[tree[j, _IV] - off, tree[i, _IV] - off] = value
            j = tree[j, _PARENT]
        if full:
            # The base's rows of this joint's column: s_j . (I^c_i s_i) for the base's own
            # elementary joints, ancestors of every joint.
            while j >= 0:
                if tree[j, _KIND] == RY:
                    value = L - ws[j, _Z] * px + ws[j, _X] * pz
                else:
                    ex, ez = _axis(tree[j, _KIND], ws[j, _C], ws[j, _S])
                    value = ex * px + ez * pz
                M[tree[j, _IV], tree[i, _IV]] = value
                j = tree[j, _PARENT]


@njit(cache=True)
def cholesky_solve(M, b, L, out):
    """Solve M out = b, M symmetric positive definite, by a plain Cholesky factor L (a workspace)."""
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def _fill(meta, consts, q5, out):
    """The floating model's coordinates [base at rest (nb); q'] from the signed five q'_1..5, into ``out``."""
    nb, nj = meta[_NB], meta[_NJ]
    for i in range(nb):
        out[i] = 0.0
    for i in range(NQ1):
        out[nb + i] = q5[i]
    if nj > NQ1:
        s = 0.0
        for i in range(NQ1):
            s += consts[_ROW + i] * q5[i]
        out[nb + NQ1] = s


@njit(cache=True)
def _push_force(tree, meta, consts, ws, fx, fz, out):
    """Adds J^T F [N, N m] of a force (fx, fz) [N] at the trunk's centre of mass to ``out`` (every coordinate)."""
    e = meta[_TRUNK]
    c, s = ws[e, _C], ws[e, _S]
    px = ws[e, _X] + c * consts[_TRUNK_X] + s * consts[_TRUNK_Z]
    pz = ws[e, _Z] - s * consts[_TRUNK_X] + c * consts[_TRUNK_Z]
    j = e
    while j >= 0:
        if tree[j, _KIND] == RY:
            out[tree[j, _IV]] += (pz - ws[j, _Z]) * fx - (px - ws[j, _X]) * fz
        else:
            ex, ez = _axis(tree[j, _KIND], ws[j, _C], ws[j, _S])
            out[tree[j, _IV]] += ex * fx + ez * fz
        j = tree[j, _PARENT]


@njit(cache=True)
def accelerations(tree, geometry, meta, consts, ws, vecs, mats, q5, v5, tau, fx, fz, pushed, out):
    """Signed accelerations q'_1..5 [rad/s^2] into ``out``; returns the swing ankle's torque [N m].

    ``StanceModel.accelerations`` with a push (fx, fz) [N] at the trunk's centre of mass
    when ``pushed``: M q'' = tau - rnea(q, q', 0) + J^T F on the joints, and with a massive
    swing foot the ankle's constraint torque tau_a: a = a0 + tau_a M^-1 e_6 with
    a_6 = swing_row @ a_1..5.

    Args:
        tree: ``CompiledStance.tree``.
        geometry: ``CompiledStance.geometry``.
        meta: ``CompiledStance.meta``.
        consts: ``CompiledStance.consts``.
        ws: ``CompiledStance.ws`` (overwritten).
        vecs: ``CompiledStance.vecs`` (overwritten).
        mats: ``CompiledStance.mats`` (overwritten).
        q5: signed positions q'_1..5 [rad].
        v5: their rates [rad/s].
        tau: joint torques (nj,) in the model's signs [N m] (a massive foot's ankle: external,
            on top of the constraint's).
        fx: the push's x component [N].
        fz: the push's z component [N].
        pushed: whether it acts.
        out: (5,) receives the accelerations.
    """
    nb, nj = meta[_NB], meta[_NJ]
    _fill(meta, consts, q5, vecs[_Q])
    _fill(meta, consts, v5, vecs[_V])
    frames(tree, geometry, vecs[_Q], ws)
    a0 = vecs[_A]
    a0[:] = 0.0
    bias = vecs[_TAU]
    rnea(tree, geometry, consts, ws, vecs[_V], a0, bias)
    M = mats[0]
    crba_joints(tree, geometry, nb, ws, M)
    rhs = vecs[_RHS]
    for i in range(nj):
        rhs[i] = tau[i] - bias[nb + i]
    if pushed:
        force = vecs[_E]
        force[:] = 0.0
        _push_force(tree, meta, consts, ws, fx, fz, force)
        for i in range(nj):
            rhs[i] += force[nb + i]
    sol = vecs[_SOL]
    cholesky_solve(M, rhs, mats[1], sol)
    if nj == NQ1:
        for i in range(NQ1):
            out[i] = sol[i]
        return 0.0
    e6 = vecs[_E]
    e6[:] = 0.0
    e6[nj - 1] = 1.0
    b = vecs[_A]
    cholesky_solve(M, e6, mats[1], b)
    ra, rb = 0.0, 0.0
    for i in range(NQ1):
        ra += consts[_ROW + i] * sol[i]
        rb += consts[_ROW + i] * b[i]
    tau_a = (ra - sol[nj - 1]) / (b[nj - 1] - rb)
    for i in range(NQ1):
        out[i] = sol[i] + tau_a * b[i]
    return tau_a + tau[nj - 1]


@njit(cache=True)
def plant_step(tree, geometry, meta, consts, ws, vecs, mats, q1, dq1, u, hs, pushes, push0, wrench_too, q_out, v_out,
               wrench):
    """One hold interval of the built-in plant: RK4 over its pieces, the wrench at its start, heights at its end.

    Args:
        tree: ``CompiledStance.tree``.
        geometry: ``CompiledStance.geometry``.
        meta: ``CompiledStance.meta``.
        consts: ``CompiledStance.consts``.
        ws: ``CompiledStance.ws`` (overwritten).
        vecs: ``CompiledStance.vecs`` (overwritten).
        mats: ``CompiledStance.mats`` (overwritten).
        q1: joint angles at the start, URDF signs [rad].
        dq1: their rates [rad/s].
        u: the five torques of q1 held over the interval, URDF signs [N m].
        hs: (k,) the pieces of the interval, split where pushes start or end [s].
        pushes: (k, 3) over each piece, the push (fx, fz) [N] and 1.0 if it acts (else 0.0).
        push0: (3,) likewise at the interval's start, for the wrench.
        wrench_too: compute the wrench (False: only the motion and the heights, for root finding).
        q_out: (5,) receives q1 at the end, URDF signs [rad].
        v_out: (5,) receives dq1 at the end [rad/s].
        wrench: (3,) receives the wrench (f_t [N], f_n [N], m_y [N m]) at the start, push
            included (zeros unless ``wrench_too``).

    Returns:
        (the swing ankle's torque at the start [N m] (0 for a massless foot, or without
        ``wrench_too``); the swing sole's, the hip's and the lower knee's heights at the end [m];
        whether u is finite).
    """
    nb, nj = meta[_NB], meta[_NJ]
    finite = True
    tau = np.zeros(nj)
    q = np.empty(NQ1)
    v = np.empty(NQ1)
    for i in range(NQ1):
        tau[i] = STANCE_SIGN[i] * u[i]
        finite = finite and np.isfinite(u[i])
        q[i] = STANCE_SIGN[i] * q1[i]
        v[i] = STANCE_SIGN[i] * dq1[i]
    qs, vs = q.copy(), v.copy()
    first = np.empty(NQ1)
    k1, k2, k3, k4 = np.empty(NQ1), np.empty(NQ1), np.empty(NQ1), np.empty(NQ1)
    q2, v2, q3, v3, q4, v4 = np.empty(NQ1), np.empty(NQ1), np.empty(NQ1), np.empty(NQ1), np.empty(NQ1), np.empty(NQ1)
    for k in range(hs.shape[0]):
        h = hs[k]
        fx, fz, on = pushes[k, 0], pushes[k, 1], pushes[k, 2] != 0.0
        c = 0.5 * h
        # The RK4 of rigid.rk4_stage / rk4_combine, operation for operation.
        accelerations(tree, geometry, meta, consts, ws, vecs, mats, qs, vs, tau, fx, fz, on, k1)
        if k == 0:
            first[:] = k1
        for i in range(NQ1):
            q2[i] = qs[i] + c * vs[i]
            v2[i] = vs[i] + c * k1[i]
        accelerations(tree, geometry, meta, consts, ws, vecs, mats, q2, v2, tau, fx, fz, on, k2)
        for i in range(NQ1):
            q3[i] = qs[i] + c * v2[i]
            v3[i] = vs[i] + c * k2[i]
        accelerations(tree, geometry, meta, consts, ws, vecs, mats, q3, v3, tau, fx, fz, on, k3)
        for i in range(NQ1):
            q4[i] = qs[i] + h * v3[i]
            v4[i] = vs[i] + h * k3[i]
        accelerations(tree, geometry, meta, consts, ws, vecs, mats, q4, v4, tau, fx, fz, on, k4)
        w = h / 6.0
        for i in range(NQ1):
            qs[i] = qs[i] + w * (vs[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
            vs[i] = vs[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    wrench[:] = 0.0
    ankle = 0.0
    if wrench_too:
        _fill(meta, consts, q, vecs[_Q])
        _fill(meta, consts, v, vecs[_V])
        _fill(meta, consts, first, vecs[_A])
        frames(tree, geometry, vecs[_Q], ws)
        full = vecs[_TAU]
        rnea(tree, geometry, consts, ws, vecs[_V], vecs[_A], full)
        if push0[2] != 0.0:
            force = vecs[_E]
            force[:] = 0.0
            _push_force(tree, meta, consts, ws, push0[0], push0[1], force)
            for i in range(nb + nj):
                full[i] -= force[i]
        wrench[0], wrench[1], wrench[2] = full[0], full[1], full[2]
        if nj > NQ1:
            ankle = full[nb + nj - 1]
    _fill(meta, consts, qs, vecs[_Q])
    frames(tree, geometry, vecs[_Q], ws)
    e = meta[_ANKLE]
    sole = ws[e, _Z] - ws[e, _S] * consts[_ANKLE_X] + ws[e, _C] * consts[_ANKLE_Z] - consts[_ANKLE_HEIGHT]
    hip = ws[meta[_HIP], _Z]
    knee = min(ws[meta[_STANCE_KNEE], _Z], ws[meta[_SWING_KNEE], _Z])
    for i in range(NQ1):
        q_out[i] = STANCE_SIGN[i] * qs[i]
        v_out[i] = STANCE_SIGN[i] * vs[i]
    return ankle, sole, hip, knee, finite
