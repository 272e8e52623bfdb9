"""Low-level wheel controller: executes one discrete action by driving the two wheels.

Each wheel has an integrated-velocity servo (its activation is a target angle that integrates the
commanded speed). An action is two phases, stepped in chunks of ``chunk_steps`` physics steps between
completion checks; the wheels' power is integrated over every physics step (``_advance``):

1. profile: move the targets along a trapezoidal speed profile (acceleration and speed limits),
   one speed per chunk of physics steps chosen so the targets land exactly on the wheel rotation
   the action needs; a smooth reference keeps the motor torque, and so the copper loss, realistic;
2. settle: command zero speed and let the servos pull the wheels onto their targets, stopping early
   once the wheels are on target and still, or at the time-out.

Blocked motion needs no special case: an obstacle stops the body, the saturated servos push with at
most their torque limit, and the robot stays where the wall stopped it. Targets are then reset to
the wheels' actual angles so the leftover error does not carry into the next action.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjav.robot.base import ROOT_JOINTS, WHEEL_JOINTS, RobotConfig


@dataclass(frozen=True)
class ControllerConfig:
    """Action sizes, speeds and tolerances."""

    forward_step: float = 0.5  # m
    turn_angle: float = 10.0  # degrees
    linear_speed: float = 0.6  # m/s, wheel rim speed while moving forward
    turn_speed: float = 0.3  # m/s, wheel rim speed while turning in place
    acceleration: float = 2.0  # m/s^2, wheel rim acceleration limit (copper loss grows with it)
    settle_time: float = 0.4  # s, longest time given to settle on target
    wheel_tolerance: float = 0.05  # rad, wheel angle error that counts as on target (2.5 mm at the rim)
    chunk_steps: int = 5  # physics steps between speed updates / completion checks
    stop_duration: float = 0.2  # s, the decision period charged to a stop action
    blocked_fraction: float = 0.8  # below this fraction of the commanded motion, the action was blocked
    stall_error: float = 0.5  # rad the wheels may lag their targets before the motors are cut (stall)


@dataclass(frozen=True)
class MotionResult:
    """What one action did, measured on the physics state."""

    displacement: float  # m, straight-line distance the base moved
    rotation: float  # rad, signed yaw change (left positive)
    duration: float  # s, simulated time
    blocked: bool  # the motion fell short of the command (obstacle, slip)
    collided: bool  # the body touched an obstacle during the action
    wheel_mech_energy: float  # J, integral of |torque * wheel speed|
    wheel_torque_sq: float  # N^2 m^2 s, integral of torque^2 (copper loss = R/k^2 * this)
    physics_steps: int


def trapezoid_fractions(distance: float, speed: float, accel: float, chunk_time: float) -> np.ndarray:
    """Fractions of ``distance`` to cover in each chunk of a trapezoidal (or triangular) profile.

    The profile reaches at most ``speed`` with at most ``accel``; it is stretched to a whole number
    of chunks and the fractions sum to exactly 1.
    """
    if distance <= 0:
        return np.zeros(0)
    t_acc = speed / accel
    if distance < speed * t_acc:  # triangular: never reaches full speed
        t_acc = np.sqrt(distance / accel)
        speed = accel * t_acc
    total = 2 * t_acc + (distance - speed * t_acc) / speed
    n = max(1, int(np.ceil(total / chunk_time)))
    t = np.linspace(0.0, total, n + 1)

    def covered(t: np.ndarray) -> np.ndarray:
        up = 0.5 * accel * np.minimum(t, t_acc) ** 2
        cruise = speed * np.clip(t - t_acc, 0.0, total - 2 * t_acc)
        down_t = np.clip(t - (total - t_acc), 0.0, t_acc)
        down = speed * down_t - 0.5 * accel * down_t ** 2
        return up + cruise + down

    s = covered(t)
    return np.diff(s / s[-1])


class WheelController:
    """Drives a compiled mjav model's wheels to execute discrete actions."""

    def __init__(self, model: mujoco.MjModel, robot: RobotConfig, cfg: ControllerConfig | None = None) -> None:
        self.model = model
        self.robot = robot
        self.cfg = cfg or ControllerConfig()
        jid = [model.joint(n).id for n in ROOT_JOINTS]
        self._root_q = np.array([model.jnt_qposadr[j] for j in jid])
        wid = [model.joint(n).id for n in WHEEL_JOINTS]
        self._wheel_q = np.array([model.jnt_qposadr[j] for j in wid])
        self._wheel_v = np.array([model.jnt_dofadr[j] for j in wid])
        self._act = np.array([model.actuator(f"wheel_{s}_servo").id for s in ("left", "right")])
        self._act_adr = np.array([model.actuator_actadr[a] for a in self._act])
        self._body_geom = model.geom("robot_body").id
        # a velocity-tracking servo lags its target by kv / kp * speed in steady state
        self._servo_lag = -model.actuator_biasprm[self._act, 2] / model.actuator_gainprm[self._act, 0]
        self.dt = float(model.opt.timestep)
        # per-step torques and speeds of one chunk, summed after it (one numpy reduction per chunk)
        self._tau_buf = np.zeros((self.cfg.chunk_steps, 2))
        self._omega_buf = np.zeros((self.cfg.chunk_steps, 2))

    # ------------------------------------------------------------------ pose helpers
    def pose(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """(x, y, yaw) of the base."""
        q = data.qpos[self._root_q]
        return float(q[0]), float(q[1]), float(q[3])

    def set_pose(self, data: mujoco.MjData, x: float, y: float, yaw: float) -> None:
        """Teleport the base (used at episode start); zero all velocities and servo targets."""
        data.qpos[self._root_q] = [x, y, 0.0, yaw]
        data.qvel[:] = 0.0
        data.ctrl[:] = 0.0
        data.act[self._act_adr] = data.qpos[self._wheel_q]
        mujoco.mj_forward(self.model, data)

    # ------------------------------------------------------------------ actions
    def wheel_rotation(self, forward: float, turn: float) -> np.ndarray:
        """Wheel angle increments (left, right) in rad for a forward distance (m) and a turn (rad)."""
        r, half_track = self.robot.wheel_radius, 0.5 * self.robot.wheel_track
        return np.array([forward - turn * half_track, forward + turn * half_track]) / r

    def execute(self, data: mujoco.MjData, forward: float, turn: float) -> MotionResult:
        """Move the base ``forward`` metres or turn it ``turn`` radians (one of them zero)."""
        cfg = self.cfg
        x0, y0, yaw0 = self.pose(data)
        if forward == 0.0 and turn == 0.0:
            return MotionResult(0.0, 0.0, cfg.stop_duration, False, False, 0.0, 0.0, 0)
        delta = self.wheel_rotation(forward, turn)
        speed = (cfg.linear_speed if forward else cfg.turn_speed) / self.robot.wheel_radius
        fractions = trapezoid_fractions(float(np.abs(delta).max()), speed,
                                        cfg.acceleration / self.robot.wheel_radius, cfg.chunk_steps * self.dt)
        target = data.qpos[self._wheel_q] + delta
        data.act[self._act_adr] = data.qpos[self._wheel_q]
        energy = np.zeros(2)
        collided = False
        touching_at_start = self._touching(data)
        chunk_time = cfg.chunk_steps * self.dt
        steps, stalled = 0, False
        for fraction in fractions:
            data.ctrl[self._act] = delta * (fraction / chunk_time)  # targets advance by delta * fraction
            self._advance(data, cfg.chunk_steps, energy)
            steps += cfg.chunk_steps
            collided = collided or self._touching(data)
            # a wheel far behind its target is stalled against an obstacle: cut the motors, as a
            # motor driver's stall protection would, instead of pushing at stall current
            lag = data.act[self._act_adr] - data.qpos[self._wheel_q]
            if np.abs(lag - self._servo_lag * data.ctrl[self._act]).max() > cfg.stall_error:
                stalled = True
                break
        data.ctrl[self._act] = 0.0
        if stalled:
            data.act[self._act_adr] = data.qpos[self._wheel_q]
        settle_max = 0 if stalled else int(np.ceil(cfg.settle_time / self.dt))
        settled = 0
        while settled < settle_max and not self._on_target(data, target):
            k = min(cfg.chunk_steps, settle_max - settled)
            self._advance(data, k, energy)
            settled += k
            collided = collided or self._touching(data)
        steps += settled
        # drop what the servos could not reach (blocked): the next action starts from here
        data.act[self._act_adr] = data.qpos[self._wheel_q]
        x1, y1, yaw1 = self.pose(data)
        disp = float(np.hypot(x1 - x0, y1 - y0))
        rot = float(np.angle(np.exp(1j * (yaw1 - yaw0))))
        done = disp / abs(forward) if forward else rot / turn
        blocked = bool(done < cfg.blocked_fraction)
        # a collision is a contact that begins during the action or stops it; turning in place
        # while already resting against a wall is not one
        collided = collided and (blocked or not touching_at_start)
        return MotionResult(disp, rot, steps * self.dt, blocked, collided,
                            float(energy[0]), float(energy[1]), steps)

    def _on_target(self, data: mujoco.MjData, target: np.ndarray) -> bool:
        err = np.abs(data.qpos[self._wheel_q] - target).max()
        return bool(err < self.cfg.wheel_tolerance and np.abs(data.qvel[self._wheel_v]).max() < 1.0)

    def _advance(self, data: mujoco.MjData, k: int, energy: np.ndarray) -> None:
        """Step ``k`` physics steps, adding ``[sum |tau*omega| dt, sum tau^2 dt]`` over both wheels to ``energy``.

        Every step counts: sampling once per 5-step chunk missed the torque peaks at the chunk starts
        (copper loss -19 %, mechanical work -5 % on a 0.5 m forward). ``actuator_force`` after a step
        is the torque applied during it, ``qvel`` the velocity that moved the wheel in it.
        """
        m, force, qvel = self.model, data.actuator_force, data.qvel
        tau, omega = self._tau_buf[:k], self._omega_buf[:k]
        for i in range(k):
            mujoco.mj_step(m, data)
            tau[i] = force[self._act]
            omega[i] = qvel[self._wheel_v]
        energy[0] += float(np.abs(tau * omega).sum()) * self.dt
        energy[1] += float((tau * tau).sum()) * self.dt

    def _touching(self, data: mujoco.MjData) -> bool:
        if data.ncon == 0:
            return False
        geoms = data.contact.geom[: data.ncon]
        return bool((geoms == self._body_geom).any())
