"""The step rule's network bounds taken on the device from a simulation's lists
(engine/network.py) against the host's pair search (engine/timestep.py): the same power
iteration from the same start vector over the same pairs, so the same bound to rounding.
On the CPU the simulations keep the host's bound; here the device's is asked for."""
import numpy as np
import pytest

from grfsim import Body, Simulation
from grfsim.engine import network, timestep
from grfsim.engine.setup import default_force
from conftest import random_body_arrays


def _body(n=400, seed=7, c=0.5, size=1.0, shift=0.0):
    x, r = random_body_arrays(n, seed=seed, packing=0.8)
    x, r = x * size + shift, r * size
    return Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8 * (1 + 0.2 * np.sin(np.arange(n))), k_t=20.9,
                c_c=c, c_t=0.6 * c, beta=50.0, attraction_ratio=1.5)


def test_device_bounds_equal_the_hosts(monkeypatch):
    body = _body()
    sim = Simulation(body, device="cpu", precision="float64")
    sim.step(20)  # (the state sorted by cell: the device's order is not the body's)
    now = sim.to_body()
    force = default_force(body)
    host_w = timestep.network_frequency(now, sim.units, force.without_damping())
    host_c = timestep.network_damping_rate(now, sim.units, force, ())
    assert not network.applies(sim)  # the CPU keeps the host's bound
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    assert network.applies(sim)
    assert network.network_frequency(sim) == pytest.approx(host_w, rel=1e-9)
    assert network.network_damping_rate(sim) == pytest.approx(host_c, rel=1e-9)
    assert host_w > 0 and host_c > 0


def test_fire_takes_its_stability_bound_from_its_lists(monkeypatch):
    """FIRE's largest step (from the network frequency) is the same taken either way."""
    body = _body(300, seed=3)
    force = default_force(body).without_damping()
    host = Simulation(body, force=force, device="cpu", precision="float64", method="fire")
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    dev = Simulation(body, force=force, device="cpu", precision="float64", method="fire")
    assert dev.integrator.dt_max == pytest.approx(host.integrator.dt_max, rel=1e-9)
    assert dev.rebuilds == host.rebuilds == 1  # (the lists the bound built are the set-up's)
    dev.step(50)
    host.step(50)
    assert np.allclose(dev.positions(), host.positions(), rtol=0, atol=1e-6)


def test_a_damping_refresh_takes_the_device_bound(monkeypatch):
    """A rebuild whose listed pairs have grown takes the damping bound again: from the lists
    where the device's bound applies, the host's value to rounding."""
    body = _body(300, seed=5, c=5.0)  # (dashpots strong enough for the step rule to bound them)
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    sim = Simulation(body, device="cpu", precision="float64")
    assert sim.network_damping_rate is not None
    before = sim.damping_refreshes
    seen = []
    device_rate = network.network_damping_rate
    monkeypatch.setattr(network, "network_damping_rate", lambda s: seen.append(device_rate(s)) or seen[-1])
    monkeypatch.setattr(timestep, "refreshed_damping", None)  # (the host's refresh must not run)
    sim._refresh_pairs = 0  # (as if the lists had grown past the refresh's threshold)
    sim.rebuild()
    assert sim.damping_refreshes == before + 1 and len(seen) == 1
    host = timestep.network_damping_rate(sim.to_body(), sim.units, default_force(body), ())
    assert seen[0] == pytest.approx(host, rel=1e-9)
    assert sim.network_damping_rate >= seen[0] + sim.drag


def test_a_damped_simulation_takes_its_first_bound_from_its_lists(monkeypatch):
    """At set-up the dashpot network's bound, where due, comes from the lists (built for it
    first): the host's bound and step to rounding."""
    body = _body(300, seed=9, c=40.0)  # (dashpots that set the step: rate dt = 1.5)
    host = Simulation(body, device="cpu", precision="float64")
    monkeypatch.setattr(timestep, "network_damping_rate", None)  # (the host's bound must not run)
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    dev = Simulation(body, device="cpu", precision="float64")
    assert host.network_damping_rate is not None and host.dt_limited_by == dev.dt_limited_by == "damping"
    assert dev.network_damping_rate == pytest.approx(host.network_damping_rate, rel=1e-9)
    assert dev.dt == pytest.approx(host.dt, rel=1e-9)
    # the lists built for the bound are the set-up's: built once, the refresh's threshold set
    assert dev.rebuilds == host.rebuilds == 1 and dev._refresh_pairs == host._refresh_pairs > 0


def test_an_ensembles_bodies_each_get_their_own_bound(monkeypatch):
    """In an ensemble each body's damping bound comes from the shared lists, the iteration
    on that body's particles alone in its own units: each body's host bound to rounding."""
    from grfsim.engine.ensemble import Ensemble

    bodies = [_body(250, seed=11, c=5.0), _body(200, seed=12, c=3.0, size=1.7, shift=100.0)]  # another D0, apart
    ens = Ensemble(bodies, device="cpu", precision="float64")
    ens.step(10)
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    now = ens.member_bodies()
    for b in range(2):
        host = timestep.network_damping_rate(now[b], ens.member_units[b], ens.force, ens.member_walls[b])
        assert network.network_damping_rate(ens, member=b) == pytest.approx(host, rel=1e-9)
    assert ens.member_units[0].D0 != ens.member_units[1].D0
    # a refresh (as if a body's listed pairs had grown) takes it from the lists, not the host
    monkeypatch.setattr(timestep, "refreshed_damping", None)
    before = ens.damping_refreshes
    damped = sum(c.network_damping_rate is not None for c in ens.choices)
    ens._pairs_bound = [0.0, 0.0]
    ens.rebuild()
    assert damped >= 1 and ens.damping_refreshes == before + damped


def test_an_ensembles_first_bounds_come_from_its_lists(monkeypatch):
    """At set-up each body's pending network bound comes from the shared lists: the host's
    bound and step for each body to rounding, one body's step set by it."""
    from grfsim.engine.ensemble import Ensemble

    bodies = [_body(250, seed=13, c=40.0), _body(200, seed=14, c=5.0, size=1.7, shift=100.0)]
    host = Ensemble(bodies, device="cpu", precision="float64")
    monkeypatch.setattr(timestep, "network_damping_rate", None)  # (the host's bound must not run)
    monkeypatch.setattr(network, "ON_DEVICES", ("cpu",))
    dev = Ensemble(bodies, device="cpu", precision="float64")
    for h, d in zip(host.choices, dev.choices):
        assert not d.network_pending and (d.network_damping_rate is None) == (h.network_damping_rate is None)
        if h.network_damping_rate is not None:
            assert d.network_damping_rate == pytest.approx(h.network_damping_rate, rel=1e-9)
        assert d.dt == pytest.approx(h.dt, rel=1e-9) and d.limited_by == h.limited_by
    assert host.choices[0].limited_by == "damping"
    assert np.allclose(dev.body_dt, host.body_dt, rtol=1e-9, atol=0)
    assert dev.rebuilds == host.rebuilds == 1 and dev._pairs_bound == host._pairs_bound
