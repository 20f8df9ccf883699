"""rampguard.sumo on SUMO traffic: the nominal twin is identical, an FDI changes the ramp's
releases after its effective time and not before, and ``rampguard fit`` on nominal SUMO loop
data recovers the drivers' free-flow speed.

Needs the sumo extra (``pip install ./python[sumo]``): marked ``sumo`` and skipped without it,
except under ``RAMPGUARD_REQUIRE_SUMO=1`` (``.ci/run`` step 6), where a missing SUMO fails."""

import importlib.util
import json
import math
import os

import pytest

import rampguard

from conftest import cli

HAVE_SUMO = all(importlib.util.find_spec(m) is not None for m in ("sumo", "libsumo"))
REQUIRE = os.environ.get("RAMPGUARD_REQUIRE_SUMO") == "1"

pytestmark = [
    pytest.mark.sumo,
    pytest.mark.skipif(not HAVE_SUMO and not REQUIRE,
                       reason="needs the sumo extra: pip install ./python[sumo]"),
]


def short(preset="fdi-sensors", t_end=450.0, **sets):
    sc = rampguard.Scenario.preset(preset)
    sc.set("numerics.t_end", t_end)
    for k, v in sets.items():
        sc.set(k.replace("__", "."), v)
    return sc


def side(sc, tmp_path, seed, name):
    """One SUMO run (no twin) of the prepared scenario: its trace."""
    from rampguard.sumo import cosim, network, road

    sc = cosim.prepare(sc)
    doc = cosim._toml(sc)
    d = tmp_path / name
    net = network.build(str(d), 1000.0, [100.0, 1000.0])
    dem = cosim.demand_of(doc, 450.0)
    routes = d / "routes.rou.xml"
    routes.write_text(road.routes_xml(dem, 800.0, 3))
    tr, _ = cosim.run_side(sc, net, str(routes), seed, 300.0, None, detect=False)
    return tr


def test_the_sumo_run_is_deterministic_per_seed(tmp_path):
    """Same seed: identical readings, commands and releases; another seed: other readings (the
    check is not vacuous)."""
    sc = short(attack__kind="none")
    a = side(sc, tmp_path, 5, "a")
    b = side(sc, tmp_path, 5, "b")
    c = side(sc, tmp_path, 6, "c")
    assert a.delivered == b.delivered and a.rate == b.rate and a.releases == b.releases
    assert len(a.releases) > 40  # the light releases: ~0.2 veh/s over 450 s
    assert a.delivered != c.delivered


def test_nominal_run_has_an_identical_twin(tmp_path):
    from rampguard.sumo import run_case

    s = run_case(short(attack__kind="none"), str(tmp_path / "nom"), seed=3)
    rec = s["sumo"]
    assert rec["twin_check"]["identical"] and rec["effective_s"] is None
    assert rec["causal_bound_s"] is None and rec["releases"] == rec["releases_twin"]
    assert rec["seed"] == 3 and s["seed"] == 3
    on_disk = json.loads((tmp_path / "nom" / "summary.json").read_text())
    assert on_disk["sumo"]["seed"] == 3 and "detection" in on_disk


def test_fdi_changes_the_releases_after_the_onset_only(tmp_path):
    from rampguard.sumo import cosim, network, road

    sc = cosim.prepare(short())
    doc = cosim._toml(sc)
    d = tmp_path / "fdi"
    net = network.build(str(d), 1000.0, [100.0, 1000.0])
    routes = d / "routes.rou.xml"
    routes.write_text(road.routes_xml(cosim.demand_of(doc, 450.0), 800.0, 3))
    twin_sc = sc.copy()
    twin_sc.set("attack.kind", "none")
    att, _ = cosim.run_side(sc, net, str(routes), 2, 300.0, None, detect=False)
    twin, _ = cosim.run_side(twin_sc, net, str(routes), 2, 300.0, None, detect=False)
    te = att.effective
    assert te == 300.0 and twin.effective is None
    pre = [x for x in att.releases if x < te]
    assert pre == [x for x in twin.releases if x < te] and len(pre) > 20
    assert [x for x in att.releases if x >= te] != [x for x in twin.releases if x >= te]
    # the law of mode 2 (q* 0.84 veh/s) meters harder than mode 3's on the same readings
    post = [i for i, t in enumerate(att.t) if t >= te]
    assert sum(att.rate[i] for i in post) < sum(twin.rate[i] for i in post)
    check = cosim.twin_check(att, twin, te)
    assert check["identical"]
    bound = cosim.first_departure(att, twin)
    assert te < bound < math.inf


def test_fit_recovers_the_free_flow_speed(tmp_path, rampguard_bin):
    """Drivers' desired speed is the speed factor x 32 m/s (1.0 / 0.875 / 0.75 for modes
    3 / 2 / 1): the fitted v_f lies within 10 % of it (Krauss' dawdling, sigma 0.5, lowers the
    speeds a little), and the modes keep their order."""
    from rampguard.sumo import fit_model

    sc = short(t_end=600.0)
    fitted, rec = fit_model(sc, str(tmp_path / "fit"), seeds=[11])
    vf = {int(k): v["v_f"] for k, v in rec["modes"].items()}
    for mode, want in ((3, 32.0), (2, 28.0), (1, 24.0)):
        assert abs(vf[mode] - want) <= 0.10 * want, (mode, vf[mode])
    assert vf[1] < vf[2] < vf[3]
    assert fitted.get("modes[2].v_f") == pytest.approx(vf[3])
    assert rec["commands"][0].startswith("rampguard fit ")
    # the extension's fit is the command line's: the same fragment, byte for byte
    csv = tmp_path / "fit" / "fit_mode3.csv"
    cli_frag = tmp_path / "cli.toml"
    cli("fit", str(csv), "--mode", "3", "--out", str(cli_frag))
    assert cli_frag.read_text() == (tmp_path / "fit" / "fit_mode3.toml").read_text()
    # valid, with the warnings that SUMO's free flow is not the paper's congested regime
    warnings = fitted.validate()
    assert len(warnings) == 3 and all("not congested" in w for w in warnings), warnings
