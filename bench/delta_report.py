"""bench/delta_size.py's text: the table by measure and size, and the fits."""
from __future__ import annotations

LABEL = {("linear", None): "linear delta (%)", ("tensor", None): "tensor isotropy index (%)",
         ("dynamic", "quasi_static"): "dynamic delta, quasi-static (%)", ("dynamic", "thesis"): "dynamic delta, thesis protocol (%)",
         ("fabric", None): "contact fabric anisotropy", ("bond_fabric", None): "bond fabric anisotropy",
         ("tensor_held", None): "tensor index, soft spots held (%)"}


def _g(x, fmt="{:.3g}"):
    return "-" if x is None else fmt.format(x)


def print_table(sm: list[dict]) -> None:
    print(f"{'measure':>34} {'scale':>6} {'n':>8} {'GRF mean ± sd (cured seeds)':>30} {'not cured':>10} {'CP':>9} "
          f"{'cure':>11} {'fit':>4}  device · commit")
    for x in sm:
        g = "-" if x["grf_mean"] is None else f"{x['grf_mean']:.4g} ± {_g(x['grf_sd'])} ({x['cured_seeds']})"
        nc = ", ".join(f"{v:.3g}" for v in x["grf_not_cured"]) or "-"
        cp = _g(x["cp"], "{:.4g}") + ("" if x["cp_cured"] in (None, True) else "*")
        print(f"{LABEL[(x['measure'], x['protocol'])]:>34} {x['scale']:>6g} {_g(x['n'], '{}'):>8} {g:>30} {nc:>10} "
              f"{cp:>9} {x['cure']:>11} {'yes' if x['fit'] else 'no':>4}  {x['device']} · {','.join(x['commits'])}")


def _ci(v):
    return "-" if v is None else f"[{v[0]:.3g}, {v[1]:.3g}]"


def print_fits(ft: dict) -> None:
    for key, f in ft.items():
        pl, fl, cp, cr = f["grf_power_law"], f["grf_floor"], f["cp_power_law"], f["crossing"]
        print(f"\n{key}:")
        if pl:
            print(f"  GRF power law: exponent {pl['exponent']:.3f}, t 95% {_ci(pl.get('exponent_ci95_t'))}, "
                  f"bootstrap 95% {_ci(pl.get('exponent_ci95_boot'))} ({pl['points']} points, {pl['sizes']} sizes)"
                  + (f"; lack of fit F {pl['lack_of_fit_F']:.3g}, p {pl['lack_of_fit_p']:.3g}" if "lack_of_fit_p" in pl
                     else "; lack of fit: needs 3 sizes"))
        if fl:
            print(f"  GRF power law + floor: floor {fl['floor']:.3g} (bootstrap 95% {_ci(fl['floor_ci95_boot'])}), "
                  f"{fl['floor_share_at_largest']:.2f} of the largest size's value, exponent {fl['exponent']:.3f}; "
                  f"levels off: {'yes' if fl['levels_off'] else 'no'}")
        if cp:
            print(f"  CP power law: exponent {cp['exponent']:.3f}, t 95% {_ci(cp.get('exponent_ci95_t'))} "
                  f"({cp['points']} sizes)")
        if cr:
            at = f"n = {cr['n']:.3g}" if "n" in cr else cr["status"]
            print(f"  GRF crosses CP: {at}, bootstrap 95% {_ci(cr.get('n_ci95_boot'))}, share of bootstrap fits "
                  f"crossing in {_ci(cr.get('range'))}: {cr.get('bootstrap_share_crossing', 0):.2f}")
        for v in f["grf_versus_cp"]:
            print(f"  scale {v['scale']:g}: GRF - CP = {v['diff_mean']:+.3g} {_ci(v.get('diff_ci95'))} "
                  f"(p {v.get('p', float('nan')):.3g}, {v['seeds']} seeds; CP {v['cp']:.3g})")
