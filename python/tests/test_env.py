"""The Gymnasium environment rampguard/RampMetering-v0: registration, check_env, spaces,
seconds throughout (every step advances the plant by one control period), episodes, reward,
attacks on the agent's channel, the detector in info."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rampguard
import rampguard.env
from rampguard import Scenario, Simulation

from conftest import FAST, scenario as fast

ENV_ID = "rampguard/RampMetering-v0"


def test_registered_on_import_and_passes_check_env():
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID)
    # one default everywhere: the command line's (rampguard run with no preset)
    assert env.unwrapped.scenario.name == rampguard.DEFAULT_PRESET == "fdi-sensors"
    assert env.unwrapped.channels == ["flow_100m", "speed_100m", "flow_1000m"]
    check_env(env.unwrapped)
    check_env(gym.make(ENV_ID, scenario=fast(), full_state=True).unwrapped)
    check_env(gym.make(ENV_ID, scenario=fast(), control_period_s=0.25).unwrapped)


def test_scenario_from_a_preset_name_toml_text_or_scenario_alike():
    sc = fast()
    envs = [
        rampguard.env.RampMeteringEnv(sc),
        rampguard.env.RampMeteringEnv(sc.to_toml()),
    ]
    dos = rampguard.env.RampMeteringEnv("dos")
    assert dos.scenario.name == "dos"
    obs = [e.reset(seed=3)[0] for e in envs]
    assert np.array_equal(obs[0], obs[1])
    steps = [e.step(np.array([0.1], np.float32)) for e in envs]
    assert np.array_equal(steps[0][0], steps[1][0]) and steps[0][1] == steps[1][1]
    with pytest.raises(rampguard.ScenarioError):
        rampguard.env.RampMeteringEnv("no-such-preset")
    with pytest.raises(rampguard.ScenarioError) as e:
        rampguard.env.RampMeteringEnv(fast(numerics__t_end=100.0))  # attack after the end
    assert any(p[0].startswith("attack") for p in e.value.problems), e.value.problems


def test_spaces_are_stated():
    env = rampguard.env.RampMeteringEnv(fast())
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    assert env.action_space.low[0] == -rampguard.DEFAULT_U_BOUND
    assert env.action_space.high[0] == rampguard.DEFAULT_U_BOUND
    assert env.observation_space.shape == (1,) and env.channels == ["flow_1000m"]
    # flow: twice rho_max (v_f max + half-width) = 2 * 0.16 * 34.5
    assert env.observation_space.high[0] == pytest.approx(2 * 0.16 * 34.5)
    bounded = rampguard.env.RampMeteringEnv(fast(control__u_min=-0.3, control__u_max=0.2))
    assert bounded.action_space.low[0] == np.float32(-0.3)
    assert bounded.action_space.high[0] == np.float32(0.2)
    full = rampguard.env.RampMeteringEnv(fast(), full_state=True)
    obs, _ = full.reset(seed=1)
    assert set(obs) == {"sensors", "rho", "v"}
    assert obs["rho"].shape == obs["v"].shape == (100,)
    assert full.observation_space.contains(obs)
    sensors = rampguard.env.RampMeteringEnv(
        fast(), full_state=False)
    assert sensors.observation_space.contains(sensors.reset(seed=1)[0])


@pytest.mark.parametrize("period", [1.0, 0.25])
def test_every_step_advances_the_plant_by_one_control_period_in_seconds(period):
    # PDEControlGym's TrafficPDE1D adds dt to a time in seconds and ends the episode when it
    # reaches T/dt, a step count: with dt = 0.25 s, 75 % of its steps do not advance the PDE.
    sc = fast(numerics__t_end=120.0, attack__onset_s=60.0)
    env = rampguard.env.RampMeteringEnv(sc, control_period_s=period)
    obs, info = env.reset(seed=2)
    assert info["t"] == 0.0
    rho, _ = env.state()
    n_steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.array([0.05], np.float32))
        n_steps += 1
        assert info["t"] == pytest.approx(n_steps * period, abs=1e-9)
        new_rho, _ = env.state()
        assert not np.array_equal(new_rho, rho), f"step {n_steps} did not advance the plant"
        rho = new_rho
        assert not terminated
        if truncated:
            break
        assert n_steps < 10_000
    assert n_steps == round(120.0 / period)
    assert info["t"] == pytest.approx(120.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], np.float32))


def test_the_control_period_is_a_whole_number_of_loop_steps():
    sc = fast(numerics__sample_dt=0.25)
    env = rampguard.env.RampMeteringEnv(sc, control_period_s=1.0)
    assert env._core.loop_steps == 4
    assert env.scenario.get("numerics.sample_dt") == 0.25
    with pytest.raises(ValueError, match="control_period_s"):
        rampguard.env.RampMeteringEnv(fast(numerics__sample_dt=0.3), control_period_s=1.0)
    with pytest.raises(ValueError, match="control_period_s"):
        rampguard.env.RampMeteringEnv(fast(), control_period_s=-1.0)
    # no loop period given: one loop step per control period on this grid
    assert rampguard.env.RampMeteringEnv(fast())._core.loop_steps == 1
    assert rampguard.env.RampMeteringEnv(fast()).scenario.get("numerics.sample_dt") == 1.0


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(np.array([a], np.float32))
        out.append((obs, r, info["r"], info["alarm"]))
    return out


def _same(a, b):
    for x, y in zip(a, b):
        if isinstance(x, tuple):
            assert np.array_equal(x[0], y[0]) and x[1:] == y[1:]
        else:
            assert np.array_equal(x, y)


def test_reset_with_a_seed_is_deterministic():
    env = rampguard.env.RampMeteringEnv(fast())
    actions = list(np.linspace(-0.3, 0.3, 50))
    a = rollout(env, 5, actions)
    b = rollout(env, 5, actions)
    _same(a, b)
    c = rollout(env, 6, actions)
    assert not np.array_equal(a[1][0], c[1][0])
    # reset() without a seed continues the env's generator: reproducible from a seeded reset
    env.reset(seed=1)
    first = env.reset()[0]
    env.reset(seed=1)
    assert np.array_equal(env.reset()[0], first)


def test_reward_and_observations_are_those_of_the_simulation():
    sc = fast(numerics__t_end=200.0, attack__onset_s=100.0)
    env = rampguard.env.RampMeteringEnv(sc)
    actions = [0.2 * np.sin(j / 10.0) for j in range(200)]
    obs, _ = env.reset(seed=8)
    # the same loop, stepped by hand with the agent's commands
    sim = Simulation(env.scenario, seed=8)
    sim.set_ramp_rate(0.0)
    assert obs[0] == sim.sense()["flow_1000m"]
    total = 0.0
    for a in actions:
        obs, reward, term, trunc, info = env.step(np.array([a], np.float32))
        total += reward
        sim.set_ramp_rate(float(np.float32(a)))
        s = sim.step()
        assert info["u_applied"] == s["u_applied"]
        assert info["r"] == s["r"] and info["alarm"] == s["alarm"]
        assert info["hypothesis"] == s["hypothesis"]
        if not trunc:
            assert obs[0] == sim.sense()["flow_1000m"]
        assert reward == -(info["vehicle_seconds_road"] + info["vehicle_seconds_queue"])
    assert trunc
    vh = sim.summary()["impact"]["vehicle_hours_total"]
    assert total == pytest.approx(-3600.0 * vh, rel=1e-12)


def test_the_reward_is_configurable():
    # the physical meter holds the ramp at U = -0.3 (r = clip(r* - 0.3, 0, r_max) = 0): a queue
    actions = [-0.3] * 30
    base = rollout(rampguard.env.RampMeteringEnv(fast()), 1, actions)
    queue_only = rampguard.env.RampMeteringEnv(fast(), reward_weights=(0.0, 1.0))
    custom = rampguard.env.RampMeteringEnv(
        fast(), reward_fn=lambda info: -(info["queue"] + info["ramp_queue"])
    )
    q = rollout(queue_only, 1, actions)
    c = rollout(custom, 1, actions)
    assert all(x[1] <= 0 for x in q[1:]) and any(x[1] < 0 for x in q[1:])
    assert all(abs(x[1]) < abs(y[1]) for x, y in zip(q[1:], base[1:]))
    env = rampguard.env.RampMeteringEnv(
        fast(), reward_fn=lambda info: -(info["queue"] + info["ramp_queue"])
    )
    env.reset(seed=1)
    for _ in range(30):
        _, r, _, _, info = env.step(np.array([-0.3], np.float32))
        assert r == -(info["queue"] + info["ramp_queue"])
    assert c[-1][1] < 0


def run_attack(kind, actions, **extra):
    sc = fast(attack__kind=kind, attack__onset_s=100.0, numerics__t_end=160.0, **extra)
    env = rampguard.env.RampMeteringEnv(sc)
    env.reset(seed=1)
    applied, alarms = [], []
    for a in actions:
        _, _, _, _, info = env.step(np.array([a], np.float32))
        applied.append(info["u_applied"])
        alarms.append(info["alarm_raised"])
    return np.array(applied), alarms


def test_the_attack_acts_on_the_agents_channel():
    actions = [float(np.float32(0.002 * (j % 50))) for j in range(160)]
    # no attack: the meter applies the agent's command
    applied, _ = run_attack("none", actions)
    assert np.array_equal(applied, actions)
    # DoS: from the onset the meter holds the last command it received (step 99, t = 99 s)
    applied, _ = run_attack("dos", actions)
    assert np.array_equal(applied[:100], actions[:100])
    assert np.all(applied[100:] == actions[99])
    # FDI: the meter applies the target mode's proportional law, not the agent's command
    applied, _ = run_attack("fdi", actions)
    assert np.array_equal(applied[:100], actions[:100])
    assert np.all(applied[100:] != np.array(actions[100:]))
    # replay of [20, 40) s from 100 s: the recording, looped every 20 s
    applied, _ = run_attack("replay", actions, attack__record_start_s=20.0,
                            attack__record_end_s=40.0)
    assert np.array_equal(applied[:100], actions[:100])
    for j in range(100, 160):
        assert applied[j] == actions[20 + (j - 100) % 20], j


def test_the_detector_reports_in_info():
    sc = fast(attack__onset_s=100.0, numerics__t_end=400.0, decision__warmup_s=50.0,
              decision__threshold=0.05)
    env = rampguard.env.RampMeteringEnv(sc)
    env.reset(seed=1)
    raised_at = []
    for j in range(400):
        _, _, _, trunc, info = env.step(np.array([0.0], np.float32))
        assert {"r", "stat", "alarm", "alarm_raised", "hypothesis"} <= set(info)
        assert info["r"] >= 0.0 and info["hypothesis"] in {"1", "2", "3"}
        if info["alarm_raised"]:
            raised_at.append(info["t"])
    assert raised_at and min(raised_at) >= 50.0


def test_actions_in_every_form_and_bad_ones():
    env = rampguard.env.RampMeteringEnv(fast())
    env.reset(seed=1)
    for a in (0.1, 1, np.float32(0.1), np.float64(0.1), [0.1], np.array([0.1], np.float64),
              np.array([0.1], np.float32)):
        _, _, _, _, info = env.step(a)
    env.step(np.array([5.0], np.float32))  # clipped to the box
    assert env.step(np.array([5.0], np.float32))[4]["u_applied"] == 1.0
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="one number"):
        env.step(np.array([0.1, 0.2], np.float32))


def _episode_return(env, policy, seed=3):
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, term, trunc, _ = env.step(np.array([policy(obs)], np.float32))
        total += reward
        done = term or trunc
    return total


def test_blocking_the_ramp_scores_worse_than_the_documented_baseline():
    # the physical meter (the env's default): a constant U = -1 releases nothing from the ramp,
    # and the vehicles it holds wait in the ramp queue, which the reward counts. No attack (FDI
    # would replace both policies by the target mode's law); 1200 s (measured: -144 852 for the
    # baseline against -194 492 at seed 1; over 600 s the margin is only 1-3 %)
    sc = Scenario.preset("fdi-sensors")
    sc.set("numerics.t_end", 1200.0)
    sc.set("attack.kind", "none")
    env = rampguard.env.RampMeteringEnv(sc)
    baseline = _episode_return(env, lambda obs: -1.24 * (obs[0] - 0.96))
    blocked = _episode_return(env, lambda obs: -1.0)
    assert blocked < baseline, (blocked, baseline)
    # on the paper's meter, U = -1 deletes mainline vehicles and wins (the finding)
    paper = rampguard.env.RampMeteringEnv(sc, meter="paper")
    assert _episode_return(paper, lambda obs: -1.0) > _episode_return(
        paper, lambda obs: -1.24 * (obs[0] - 0.96)
    )
    with pytest.raises(ValueError, match="meter"):
        rampguard.env.RampMeteringEnv(sc, meter="valve")
