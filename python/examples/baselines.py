"""Two baseline policies on rampguard/RampMetering-v0: a random one and the proportional law
of the heavy-traffic mode acting on the measured outlet flow, evaluated over a few seeded
episodes of the FDI case (the attack replaces the agent's command with mode 2's law from
300 s). With --train and stable-baselines3 installed, a PPO agent is trained briefly and
evaluated too (stable-baselines3 is optional, not a dependency).

    python examples/baselines.py --episodes 3
    python examples/baselines.py --train --timesteps 20000   # needs stable-baselines3
"""

import argparse

import gymnasium as gym
import numpy as np

import rampguard


def proportional(scenario):
    """U = -k3 (y - q*3): the meter's own law in mode 3, on the measured outlet flow."""
    k = scenario.get("control.gains")[2]
    m = scenario.get("modes[2]")
    rho_m, gamma = scenario.get("segment.rho_max"), scenario.get("segment.gamma")
    q_star = m["rho_star"] * m["v_f"] * (1 - (m["rho_star"] / rho_m) ** gamma)
    return lambda obs: np.array([-k * (obs[0] - q_star)], dtype=np.float32)


def evaluate(env, policy, episodes):
    """Mean return, alarms raised and final time over `episodes` seeded episodes."""
    returns, alarms = [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=100 + ep)
        total, raised, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            raised += info["alarm_raised"]
            done = terminated or truncated
        returns.append(total)
        alarms.append(raised)
    return float(np.mean(returns)), float(np.mean(alarms)), info["t"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--dx", type=float, default=10.0, help="plant cell size [m]")
    ap.add_argument("--train", action="store_true", help="train PPO (stable-baselines3)")
    ap.add_argument("--timesteps", type=int, default=20_000)
    a = ap.parse_args()

    scenario = rampguard.Scenario.preset("fdi")
    scenario.set("numerics.dx", a.dx)
    scenario.set("numerics.order", 1)
    env = gym.make("rampguard/RampMetering-v0", scenario=scenario)
    rng = np.random.default_rng(0)
    policies = {
        "random": lambda obs: rng.uniform(-1, 1, size=1).astype(np.float32),
        "proportional": proportional(scenario),
    }
    if a.train:
        from stable_baselines3 import PPO  # optional

        model = PPO("MlpPolicy", env, verbose=0, seed=0).learn(total_timesteps=a.timesteps)
        policies["ppo"] = lambda obs: model.predict(obs, deterministic=True)[0]
    print(f"{'policy':<14} {'mean return [veh s]':>20} {'alarms/episode':>15} {'t_end [s]':>10}")
    for name, policy in policies.items():
        ret, alarms, t = evaluate(env, policy, a.episodes)
        print(f"{name:<14} {ret:>20.1f} {alarms:>15.1f} {t:>10.0f}")


if __name__ == "__main__":
    main()
