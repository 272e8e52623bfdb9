import mujoco
import numpy as np
import pytest

from mjav.energy import WheelEnergyMeter
from mjav.mjcf.build import build_model
from mjav.robot.base import RobotConfig
from mjav.robot.controller import WheelController
from mjav.scenes.navgrid import NavGrid


@pytest.fixture(scope="module")
def room(two_rooms):
    grid = NavGrid.build(two_rooms, use_cache=False)
    model = build_model(two_rooms, grid)
    return model, grid


def _robot(room, x, y, yaw):
    model, _ = room
    data = mujoco.MjData(model)
    ctrl = WheelController(model, RobotConfig())
    ctrl.set_pose(data, x, y, yaw)
    return data, ctrl


def test_forward_lands_within_tolerance(room):
    data, ctrl = _robot(room, 1.0, 1.5, 0.0)
    res = ctrl.execute(data, 0.5, 0.0)
    x, y, yaw = ctrl.pose(data)
    assert x == pytest.approx(1.5, abs=0.02) and y == pytest.approx(1.5, abs=0.01)
    assert abs(yaw) < np.deg2rad(1)
    assert not res.blocked and not res.collided
    assert res.displacement == pytest.approx(0.5, abs=0.02)
    assert res.wheel_mech_energy > 0


def test_turns_accumulate_without_drift(room):
    data, ctrl = _robot(room, 1.5, 2.0, 0.0)
    for _ in range(9):
        res = ctrl.execute(data, 0.0, np.deg2rad(10))
        assert res.rotation == pytest.approx(np.deg2rad(10), abs=np.deg2rad(1.5))
    x, y, yaw = ctrl.pose(data)
    assert np.rad2deg(yaw) == pytest.approx(90, abs=3)
    assert np.hypot(x - 1.5, y - 2.0) < 0.02  # a turn in place stays in place
    for _ in range(9):
        ctrl.execute(data, 0.0, -np.deg2rad(10))
    assert abs(np.rad2deg(ctrl.pose(data)[2])) < 3


def test_robot_stops_at_wall_and_never_passes(room):
    model, grid = room
    data, ctrl = _robot(room, 1.8, 1.5, 0.0)  # facing the dividing wall at x = 2.95
    blocked = False
    for _ in range(8):
        res = ctrl.execute(data, 0.5, 0.0)
        blocked |= res.blocked
        x = ctrl.pose(data)[0]
        assert x < 2.95 - 0.18 + 0.02  # the body never enters the wall
    assert blocked and res.collided and res.displacement < 0.05
    # it stays where the wall stopped it
    assert x == pytest.approx(2.95 - 0.18, abs=0.03)


def test_blocked_robot_can_back_away(room):
    data, ctrl = _robot(room, 2.6, 1.5, 0.0)
    ctrl.execute(data, 0.5, 0.0)
    for _ in range(18):
        ctrl.execute(data, 0.0, np.deg2rad(10))
    res = ctrl.execute(data, 0.5, 0.0)
    assert not res.blocked and res.displacement == pytest.approx(0.5, abs=0.03)


class _PerStepMeter:
    """Reference: every ``mj_step`` (whatever its ``nstep``) is run one physics step at a time, and the
    wheel-joint torque (``qfrc_actuator``) and speed of each step are metered."""

    def __init__(self, model):
        self.dofs = [model.joint(f"wheel_{s}").dofadr[0] for s in ("left", "right")]
        self.meter = WheelEnergyMeter()
        self.step = mujoco.mj_step

    def __call__(self, m, d, nstep=1):
        for _ in range(nstep):
            self.step(m, d)
            self.meter.add(d.qfrc_actuator[self.dofs], d.qvel[self.dofs], m.opt.timestep)


@pytest.mark.parametrize("start, forward, turn", [
    ((1.0, 1.5, 0.0), 0.5, 0.0),                 # forward in the open
    ((1.5, 2.0, 0.0), 0.0, np.deg2rad(10)),      # turn in place
    ((2.6, 1.5, 0.0), 0.5, 0.0),                 # forward into the wall at x = 2.95: blocked
])
def test_wheel_energy_is_integrated_over_every_physics_step(room, monkeypatch, start, forward, turn):
    # sampling once per 5-step chunk read copper loss 19 % low on a forward (the chunk-start peaks)
    data, ctrl = _robot(room, *start)
    reference = _PerStepMeter(room[0])
    monkeypatch.setattr(mujoco, "mj_step", reference)
    res = ctrl.execute(data, forward, turn)
    assert res.blocked == (start[0] == 2.6)
    assert res.wheel_torque_sq == pytest.approx(reference.meter.torque_sq_s, rel=0.01)
    assert res.wheel_mech_energy == pytest.approx(reference.meter.abs_work_j, rel=0.01)
    assert reference.meter.torque_sq_s > 0 and reference.meter.abs_work_j > 0
