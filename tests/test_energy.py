"""Energy model: sums, monotonicity in depth use, FLOP counts, profile validation, wheel energy."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch
import yaml

from mjav.energy import (CORE, EnergyInputError, EnergyModel, EnergyProfile, EnergyProfileError,
                         EnergyProfileNotFoundError, WheelEnergyMeter, count_flops, wheel_energy,
                         wheel_energy_from_sums)
from mjav.energy.profile import PROFILES_DIR


def conv_stack(in_ch: int, hw: tuple[int, int], kernels, strides, out: int = 512) -> torch.nn.Sequential:
    """Conv 32-64-64 (no padding) -> Linear(out): the reference paper's encoder family."""
    layers, ch, (h, w) = [], in_ch, hw
    for oc, k, s in zip((32, 64, 64), kernels, strides):
        layers += [torch.nn.Conv2d(ch, oc, k, s), torch.nn.ReLU()]
        ch, h, w = oc, (h - k) // s + 1, (w - k) // s + 1
    return torch.nn.Sequential(*layers, torch.nn.Flatten(), torch.nn.Linear(ch * h * w, out), torch.nn.ReLU())


def analytic_flops(in_ch: int, hw: tuple[int, int], kernels, strides, out: int = 512) -> int:
    macs, ch, (h, w) = 0, in_ch, hw
    for oc, k, s in zip((32, 64, 64), kernels, strides):
        h, w = (h - k) // s + 1, (w - k) // s + 1
        macs += h * w * oc * k * k * ch
        ch = oc
    return 2 * (macs + ch * h * w * out)


@pytest.fixture(scope="module")
def profile() -> EnergyProfile:
    return EnergyProfile.default()


def random_episode(model: EnergyModel, depth_on: list[bool], seed: int = 0):
    """Steps with seeded forward/turn durations and wheel energies; returns (episode, steps)."""
    rng = np.random.default_rng(seed)
    episode, steps = model.episode(), []
    for on in depth_on:
        forward = rng.random() < 0.6
        step = model.step(1.0 if forward else 0.3, {"depth": on}, wheel_mech_energy_j=float(rng.uniform(0.5, 2.0)),
                          wheel_copper_loss_j=float(rng.uniform(0.0, 0.5)))
        episode.add(step)
        steps.append(step)
    return episode, steps


def test_shipped_profiles_load_with_sources():
    names = EnergyProfile.available()
    assert {"jetson_orin_nano", "jetson_xavier_nx", "raspberry_pi5"} <= set(names)
    assert EnergyProfile.default().name == "jetson_orin_nano"
    for name in names:
        p = EnergyProfile.load(name)
        assert set(p.sensors) == {"depth", "spectrogram", "pointgoal"}
        assert all(s.sources for s in p.sensors.values()) and p.compute.sources and p.motion.sources
        assert 1e-12 < p.compute.joules_per_flop < 1e-9  # tens to hundreds of pJ per FLOP
        assert 1.5 <= p.sensors["depth"].power_w <= 3.5  # RealSense D435 range
    # a base profile's compute is replaced, its sensors inherited
    nx = EnergyProfile.load("jetson_xavier_nx")
    assert nx.compute != EnergyProfile.default().compute and nx.sensors == EnergyProfile.default().sensors


def test_episode_is_sum_of_components_and_of_steps(profile):
    model = EnergyModel(profile, {"depth": 40_000_000, "spectrogram": 9_000_000, CORE: 6_000_000})
    rng = np.random.default_rng(1)
    episode, steps = random_episode(model, list(rng.random(100) < 0.4))
    assert episode.steps == 100
    assert episode.total == pytest.approx(episode.sensing + episode.compute + episode.motion, rel=1e-12)
    assert episode.total == pytest.approx(math.fsum(s.total for s in steps), rel=1e-12)
    for part in ("sensing", "compute", "motion"):
        assert getattr(episode, part) == pytest.approx(math.fsum(getattr(s, part) for s in steps), rel=1e-12)
    for s in steps:
        assert s.sensing == pytest.approx(sum(s.per_sensor.values()), rel=1e-12)
    d = episode.as_dict()
    assert d["energy_joules"] == episode.total
    assert d["energy_depth"] == pytest.approx(sum(s.per_sensor["depth"] + s.per_encoder["depth"] for s in steps))
    assert d["depth_on_rate"] == pytest.approx(sum(s.sensors_on["depth"] for s in steps) / 100)
    assert d["spectrogram_on_rate"] == 1.0  # not listed in sensors_on -> on
    assert episode.mean_power_w == pytest.approx(episode.total / episode.duration_s)


def test_energy_grows_with_depth_on_steps(profile):
    model = EnergyModel(profile, {"depth": 40_000_000})
    totals = [random_episode(model, [i < k for i in range(50)], seed=3)[0].total for k in range(0, 51, 5)]
    assert all(b > a for a, b in zip(totals, totals[1:])), totals


def test_depth_always_on_costs_more_than_off_and_quarter_in_between(profile):
    model = EnergyModel(profile, {"depth": 40_000_000})
    on = random_episode(model, [True] * 100)[0]
    off = random_episode(model, [False] * 100)[0]
    quarter = random_episode(model, [i % 4 == 0 for i in range(100)])[0]
    assert on.total > quarter.total > off.total
    assert on.motion == off.motion  # the same motion, only depth differs
    assert off.as_dict()["energy_depth"] == pytest.approx(
        profile.sensors["depth"].off_power_w * off.duration_s)


def test_wakeup_charged_on_each_switch_on(profile):
    model = EnergyModel(profile)
    pattern = [True, True, False, True]
    woke = [model.step(0.5, {"depth": on}).woke for on in pattern]
    assert ["depth" in w for w in woke] == [True, False, False, True]
    model.reset({"depth": True})  # camera already streaming before the episode
    first = model.step(0.5, {"depth": True})
    assert "depth" not in first.woke
    model.reset()
    woken = model.step(0.5, {"depth": True})
    assert woken.per_sensor["depth"] - first.per_sensor["depth"] == pytest.approx(
        profile.sensors["depth"].wakeup_energy_j)


def test_step_components_follow_the_equations(profile):
    flops = {"depth": 40_000_000, CORE: 1_000_000}
    model = EnergyModel(profile, flops)
    model.reset({"depth": True})
    s_on = model.step(1.0, {"depth": True}, 2.0, 0.5)
    s_off = model.step(1.0, {"depth": False}, 2.0, 0.5)
    t = 1.0 + profile.decision_period_s
    jpf, m = profile.compute.joules_per_flop, profile.motion
    assert s_on.duration_s == pytest.approx(t)
    assert s_on.compute - s_off.compute == pytest.approx(flops["depth"] * jpf)
    assert s_off.compute == pytest.approx(profile.compute.idle_power_w * t + flops[CORE] * jpf)
    assert s_on.motion == pytest.approx((2.0 / m.drivetrain_efficiency + 0.5) / m.driver_efficiency
                                        + m.base_power_w * t)
    d = profile.sensors["depth"]
    assert s_on.per_sensor["depth"] - s_off.per_sensor["depth"] == pytest.approx((d.power_w - d.off_power_w) * t)


def test_step_rejects_bad_input(profile):
    model = EnergyModel(profile)
    for kwargs, word in [({"duration_s": -1.0}, "duration_s"), ({"duration_s": float("nan")}, "duration_s"),
                         ({"duration_s": 1.0, "sensors_on": {"rgb": True}}, "rgb"),
                         ({"duration_s": 1.0, "sensors_on": {"depth": "yes"}}, "depth"),
                         ({"duration_s": 1.0, "wheel_mech_energy_j": -0.1}, "wheel_mech_energy_j")]:
        with pytest.raises(EnergyInputError, match=word):
            model.step(**kwargs)
    with pytest.raises(EnergyInputError, match="lidar"):
        EnergyModel(profile, {"lidar": 10})
    with pytest.raises(EnergyInputError, match="depth"):
        EnergyModel(profile, {"depth": -5})
    assert model.step(1.0, {"depth": np.bool_(False)}).sensors_on["depth"] is False


def test_count_flops_matches_analytic_counts():
    assert count_flops(torch.nn.Linear(512, 256), torch.zeros(1, 512)) == 2 * 512 * 256
    depth = dict(in_ch=1, hw=(128, 128), kernels=(8, 4, 3), strides=(4, 2, 1))
    net = conv_stack(**depth)
    net.train()
    assert count_flops(net, torch.zeros(1, 1, 128, 128)) == analytic_flops(**depth)
    assert net.training  # mode restored
    audio = dict(in_ch=2, hw=(65, 26), kernels=(5, 3, 3), strides=(2, 2, 1))
    assert count_flops(conv_stack(**audio), torch.zeros(1, 2, 65, 26)) == analytic_flops(**audio)


def test_count_flops_accepts_dict_and_tuple_inputs():
    class TwoInputs(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.a, self.b = torch.nn.Linear(8, 4), torch.nn.Linear(6, 4)

        def forward(self, x, y=None):
            if isinstance(x, dict):
                x, y = x["a"], x["b"]
            return self.a(x) + self.b(y)

    expected = 2 * (8 * 4 + 6 * 4)
    net = TwoInputs()
    assert count_flops(net, (torch.zeros(1, 8), torch.zeros(1, 6))) == expected
    assert count_flops(net, {"a": torch.zeros(1, 8), "b": torch.zeros(1, 6)}) == expected
    with pytest.raises(TypeError, match="torch.nn.Module"):
        count_flops(lambda x: x, torch.zeros(1))


def _profile_dict() -> dict:
    return yaml.safe_load((PROFILES_DIR / "jetson_orin_nano.yaml").read_text())


@pytest.mark.parametrize("path, value, field", [
    (("sensors", "depth", "power_w"), None, "sensors.depth.power_w"),  # None = delete
    (("sensors", "depth", "power_w"), -1.0, "sensors.depth.power_w"),
    (("sensors", "depth", "power_w"), "2 W", "sensors.depth.power_w"),
    (("sensors", "depth", "off_power_w"), 5.0, "sensors.depth.off_power_w"),
    (("sensors", "depth", "power_mw"), 2000, "sensors.depth.power_mw"),
    (("compute", "utilization"), 1.5, "compute.utilization"),
    (("compute", "power_w"), 1.0, "compute.power_w"),  # below idle
    (("motion", "motor", "stall_current_a"), 0, "motion.motor.stall_current_a"),
    (("motion", "drivetrain_efficiency"), float("nan"), "motion.drivetrain_efficiency"),
    (("motion", "sources"), [{"name": "x", "document": "y"}], "motion.sources[0].figure"),
    (("name",), None, "name"),
    (("compute", "joules_per_flop"), 1e-11, "compute.peak_gflops"),  # two forms of the same figure
])
def test_profile_errors_name_file_and_field(tmp_path, path, value, field):
    data = _profile_dict()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    file = tmp_path / "broken.yaml"
    file.write_text(yaml.safe_dump(data))
    with pytest.raises(EnergyProfileError) as info:
        EnergyProfile.load(file)
    message = str(info.value)
    assert f"field '{field}'" in message and str(file) in message and "\n" not in message


def test_user_yaml_loads(tmp_path):
    full = tmp_path / "my_robot.yaml"
    data = _profile_dict()
    data["name"] = "my_robot"
    data["sensors"]["depth"]["power_w"] = 3.5
    data["sensors"]["depth"]["wakeup_power_w"] = 3.5
    full.write_text(yaml.safe_dump(data))
    mine = EnergyProfile.load(full)
    assert mine.name == "my_robot" and mine.sensors["depth"].power_w == 3.5 and mine.path == full
    # a partial profile on top of a shipped one, with a depth camera and compute given directly in J/FLOP
    partial = tmp_path / "lean.yaml"
    partial.write_text("base: jetson_orin_nano\nname: lean\nsensors:\n  depth:\n    power_w: 1.5\n"
                       "    wakeup_power_w: 1.5\ncompute:\n  part: my accelerator\n  idle_power_w: 1.0\n"
                       "  joules_per_flop: 1.0e-12\n")
    lean = EnergyProfile.load(partial)
    assert lean.sensors["depth"].power_w == 1.5 and lean.sensors["depth"].off_power_w == 0.35
    assert lean.compute.joules_per_flop == 1e-12 and lean.motion == EnergyProfile.default().motion


def test_profile_lookup_errors(tmp_path):
    with pytest.raises(EnergyProfileNotFoundError, match="jetson_orin_nano"):
        EnergyProfile.load("no_such_robot")  # lists the shipped ones
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(EnergyProfileError, match=r"bad\.yaml: not valid YAML at line"):
        EnergyProfile.load(bad)
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(EnergyProfileError, match="cycle"):
        EnergyProfile.load(tmp_path / "a.yaml")


def test_wheel_energy_equals_kinetic_energy_in_mujoco(profile):
    # a free spinning wheel driven by a constant torque: work done = 1/2 I w^2
    model = mujoco.MjModel.from_xml_string("""
    <mujoco><option timestep="0.002" gravity="0 0 0"/>
      <worldbody><body><joint name="w" type="hinge" axis="0 1 0" armature="0.01"/>
        <geom type="cylinder" size="0.05 0.01" mass="0.3"/></body></worldbody>
      <actuator><motor joint="w" gear="1"/></actuator></mujoco>""")
    data = mujoco.MjData(model)
    data.ctrl[0] = 0.2
    n = 1000
    torque, omega = np.zeros(n), np.zeros(n)
    meter = WheelEnergyMeter()
    for i in range(n):
        mujoco.mj_step(model, data)
        torque[i], omega[i] = data.actuator_force[0], data.qvel[0]
        meter.add(data.actuator_force, data.qvel, model.opt.timestep)
    inertia = model.dof_armature[0] + model.body_inertia[1][1]
    kinetic = 0.5 * inertia * data.qvel[0] ** 2
    mech, loss = wheel_energy(torque, omega, model.opt.timestep, profile.motion.motor)
    assert mech == pytest.approx(kinetic, rel=2e-3)
    assert meter.result(profile.motion.motor) == pytest.approx((mech, loss), rel=1e-9)


def test_copper_loss_is_i_squared_r(profile):
    motor = profile.motion.motor
    tau = np.full((500, 2), 0.5)  # two wheels, 0.5 N·m for 500 x 2 ms = 1 s
    mech, loss = wheel_energy(tau, np.full((500, 2), 10.0), 0.002, motor)
    current = 0.5 / motor.torque_constant_nm_per_a
    assert loss == pytest.approx(2 * current ** 2 * motor.resistance_ohm * 1.0)
    assert mech == pytest.approx(2 * 0.5 * 10.0 * 1.0)
    # braking (negative power) costs too, and per-step dt works
    mech_b, _ = wheel_energy(tau, -np.full((500, 2), 10.0), np.full(500, 0.002), motor)
    assert mech_b == pytest.approx(mech)
    assert wheel_energy_from_sums(10.0, 0.5, motor) == (10.0, pytest.approx(0.5 * motor.resistance_ohm
                                                                            / motor.torque_constant_nm_per_a ** 2))


def test_wheel_energy_rejects_bad_arrays(profile):
    motor = profile.motion.motor
    with pytest.raises(EnergyInputError, match="must both be"):
        wheel_energy(np.zeros((10, 2)), np.zeros((10, 3)), 0.01, motor)
    with pytest.raises(EnergyInputError, match="dt"):
        wheel_energy(np.zeros((10, 2)), np.zeros((10, 2)), np.zeros(9), motor)
    with pytest.raises(EnergyInputError, match="finite"):
        wheel_energy(np.full((10, 2), np.nan), np.zeros((10, 2)), 0.01, motor)
    with pytest.raises(EnergyInputError, match=">= 0"):
        wheel_energy_from_sums(-1.0, 0.0, motor)
