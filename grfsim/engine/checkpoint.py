"""A simulation's whole dynamic state, taken at a sample and put back into a simulation
built the same way (the same body, spec and options), so that the steps after it are the
steps an uninterrupted run takes, bit for bit on the CPU.

What the constructor derives from the stage's input (dt's bounds, FIRE's dt_max and dt_min
and parameters, the material, the walls, the guard's reference) is rebuilt by building the
simulation again; ``capture`` holds what the steps change: the state in its device order
(the particle order of the last re-sort, ``ids``) with the integrator's carried
accelerations, the neighbour lists as last built (their order and contents decide the
force sums' order) and the skin rule's countdown, FIRE's device state, the device and host
clocks, the step count, dt and the damping refresh's state, the walls' force sums and the
guard's running state."""
from __future__ import annotations

import numpy as np
import warp as wp

from .diagnostics import Diagnostics

LIST_COUNTS = ("builds", "one_pass_builds", "overflows", "steps_to_check")


def capture(sim) -> tuple[dict, dict]:
    """(arrays, scalars) of ``sim`` now: numpy arrays and JSON-able values."""
    st, L, ws = sim.state, sim.lists, sim.wall_set
    arrays = {"x": st.x.numpy(), "v": st.v.numpy(), "a1": st.a1.numpy(), "ids": st.ids.numpy(),
              "clock": sim.clock.numpy(), "x_build": L.x_build.numpy(), "start": L.struct.start.numpy(),
              "nbr": L.struct.nbr.numpy(), "count": L.struct.count.numpy(),
              "wall_device_force": ws.struct.force.numpy(),
              "wall_sum": ws._sum, "wall_steps": ws._steps, "wall_pending": ws._pending}
    if st.image is not None:
        arrays["image"] = st.image.numpy()
    if L.pair_once:
        arrays.update(half_start=L.half.start.numpy(), half_nbr=L.half.nbr.numpy(), half_count=L.half.count.numpy(),
                      slots=L.slots.numpy())
    own_arrays, own_scalars = sim.integrator.capture()  # (FIRE's state and step bounds)
    arrays.update(own_arrays)
    g = sim.guard
    scalars = {"step_count": sim.step_count, "t": sim.t, "dt": sim.dt, "dt_limited_by": sim.dt_limited_by,
               "network_damping_rate": sim.network_damping_rate, "damping_refreshes": sim.damping_refreshes,
               "refresh_pairs": sim._refresh_pairs, "min_gap": sim._min_gap, "counts_known": L._counts_known,
               **{k: getattr(L, k) for k in LIST_COUNTS},
               "guard": {"wall_work": g.wall_work, "min_gap": g.min_gap, "last": dict(g.last.__dict__)}}
    scalars.update(own_scalars)
    return arrays, scalars


def _put(dst: wp.array, src: np.ndarray) -> wp.array:
    """``src`` into ``dst`` (same length), or a new array of ``dst``'s type where the length differs."""
    new = wp.array(np.ascontiguousarray(src), dtype=dst.dtype, device=dst.device)
    if new.shape != dst.shape:
        return new
    wp.copy(dst, new)
    return dst


def restore(sim, arrays: dict, scalars: dict) -> None:
    """Put a state ``capture`` took back into ``sim``, a simulation built as the captured one was."""
    st, L, ws = sim.state, sim.lists, sim.wall_set
    # the per-particle material travels with the sort: take the captured order by a sort
    where = np.empty(st.n, dtype=np.int64)
    where[st.ids.numpy()] = np.arange(st.n)
    perm = wp.array(where[np.asarray(arrays["ids"])].astype(np.int32), dtype=wp.int32, device=st.device)
    st.sort(perm, L.counts)
    for name in ("x", "v", "a1", "ids") + (("image",) if st.image is not None else ()):
        _put(getattr(st, name), arrays[name])
    _put(sim.clock, arrays["clock"])
    _put(L.x_build, arrays["x_build"])
    for name in ("start", "nbr", "count"):
        setattr(L.struct, name, _put(getattr(L.struct, name), arrays[name]))
    if L.pair_once:
        for name in ("start", "nbr", "count"):
            setattr(L.half, name, _put(getattr(L.half, name), arrays["half_" + name]))
        L.slots = _put(L.slots, arrays["slots"])
        if L.pair_buffer.shape[0] != L.half.nbr.shape[0]:  # (scratch, sized with the half lists)
            L.pair_buffer = wp.zeros(L.half.nbr.shape[0], dtype=L.pair_buffer.dtype, device=st.device)
    _put(ws.struct.force, arrays["wall_device_force"])
    ws._sum[...] = arrays["wall_sum"]
    ws._steps[...] = arrays["wall_steps"]
    ws._pending[...] = arrays.get("wall_pending", 0)  # (a checkpoint from before lazy sums had none)
    sim.integrator.restore(arrays, scalars)
    sim.step_count, sim.t, sim._dt = int(scalars["step_count"]), float(scalars["t"]), float(scalars["dt"])
    sim.dt_limited_by, sim.network_damping_rate = scalars["dt_limited_by"], scalars["network_damping_rate"]
    sim.damping_refreshes, sim._refresh_pairs = scalars["damping_refreshes"], scalars["refresh_pairs"]
    sim._min_gap = scalars["min_gap"]
    L._counts_known = bool(scalars["counts_known"])
    for k in LIST_COUNTS:
        setattr(L, k, int(scalars[k]))
    g = scalars["guard"]
    sim.guard.wall_work, sim.guard.min_gap, sim.guard.last = g["wall_work"], g["min_gap"], Diagnostics(**g["last"])
    sim.integrator.invalidate()  # recorded steps point at the arrays as they were
