"""Isotropy measures: the isotropic deviation of the thesis (eq. 14, SPEC section 5) and
the fabric tensor of the contacts (Satake), which needs no test."""
from __future__ import annotations

import numpy as np


def common_strain_grid(curves: list[tuple[np.ndarray, np.ndarray]], samples: int,
                       lo: float = 0.0, hi: float | None = None) -> np.ndarray:
    """N strains from ``lo`` to the smallest largest strain reached by every specimen."""
    top = min(float(np.max(e)) for e, _ in curves)
    hi = top if hi is None else min(hi, top)
    return np.linspace(lo, hi, samples)


def stress_at(strain: np.ndarray, stress: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A specimen's stress at the grid strains (interpolated along the running-maximum
    strain, so a strain measure that dithers by rounding still gives a function)."""
    e = np.maximum.accumulate(np.asarray(strain, dtype=np.float64))
    keep = np.r_[True, np.diff(e) > 0]
    return np.interp(grid, e[keep], np.asarray(stress, dtype=np.float64)[keep])


def isotropic_deviation(stresses: np.ndarray) -> np.ndarray:
    """delta_r = (100/N) sum_s 2 |s_r - s_av| / (s_r + s_av) for an (l, N) array of the
    stresses of l specimens at N common strains.  Returns (l,), in percent."""
    s = np.asarray(stresses, dtype=np.float64)
    av = s.mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        term = np.where(s + av != 0, 2.0 * np.abs(s - av) / (s + av), 0.0)
    return 100.0 * term.mean(axis=1)


def contact_pairs(position: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of touching particles, D_ij < r_i + r_j, by a cell list
    (cells of the largest diameter, vectorised numpy, O(n))."""
    x = np.asarray(position, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    n, dim = x.shape
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    h = 2.0 * float(r.max())
    cell = np.floor((x - x.min(axis=0)) / h).astype(np.int64) + 1  # a margin of one cell
    dims = cell.max(axis=0) + 2
    stride = np.cumprod(np.r_[1, dims[:-1]])
    key = cell @ stride
    order = np.argsort(key, kind="stable")
    sk = key[order]
    I, J = [], []
    for off in np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T:
        nk = key + off @ stride
        lo = np.searchsorted(sk, nk, "left")
        hi = np.searchsorted(sk, nk, "right")
        cnt = hi - lo
        i = np.repeat(np.arange(n), cnt)
        start = np.repeat(lo - np.r_[0, np.cumsum(cnt)[:-1]], cnt)
        j = order[np.arange(i.size) + start]
        keep = j > i
        i, j = i[keep], j[keep]
        d = np.linalg.norm(x[j] - x[i], axis=1)
        touch = d < r[i] + r[j]
        I.append(i[touch])
        J.append(j[touch])
    return np.concatenate(I), np.concatenate(J)


def fabric_tensor(position: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, int]:
    """Satake's fabric F = <n (x) n> over contacts (D < r_i + r_j): (dim, dim), and the
    number of contacts."""
    x = np.asarray(position, dtype=np.float64)
    i, j = contact_pairs(x, radius)
    dim = x.shape[1]
    if i.size == 0:
        return np.zeros((dim, dim)), 0
    nv = x[j] - x[i]
    nv /= np.linalg.norm(nv, axis=1)[:, None]
    return nv.T @ nv / i.size, int(i.size)


def fabric_anisotropy(F: np.ndarray) -> float:
    """Deviatoric norm of the fabric, ||F - tr(F)/d I|| / (tr(F)/d): 0 for isotropic contacts."""
    d = F.shape[0]
    iso = np.trace(F) / d
    if iso == 0:
        return float("nan")
    return float(np.linalg.norm(F - iso * np.eye(d)) / iso)


# ---- the isotropy report of a job -------------------------------------------------------------
def windows_for(target_strain: float) -> dict[str, tuple[float, float]]:
    """Strain windows of the thesis's curves, as fractions of the target strain (4%:
    toe 0-0.5% where the walls first seat, linear 0.5-2%, large strain 2-4%)."""
    e = float(target_strain)
    return {"toe": (0.0, e / 8), "linear": (e / 8, e / 2), "large": (e / 2, e)}


def deviation_on(curves: list[tuple[np.ndarray, np.ndarray]], lo: float, hi: float, samples: int):
    """delta_r over strains lo..hi (clipped to what every specimen reached); None when the
    window is empty."""
    top = min(float(np.max(e)) for e, _ in curves)
    hi = min(hi, top)
    if not hi > lo:
        return None
    grid = np.linspace(lo, hi, samples)
    S = np.array([stress_at(e, s, grid) for e, s in curves])
    return isotropic_deviation(S), (lo, hi)


def _by_angle(angles, values) -> dict[str, float]:
    return {_key(a): float(v) for a, v in zip(angles, values)}


def _key(a: float) -> str:
    return str(int(a)) if float(a).is_integer() else f"{a:g}"


def report(test: dict | None, body, specimens, target_strain: float | None = None,
           samples: int | None = None) -> dict:
    """The isotropy table of a job: the fabric anisotropy of the body and of each specimen
    (no test needed) and, with a test, the isotropic deviation of each specimen over the
    whole range and over the strain windows, on the 20%-particle strain (the thesis code's
    measure, zeroed where it first turns positive) and on the wall strain."""
    angles = [float(s.meta.get("angle", i)) for i, s in enumerate(specimens)]
    F, nc = fabric_tensor(body.position, body.radius)
    out = {"angles": angles,
           "fabric": {"body": {"anisotropy": fabric_anisotropy(F), "contacts": nc, "tensor": F.tolist()},
                      "specimens": {}}}
    for a, s in zip(angles, specimens):
        Fs, ns = fabric_tensor(s.position, s.radius)
        out["fabric"]["specimens"][_key(a)] = {"anisotropy": fabric_anisotropy(Fs), "contacts": ns,
                                               "tensor": Fs.tolist()}
    if test is None:
        out["isotropic_deviation"] = {}
        return out
    spec = test["specimens"]
    n = samples or max(len(c["stress"]) for c in spec)
    target = target_strain or max(float(np.max(c["strain_wall"])) for c in spec)
    for measure, key in (("particle", "strain"), ("wall", "strain_wall")):
        curves = [(np.asarray(c[key]), np.asarray(c["stress"])) for c in spec]
        whole = deviation_on(curves, 0.0, target, n)
        block = {"range": list(whole[1]) if whole else None,
                 "isotropic_deviation": _by_angle(angles, whole[0]) if whole else {}, "windows": {}}
        for name, (lo, hi) in windows_for(target).items():
            w = deviation_on(curves, lo, hi, max(2, n // 4))
            block["windows"][name] = {"range": list(w[1]) if w else [lo, hi],
                                      "isotropic_deviation": _by_angle(angles, w[0]) if w else {}}
        out[f"{measure}_strain"] = block
    out["isotropic_deviation"] = out["particle_strain"]["isotropic_deviation"]
    out["windows"] = out["particle_strain"]["windows"]
    out["mean_isotropic_deviation"] = float(np.mean(list(out["isotropic_deviation"].values()))) \
        if out["isotropic_deviation"] else float("nan")
    return out


# ---- is a body still one body? ---------------------------------------------------------------
def bonded_components(position: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Connected components of the bond graph (pairs with D < reach_i + reach_j, reach the
    attraction radius): a label per particle, 0..k-1, largest component first."""
    n = len(position)
    i, j = contact_pairs(position, reach)
    lab = np.arange(n)
    while True:  # min-label propagation with pointer jumping: O(log) rounds in practice
        old = lab.copy()
        m = np.minimum(lab[i], lab[j])
        np.minimum.at(lab, i, m)
        np.minimum.at(lab, j, m)
        lab = lab[lab]
        if np.array_equal(lab, old):
            break
    _, inv, counts = np.unique(lab, return_inverse=True, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inv]


def integrity(body) -> dict:
    """How many pieces a body is in: components of its bond graph (attraction range, or
    contact for a body with no attraction), the largest one's share, and the particles
    that are on their own."""
    reach = np.asarray(body.attraction_radii(), dtype=np.float64) * (1.0 + 1e-9)
    lab = bonded_components(body.position, reach)
    counts = np.bincount(lab)
    return {"components": int(len(counts)), "largest_fraction": float(counts[0] / body.n),
            "isolated_particles": int(np.sum(counts == 1))}
