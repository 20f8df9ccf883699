"""Simulation: step by step, the state, the detector at each step, an external controller."""

import numpy as np
import pytest

import rampguard
from rampguard import Scenario, Simulation

from conftest import FAST, scenario as fast


def test_stepping_to_the_end_is_the_run():
    sc = fast()
    sim = Simulation(sc, seed=4)
    samples = []
    while True:
        s = sim.step()
        if s is None:
            break
        samples.append(s)
    assert sim.done and len(samples) == sim.steps + 1
    run = rampguard.run(sc, seed=4)
    assert sim.summary() == run.summary
    assert sim.alarms == run.summary["detection"]["alarms"]
    # each step carries the detector's residuals and alarm
    s = samples[-1]
    assert set(s["residuals"]) == {"zeta_1", "zeta_2", "zeta_3"}
    assert s["r"] == min(abs(z) for z in s["residuals"].values())
    assert s["hypothesis"] in {"1", "2", "3"}
    raised = [b["t"] for a, b in zip(samples, samples[1:]) if b["alarm"] and not a["alarm"]]
    raised = ([samples[0]["t"]] if samples[0]["alarm"] else []) + raised
    assert raised == sim.alarms
    assert samples[1]["t"] == pytest.approx(sim.dt)
    assert set(s["readings"]) == {"flow_1000m"} and s["readings"]["flow_1000m"] == s["y_meas"]


def test_state_is_rho_and_v_per_cell():
    sim = Simulation(fast(), seed=1)
    rho, v = sim.state()
    assert rho.shape == v.shape == (100,) and rho.dtype == np.float64
    assert np.all(rho > 0) and np.all(v > 0)
    assert sim.x().shape == (100,)
    sim.run(until=50.0)
    assert sim.t == pytest.approx(50.0, abs=sim.dt)
    rho2, _ = sim.state()
    assert not np.array_equal(rho, rho2)
    rho2[:] = 0  # a copy: the simulation is unaffected
    assert np.all(sim.state()[0] > 0)


def law_of_mode_3(sc):
    s = rampguard.run(sc, detect=False).summary
    k = s["modes"][2]["k"]
    q_star = s["modes"][2]["q_star"]
    return lambda y: -k * (y - q_star)


@pytest.mark.parametrize("attack", ["none", "fdi"])
def test_an_external_controller_sending_the_law_is_the_run(attack):
    sc = fast(attack__kind=attack)
    law = law_of_mode_3(sc)
    sim = Simulation(sc, seed=9)
    assert sim.ramp_rate is None
    while not sim.done:
        y = sim.sense()["flow_1000m"]
        sim.set_ramp_rate(law(y))
        sim.step()
    # the meter's own law and FDI on the controller's channel give the batch run; with an
    # external controller the causal bound stays the transport reference (its nominal twin
    # would need the controller's commands without the attack), so those keys differ
    got, want = sim.summary(), rampguard.run(sc, seed=9).summary
    bound_keys = {"causal_bound", "earliest_visible_s", "causal_delay_s", "first_causal_alarm_s",
                  "alarms_before_bound", "detected"}
    if attack == "none":
        assert got == want
    else:
        assert got["detection"]["causal_bound"] == "transport"
        assert want["detection"]["causal_bound"] == "measured"
        for s in (got, want):
            for k in bound_keys:
                s["detection"].pop(k)
        assert got == want


def test_set_ramp_rate_replaces_the_law_and_is_checked():
    sc = fast(control__u_min=-0.2, control__u_max=0.3, attack__kind="none")
    sim = Simulation(sc, seed=1)
    sim.set_ramp_rate(0.25)
    assert sim.ramp_rate == 0.25
    s = sim.step()
    assert s["u_applied"] == 0.25 and s["u_nominal"] == 0.25
    assert s["q_in"] == s["q_s"] + 0.25
    sim.set_ramp_rate(5.0)  # clamped by the meter
    assert sim.step()["u_applied"] == 0.3
    with pytest.raises(ValueError, match="finite"):
        sim.set_ramp_rate(float("nan"))
    assert sim.ramp_rate == 0.3


def test_a_diverging_loop_is_traffic_not_a_breakdown():
    # the paper's positive-feedback sign with a large gain diverges: the road fills to the cap
    # and empties to vacuum in turns; vacuum is a valid ARZ state, so the run completes and
    # conserves vehicles (SimulationError is kept for a numerical breakdown)
    sc = fast("nominal", control__sign="paper", control__allow_unstable=True,
              control__gains=[9.0, 9.0, 9.0])
    sim = Simulation(sc, seed=1, detect=False)
    sim.run()
    assert sim.done
    assert sim.summary()["conservation"]["relative_error"] <= 1e-10
