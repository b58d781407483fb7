"""Fits of a measure against body size (bench/delta_size.py): a power law with its exponent's
interval, whether it levels off, and where GRF crosses CP.

Data: per-seed values y_ij > 0 at sizes n_ij (size i, seed j).  All fits are on log y
against log n, so a seed's scatter counts as a relative error.

- ``power_law``: ordinary least squares of log y on log n over every seed (a seed is a
  point); the exponent's 95% interval from the t distribution (N - 2 degrees of freedom)
  and, separately, from a bootstrap over seeds (seeds resampled with replacement within each
  size, refit, 2.5-97.5 percentiles).  Lack of fit: the F test of the residual about the
  line against the scatter of seeds within sizes (needs 3 sizes or more).
- ``floor``: log y = log(a n^b + c), c >= 0, b <= 0, the same points.  The measure is said
  to level off when the power law's lack of fit is significant (p < 0.05), the floor model
  removes it (its own lack of fit not significant; with three sizes it passes through the
  three size means and has none) and its floor carries at least a tenth of the value at
  the largest size (the levelling shows within the measured range).  c's bootstrap
  interval is reported beside it.
- ``crossing``: where the GRF power law meets the CP curve (CP is one body per size: its
  points joined log-log, no interval of its own); the interval from the GRF bootstrap.
  Reported only within the measured range of n; otherwise "not within the measured range".
- ``versus_cp``: at each size, the GRF seeds against CP's one value: mean difference and a
  one-sample t interval (CP taken as exact).
"""
from __future__ import annotations

import math

import numpy as np

BOOT = 2000
FLOOR_BOOT = 400  # the floor fit is nonlinear: fewer draws
RNG_SEED = 12345


def _ols(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Slope, intercept, residual sum of squares of y on x."""
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    return float(coef[0]), float(coef[1]), float(r @ r)


def _groups(n: np.ndarray) -> list[np.ndarray]:
    """Indices of the points of each size (sizes grouped within 10% of each other)."""
    order = np.argsort(n)
    groups, cur = [], [order[0]]
    for k in order[1:]:
        if n[k] < 1.1 * n[cur[0]]:
            cur.append(k)
        else:
            groups.append(np.array(cur))
            cur = [k]
    groups.append(np.array(cur))
    return groups


def _pure_error(ly: np.ndarray, groups) -> tuple[float, int]:
    ss = sum(float(np.sum((ly[g] - ly[g].mean()) ** 2)) for g in groups)
    return ss, len(ly) - len(groups)


def _boot_indices(groups, rng) -> np.ndarray:
    return np.concatenate([rng.choice(g, size=len(g), replace=True) for g in groups])


def power_law(n, y) -> dict | None:
    """y = a n^b over per-seed points (see the module docstring); None with < 2 sizes."""
    from scipy import stats

    n, y = np.asarray(n, float), np.asarray(y, float)
    keep = (n > 0) & (y > 0) & np.isfinite(y)
    n, y = n[keep], y[keep]
    groups = _groups(n) if n.size else []
    if len(groups) < 2:
        return None
    lx, ly = np.log(n), np.log(y)
    b, la, ssr = _ols(lx, ly)
    N, k = len(ly), len(groups)
    out = {"points": N, "sizes": k, "exponent": b, "prefactor": math.exp(la), "rss": ssr}
    if N > 2:
        sxx = float(np.sum((lx - lx.mean()) ** 2))
        se = math.sqrt(ssr / (N - 2) / sxx)
        tq = float(stats.t.ppf(0.975, N - 2))
        out |= {"exponent_se": se, "exponent_ci95_t": [b - tq * se, b + tq * se]}
    rng = np.random.default_rng(RNG_SEED)
    boots = []
    for _ in range(BOOT):
        idx = _boot_indices(groups, rng)
        boots.append(_ols(lx[idx], ly[idx])[:2])
    boots = np.array(boots)
    out["exponent_ci95_boot"] = np.percentile(boots[:, 0], [2.5, 97.5]).tolist()
    out["_boot"] = boots  # slopes and intercepts, for the crossing (not written)
    ss_pe, df_pe = _pure_error(ly, groups)
    out |= {"pure_error_ss": ss_pe, "pure_error_df": df_pe}
    if k >= 3 and df_pe > 0 and ss_pe > 0:
        df_lof = k - 2
        F = ((ssr - ss_pe) / df_lof) / (ss_pe / df_pe)
        out |= {"lack_of_fit_F": F, "lack_of_fit_p": float(stats.f.sf(F, df_lof, df_pe))}
    return out


def _floor_fit(lx, ly):
    """Least squares of log y = log(a e^(b lx) + c), c >= 0, b <= 0: (a, b, c, rss)."""
    from scipy.optimize import least_squares

    b0, la0, _ = _ols(lx, ly)

    def res(p):
        la, b, lc = p
        return np.logaddexp(la + b * lx, lc) - ly

    def jac(p):
        la, b, lc = p
        w = 1.0 / (1.0 + np.exp(lc - la - b * lx))  # the power law's share of the model
        return np.column_stack([w, w * lx, 1.0 - w])

    best = None
    for lc0 in (np.min(ly) - 3.0, np.min(ly) - 0.5):
        r = least_squares(res, [la0, min(b0, -0.05), lc0], jac=jac, bounds=([-50, -5, -50], [50, 0, 50]))
        if best is None or r.cost < best.cost:
            best = r
    la, b, lc = best.x
    return math.exp(la), float(b), math.exp(lc), 2.0 * float(best.cost)


def floor(n, y, pl: dict) -> dict | None:
    """The power law + floor against the power law (see the module docstring)."""
    from scipy import stats

    n, y = np.asarray(n, float), np.asarray(y, float)
    keep = (n > 0) & (y > 0) & np.isfinite(y)
    n, y = n[keep], y[keep]
    groups = _groups(n)
    if pl is None or len(groups) < 3:
        return None
    lx, ly = np.log(n), np.log(y)
    a, b, c, rss = _floor_fit(lx, ly)
    ss_pe, df_pe = pl["pure_error_ss"], pl["pure_error_df"]
    out = {"prefactor": a, "exponent": b, "floor": c, "rss": rss}
    if len(groups) > 3 and df_pe > 0 and ss_pe > 0:
        F = ((rss - ss_pe) / (len(groups) - 3)) / (ss_pe / df_pe)
        out |= {"lack_of_fit_F": F, "lack_of_fit_p": float(stats.f.sf(F, len(groups) - 3, df_pe))}
    rng = np.random.default_rng(RNG_SEED + 1)
    cs = [_floor_fit(lx[idx], ly[idx])[2] for idx in (_boot_indices(groups, rng) for _ in range(400))]
    lo, hi = np.percentile(cs, [2.5, 97.5])
    out["floor_ci95_boot"] = [float(lo), float(hi)]
    lof = pl.get("lack_of_fit_p")
    floor_ok = out.get("lack_of_fit_p", 1.0) >= 0.05
    top = float(np.exp(np.mean(ly[groups[-1]])))  # the largest size's (geometric) mean
    out["floor_share_at_largest"] = c / top
    out["levels_off"] = bool(lof is not None and lof < 0.05 and floor_ok and c >= 0.1 * top)
    return out


def crossing(pl: dict, cp_n, cp_y) -> dict:
    """Where the GRF power law meets CP's curve (joined log-log) within CP's measured range."""
    cp_n, cp_y = np.asarray(cp_n, float), np.asarray(cp_y, float)
    o = np.argsort(cp_n)
    cp_n, cp_y = cp_n[o], cp_y[o]
    if pl is None or cp_n.size < 2:
        return {"status": "not enough sizes"}
    lo, hi = float(cp_n[0]), float(cp_n[-1])
    grid = np.exp(np.linspace(math.log(lo), math.log(hi), 2001))
    lcp = np.interp(np.log(grid), np.log(cp_n), np.log(cp_y))

    def cross(b, la):
        d = la + b * np.log(grid) - lcp  # GRF - CP in log
        s = np.nonzero(np.diff(np.sign(d)) != 0)[0]
        if s.size == 0:
            return None, bool(d[0] > 0)
        i = s[0]
        t = d[i] / (d[i] - d[i + 1])
        return float(math.exp(math.log(grid[i]) + t * (math.log(grid[i + 1]) - math.log(grid[i])))), None

    n0, above = cross(pl["exponent"], math.log(pl["prefactor"]))
    boots = [cross(b, la)[0] for b, la in pl["_boot"]]
    inside = [x for x in boots if x is not None]
    out = {"range": [lo, hi], "bootstrap_share_crossing": len(inside) / len(boots)}
    if n0 is None:
        out["status"] = "not within the measured range"
        out["grf_above_cp_throughout"] = above
    else:
        out["status"] = "within the measured range"
        out["n"] = n0
    if len(inside) >= 0.5 * len(boots):
        out["n_ci95_boot"] = np.percentile(inside, [2.5, 97.5]).tolist()
    return out


def versus_cp(values, cp_value: float) -> dict:
    """GRF seeds against CP's one value at one size: mean difference, its t interval, p."""
    from scipy import stats

    v = np.asarray(values, float)
    d = v - cp_value
    out = {"seeds": int(v.size), "grf_mean": float(v.mean()), "cp": float(cp_value), "diff_mean": float(d.mean())}
    if v.size > 1:
        se = float(np.std(d, ddof=1) / math.sqrt(v.size))
        tq = float(stats.t.ppf(0.975, v.size - 1))
        out |= {"diff_se": se, "diff_ci95": [out["diff_mean"] - tq * se, out["diff_mean"] + tq * se],
                "p": float(2 * stats.t.sf(abs(out["diff_mean"]) / se, v.size - 1)) if se > 0 else 0.0}
    return out


def public(d: dict | None) -> dict | None:
    """A fit without its private (bootstrap) arrays, for JSON."""
    return None if d is None else {k: v for k, v in d.items() if not k.startswith("_")}
