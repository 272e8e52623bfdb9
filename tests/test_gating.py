"""Sensor gating (issue: sensor scheduling) and the energy account of episodes."""
import numpy as np
import pytest

from mjav import suite
from mjav.scenes.episodes import Episode, save_episodes
from mjav.sensors.gate import SensorGate


def _load(task, scene, tmp_path=None, **kw):
    kwargs = {"scene": scene, "seed": 0, **kw}
    if tmp_path is not None:
        path = tmp_path / "episodes.json"
        save_episodes(path, [Episode("e0", scene.name, (1.0, 2.0), 0.0, (5.0, 2.0), 0, 4.0, 4.0)])
        kwargs.update(split="test", episodes_path=str(path), num_episodes=1)
    return suite.load("apartment", task, kwargs)


def test_gate_modes():
    periodic = SensorGate("periodic", period=5)
    assert [periodic.is_on(t) for t in range(11)] == [t % 5 == 0 for t in range(11)]
    requested = SensorGate("requested", first_on=False)
    assert not requested.is_on(0, True) and requested.is_on(3, True) and not requested.is_on(3, False)
    assert not SensorGate("always").is_on(2, affordable=False)
    with pytest.raises(ValueError, match="mode"):
        SensorGate("sometimes")
    with pytest.raises(ValueError, match="period"):
        SensorGate("periodic", period=0)


def test_periodic_depth_renders_only_on_its_steps(open_room):
    env = _load("pointgoal_sparse", open_room, depth_period=5, max_steps=40)
    ts = env.reset()
    sensor = env.task.sensors(env.physics)["depth"]
    calls0 = sensor.render_calls
    flags, renders = [ts.observation["depth_on"][0]], []
    for t in range(1, 13):
        before = sensor.render_calls
        ts = env.step(2 if t % 2 else 3)
        flags.append(ts.observation["depth_on"][0])
        renders.append(sensor.render_calls - before)
        if not ts.observation["depth_on"][0]:
            assert not ts.observation["depth"].any()  # off: zeros, nothing rendered
    assert flags == [1.0 if t % 5 == 0 else 0.0 for t in range(13)]  # steps 0, 5, 10 carry depth
    assert renders == [1 if t % 5 == 0 else 0 for t in range(1, 13)]
    assert sensor.render_calls - calls0 == 2
    assert env.metrics()["depth_on_rate"] == pytest.approx(3 / 13)


def test_on_rate_counts_every_observation_the_agent_reads(open_room):
    # T = 2 and a stop: depth on observations 0 and 2 of the four the agent reads. Counting the
    # first one matters (1/3 without it), and the one after the stop is not read (3/5 if counted)
    env = _load("pointgoal_sparse", open_room, depth_period=2)
    env.reset()
    for a in (2, 3, 2, 0):
        ts = env.step(a)
    assert ts.last() and ts.discount == 0.0
    m = env.metrics()
    assert m["depth_on_rate"] == 0.5 and m["depth_on_count"] == 2 and m["num_observations"] == 4
    assert "depth_request_rate" not in m  # a periodic gate takes no requests


def test_request_rate_is_requests_per_action(open_room):
    env, flags, _ = _scheduled_run(open_room, [2, 6, 2, 0])  # one request in four actions, then stop
    m = env.metrics()
    assert m["depth_request_rate"] == 0.25 and m["depth_requests"] == 1 and m["num_steps"] == 4
    assert flags[:4] == [1.0, 0.0, 1.0, 0.0]
    assert m["depth_on_rate"] == 0.5  # observations 0 (forced) and 2 (requested) of the four read


def test_observation_after_stop_is_not_rendered_but_its_request_is_charged(open_room):
    env = suite.load("apartment", "pointgoal_scheduled", {"scene": open_room, "seed": 0})
    env.reset()
    sensor = env.task.sensors(env.physics)["depth"]
    env.step(6)  # turn and request depth
    before, calls = env.metrics(), sensor.render_calls
    last = env.task.step_energy()
    ts = env.step(4)  # stop, and request depth for an observation nobody will read
    m = env.metrics()
    assert ts.last() and sensor.render_calls == calls
    assert ts.observation["depth_on"][0] == 0.0 and not ts.observation["depth"].any()
    assert not ts.observation["pointgoal"].any()
    # the request is charged though its frame is never rendered (the reference paper prices the choice;
    # free, "stop and request" would be a second stop action); a plain stop costs only the slack
    assert ts.reward == pytest.approx(-0.01 - 0.3, abs=1e-6)
    assert m["depth_requests"] == 2 and m["depth_on_count"] == before["depth_on_count"] == 2
    final = env.task.step_energy()
    assert not any(final.sensors_on.values()) and final.per_encoder["depth"] == 0.0
    # only the stop itself (0.2 s, no decision period after it): the camera's standby power, the
    # computer's idle power, no FLOPs (no policy reads the observation)
    profile = env.task._energy(env.physics).model.profile
    assert final.duration_s == pytest.approx(env.physics.controller.cfg.stop_duration)
    assert m["energy_depth"] - before["energy_depth"] == pytest.approx(0.35 * final.duration_s)
    assert profile.sensors["depth"].off_power_w == 0.35
    assert final.compute == pytest.approx(profile.compute.idle_power_w * final.duration_s)
    env.reset()
    assert env.step(0).reward == pytest.approx(-0.01, abs=1e-6)  # a plain stop: the slack only


def _scheduled_run(scene, actions, **kw):
    env = suite.load("apartment", "pointgoal_scheduled", {"scene": scene, "seed": 0, "max_steps": 100, **kw})
    ts = env.reset()
    flags, rewards = [ts.observation["depth_on"][0]], []
    for a in actions:
        ts = env.step(a)
        flags.append(ts.observation["depth_on"][0])
        rewards.append(ts.reward)
    return env, flags, rewards


def test_scheduled_depth_follows_requests_and_penalty(open_room):
    actions = [2, 6, 3, 3, 7, 2]  # 6 and 7 are turns that request depth
    env, flags, rewards = _scheduled_run(open_room, actions)
    assert env.action_spec().num_values == 8
    assert flags == [1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0]  # first observation on (first_depth_on=True)
    # turning in place makes no progress: reward is the slack, plus -0.3 when depth was requested
    expected = [-0.01 + (-0.3 if a >= 4 else 0.0) for a in actions]
    assert rewards == pytest.approx(expected, abs=1e-6)
    assert env.metrics()["depth_on_rate"] == pytest.approx(3 / 7)
    _, flags_off, _ = _scheduled_run(open_room, actions, first_depth_on=False)
    assert flags_off[0] == 0.0


def test_energy_is_sum_of_components_and_grows_with_depth(open_room):
    actions = [1, 2, 1, 3, 1, 2, 2, 1]
    on_env, on_flags, _ = _scheduled_run(open_room, [a + 4 for a in actions])
    off_env, off_flags, _ = _scheduled_run(open_room, actions, first_depth_on=False)
    some_env, _, _ = _scheduled_run(open_room, [a + 4 * (i % 3 == 0) for i, a in enumerate(actions)])
    on, off, some = on_env.metrics(), off_env.metrics(), some_env.metrics()
    for m in (on, off, some):
        assert m["energy_joules"] == pytest.approx(m["energy_sensing"] + m["energy_compute"] + m["energy_motion"])
        assert m["energy_motion"] > 0
    assert sum(on_flags) == len(on_flags) and sum(off_flags) == 0
    assert on["energy_joules"] > some["energy_joules"] > off["energy_joules"]
    assert on["energy_depth"] > some["energy_depth"] > off["energy_depth"]
    # the same motions cost the same: only sensing and compute differ
    assert on["energy_motion"] == pytest.approx(off["energy_motion"], rel=1e-6)


def test_energy_budget_blocks_depth_when_spent(open_room):
    env, flags, rewards = _scheduled_run(open_room, [6] * 20, energy_budget=5.0)
    spec = env.observation_spec()
    assert "energy_budget" in spec
    m = env.metrics()
    # depth stays on while the budget lasts, then the camera cannot switch on any more
    assert flags[0] == 1.0 and flags[-1] == 0.0
    assert 1 < sum(flags) < len(flags)
    assert m["energy_budget_spent"] >= 5.0
    ts = env.step(6)
    assert ts.observation["energy_budget"][0] == 0.0 and ts.observation["depth_on"][0] == 0.0
    # the penalty is charged for rendered frames only: a request the budget refused costs the slack
    assert ts.reward == pytest.approx(-0.01, abs=1e-6)
    assert [r < -0.2 for r in rewards] == [f == 1.0 for f in flags[1:]]
    assert env.metrics()["depth_request_rate"] == 1.0 and env.metrics()["depth_on_rate"] < 1.0


def test_energy_reward_scale_uses_joules(open_room):
    _, _, plain = _scheduled_run(open_room, [6, 6])
    _, _, priced = _scheduled_run(open_room, [6, 6], energy_reward_scale=-0.1)
    assert all(p < q for p, q in zip(priced, plain))
