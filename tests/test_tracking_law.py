"""The tracking law (13)-(14) against its closed form: a critically damped error, from the configuration.

With the reference held on its nominal course (strategy 'none': p = (p1*, t)), computed torque
(13) makes q1_ddot = v exactly, and the PD law (14) with K = omega_n^2, Lambda = 2 omega_n
makes every joint's error e = q1 - q1d obey e'' + 2 omega_n e' + omega_n^2 e = 0. From an
error e0 at rest relative to the reference, e(t) = e0 (1 + omega_n t) exp(-omega_n t): it
decays without ever crossing zero. The expected values use ``omega_n`` from the
configuration only, never the controller's gains.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planar_biped import AdaptiveController, Simulator, State, load_setup
from planar_biped.config import DEFAULT

#: Initial tracking error of each joint [rad]: different sizes and signs.
E0 = np.array([0.01, -0.008, 0.006, -0.01, 0.012])
#: How far the zero-order hold may move the response from the continuous closed form,
#: relative to the largest initial error (measured 8.8e-5 at omega_n = 20 rad/s, 1 kHz).
ZOH_TOL = 1e-3
#: Simulated time [s]: well before the first touchdown (T* = 0.42 s).
DURATION = 0.3


@pytest.mark.parametrize("omega_n", [DEFAULT.control.omega_n, 35.0])
def test_each_joint_error_is_critically_damped(omega_n):
    biped, family = load_setup()
    control = replace(DEFAULT.control, omega_n=omega_n)
    controller = AdaptiveController(biped, family, "none", control, DEFAULT.sim.dt)
    q0, dq0 = family.initial_state()
    log = Simulator(biped, controller).run(State("left", 0.0, q0 + E0, dq0), DURATION)
    assert not log.touchdowns()
    error = log.q1 - family.positions_along(log.controller["p"])
    t = log.t[:, None]
    expected = E0 * (1.0 + omega_n * t) * np.exp(-omega_n * t)
    scale = np.max(np.abs(E0))
    np.testing.assert_allclose(error, expected, rtol=0, atol=ZOH_TOL * scale)
    # No overshoot: the error keeps its initial sign (up to the hold's residual) and decays.
    assert np.max(-error * np.sign(E0)) < ZOH_TOL * scale
    assert np.all(np.abs(error[-1]) < 0.05 * np.abs(E0))
