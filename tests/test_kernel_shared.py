"""Missions and environments fly one closed-loop step (asvsim.control.step).

The same vessel, control gains, disturbance tables (wind, waves, current) and initial state,
stepped by the mission kernel (guidance -> control -> dynamics, recorded) and by the
environments' control-period function fed the set-points the mission's guidance chose, must
follow the same trajectory bit for bit.
"""

import numpy as np

from asvsim.control.laws import NK
from asvsim.envs.dynamics import DisturbanceBatch, advance_period, vessel_rows
from asvsim.guidance.laws import G_SPEED, NS, S_DONE, S_K, S_LE, S_LN, S_PE, S_PN, S_PSI_D
from asvsim.mission.kernel import NR, R_CMD_P, R_CMD_S, run_closed_loop
from asvsim.vessel.disturbances import Environment
from asvsim.vessel.layout import NX, X_PSI, X_U

ROUGH = Environment(
    current_speed_mps=0.3,
    current_direction_rad=1.0,
    current_variation=0.3,
    wind_speed_mps=7.0,
    gust_intensity=0.3,
    wave_height_m=0.4,
    wave_period_s=2.5,
)
WAYPOINTS = np.array([[0.0, 0.0], [60.0, 10.0], [70.0, 70.0], [0.0, 80.0]])


class Pair:
    """One craft twice: the mission kernel's arrays (batch of one) and an environment row."""

    def __init__(self, dt, control=None):
        pv, cp, gp, vessel, co = vessel_rows("kriso", control=control, speed_mps=1.6)
        dist = DisturbanceBatch(1, ROUGH, vessel, co)
        dist.draw(0, np.random.default_rng(21))
        self.dt = dt
        self.x = np.zeros((1, NX))
        self.x[0, X_PSI], self.x[0, X_U] = 0.3, 0.5
        self.pv, self.cp, self.gp = pv[None], cp[None], gp[None]
        self.cs = np.zeros((1, NK))
        self.gs = np.zeros((1, NS))
        self.gs[0, S_K] = 1.0
        self.gs[0, [S_PN, S_PE, S_LN, S_LE]] = 0.0
        self.wp, self.n_wp = WAYPOINTS[None].copy(), np.array([len(WAYPOINTS)])
        self.sc, self.waves, self.gusts, self.current = dist.sc, dist.waves, dist.gusts, dist.current
        self.rec, self.n_rec = np.zeros((1, 1, NR)), np.zeros(1, np.int64)
        # the environment row: same state and tables, its own controller state and scratch
        self.ex, self.ecs = self.x.copy(), self.cs.copy()
        self.k4, self.tmp = np.empty((4, NX)), np.empty(NX)

    def mission(self, step, n_steps=1):
        """``n_steps`` mission steps from ``step`` (not frozen when done: it then drifts)."""
        self.n_rec[:] = 0
        run_closed_loop(
            self.x, self.pv, self.gs, self.gp, self.cp, self.cs, self.wp, self.n_wp, self.sc,
            self.waves, self.gusts, self.current, np.zeros((1, 6)), False, step, self.dt, n_steps,
            1, self.rec, self.n_rec, False,
        )  # fmt: skip

    def env_period(self, t0, n_sub, use_ctrl, psi_d=0.0, u_d=0.0):
        """One environment control period of ``n_sub`` steps (commands zero when not controlled)."""
        return advance_period(
            self.ex[0], self.pv[0], self.cp[0], self.ecs[0], self.sc[0], self.waves[0], self.gusts[0],
            self.current[0], t0, self.dt, n_sub, use_ctrl, psi_d, u_d, 0.0, 0.0, self.k4, self.tmp,
        )  # fmt: skip


def _fly(pair, n_steps):
    """Step the mission and the environment side by side for ``n_steps`` steps (one-step
    periods, the set-points of the mission's guidance); returns the step where the plan ended."""
    for step in range(n_steps):
        pair.mission(step)
        if pair.gs[0, S_DONE] > 0.0:
            return step
        assert pair.n_rec[0] == 1
        pair.env_period(step * pair.dt, 1, True, pair.gs[0, S_PSI_D], pair.gp[0, G_SPEED])
        np.testing.assert_array_equal(pair.ex, pair.x, err_msg=f"state after step {step}")
        np.testing.assert_array_equal(pair.ecs, pair.cs, err_msg=f"speed integral after step {step}")
    return n_steps


def test_mission_step_and_env_period_fly_the_same_trajectory():
    pair = Pair(0.05)
    ended = _fly(pair, 20_000)
    assert ended > 1_000, "the plan should take a while"
    assert ended < 20_000, "the mission should complete the plan"
    assert np.all(np.isfinite(pair.x))


def test_uncontrolled_periods_are_the_mission_drifting_after_its_plan():
    """Past its last waypoint a mission vessel (not frozen) drifts with zero commands: the
    environment's direct-command periods of several steps give the same state. dt = 1/16 s,
    so a period's step times t0 + j dt equal the mission's step * dt exactly."""
    pair = Pair(0.0625)
    ended = _fly(pair, 20_000)
    assert ended < 20_000
    pair.mission(ended + 1, 1)  # the env row is one step behind: catch it up with a step of its own
    pair.env_period(ended * pair.dt, 1, False)
    pair.env_period((ended + 1) * pair.dt, 1, False)
    np.testing.assert_array_equal(pair.ex, pair.x)
    step, n_sub = ended + 2, 4
    for _ in range(100):
        pair.mission(step, n_sub)
        assert pair.rec[0, 0, R_CMD_P] == pair.rec[0, 0, R_CMD_S] == 0.0
        t1 = pair.env_period(step * pair.dt, n_sub, False)
        step += n_sub
        assert t1 == step * pair.dt
        np.testing.assert_array_equal(pair.ex, pair.x)
