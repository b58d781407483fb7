"""LAMMPS files for a grfsim body, and running LAMMPS as a subprocess.

The scene in LAMMPS's words (2D, ``units lj``: the numbers are the body's user units):

- ``atom_style sphere``; the data file gives each particle its diameter and a density.
  LAMMPS (22 Jul 2025 wheel) sets rmass = density * 4/3 pi r^3 even in 2D, so the density
  written is m / (4/3 pi r^3): the masses are grfsim's (disks: density * pi r^2).
- ``pair_style granular`` with ``hooke k_n eta_n0``, ``damping velocity`` (the damping
  force is -eta_n0 v_n, an absolute constant), ``tangential linear_nohistory 0 0`` (no
  tangential force), no rolling or twisting: the force on i is (k_n delta - eta_n0 v_n) n_ij
  for delta = r_i + r_j - |x_i - x_j| > 0, nothing otherwise, no clipping of an
  attractive dashpot force (``limit_damping`` off), as in grfsim's compression band.
  grfsim's pair constants are the series values of SPEC eq. 12: for a uniform material
  k_n = k_c / 2 and eta_n0 = c_c / 2.
- ``fix nve`` (velocity Verlet, translation only: grfsim does not rotate particles) and
  ``fix enforce2d``; ``boundary m m p`` (shrink-wrapped with the data file's box as the
  minimum: free boundaries, and a two-particle box that stays wider than the bins);
  ``neighbor SKIN bin`` with ``neigh_modify every 1 delay 0 check yes`` (rebuild once an
  atom has moved half the skin, grfsim's rule); ``comm_modify vel yes`` (the dashpot needs
  the ghosts' velocities on 2 ranks).
- Velocity Verlet with a velocity-dependent force: LAMMPS evaluates the force at x(t + dt)
  with the half-step velocity v(t + dt/2), so the dashpot lags by half a step.

``gran/hooke`` is the older, lighter pair style; its damping is per effective mass
(-m_eff gamma_n v_n), so it matches grfsim's uniform c_c only for equal masses: it is
offered as a speed reference (``--gran-hooke``), not as the same scene.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile

import numpy as np

SPHERE_VOLUME = 4.0 / 3.0 * math.pi


def write_data(path: str, position: np.ndarray, radius: np.ndarray, mass: np.ndarray,
               velocity: np.ndarray | None = None, margin: float = 1.0) -> None:
    """A 2D ``atom_style sphere`` data file: position (n, 2), radius (n,), mass (n,),
    velocity (n, 2) or None, all in the user's units; the box is the body's extent plus
    ``margin`` each side.  Written to a temporary name and renamed."""
    x = np.asarray(position, np.float64)
    n = x.shape[0]
    r = np.broadcast_to(np.asarray(radius, np.float64), (n,))
    m = np.broadcast_to(np.asarray(mass, np.float64), (n,))
    lo, hi = x.min(axis=0) - r.max() - margin, x.max(axis=0) + r.max() + margin
    head = (f"grfsim body, {n} particles\n\n{n} atoms\n1 atom types\n\n"
            f"{lo[0]:.17g} {hi[0]:.17g} xlo xhi\n{lo[1]:.17g} {hi[1]:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\n"
            "Atoms # sphere\n\n")
    rows = np.column_stack([np.arange(1, n + 1), np.ones(n), 2.0 * r, m / (SPHERE_VOLUME * r**3),
                            x[:, 0], x[:, 1], np.zeros(n)])
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(head)
        np.savetxt(fh, rows, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%.1f"])
        if velocity is not None:
            v = np.asarray(velocity, np.float64)
            fh.write("\nVelocities\n\n")
            vrows = np.column_stack([np.arange(1, n + 1), v[:, 0], v[:, 1], np.zeros((n, 4))])
            np.savetxt(fh, vrows, fmt=["%d"] + ["%.17g"] * 6)
    os.replace(tmp, path)


def input_script(data: str, *, k_n: float, damp: float, dt: float, skin: float, runs: list[int],
                 pair: str = "granular", dump: str | None = None, dump_every: int = 1) -> str:
    """The LAMMPS input: read ``data``, the contact law (``pair`` 'granular': absolute
    damping ``damp`` = eta_n0; 'gran/hooke': ``damp`` is gamma_n, per effective mass), one
    ``run`` per entry of ``runs`` (each timed by LAMMPS's own loop time), and optionally a
    dump of id, x, y, vx, vy every ``dump_every`` steps."""
    if pair == "granular":
        law = ("pair_style granular\n"
               f"pair_coeff * * hooke {k_n:.17g} {damp:.17g} tangential linear_nohistory 0.0 0.0 damping velocity\n")
    elif pair == "gran/hooke":
        law = f"pair_style gran/hooke {k_n:.17g} 0.0 {damp:.17g} 0.0 0.0 0\npair_coeff * *\n"
    else:
        raise ValueError(f"pair must be 'granular' or 'gran/hooke', got {pair!r}")
    lines = ["units lj", "dimension 2", "boundary m m p", "atom_style sphere", "comm_modify vel yes",
             f"read_data {data}", law.rstrip("\n"), f"neighbor {skin:.17g} bin",
             "neigh_modify every 1 delay 0 check yes", "fix integrate all nve", "fix flat all enforce2d",
             f"timestep {dt:.17g}", f"thermo {max(max(runs), 1)}", "thermo_style custom step ke"]
    if dump:
        lines += [f"dump traj all custom {dump_every} {dump} id x y vx vy",
                  "dump_modify traj sort id format float %.17g"]
    lines += [f"run {s}" for s in runs]
    return "\n".join(lines) + "\n"


def lammps_env(lmp: str) -> dict:
    """The environment for the LAMMPS wheel: its venv's lib/ (libmpi) on LD_LIBRARY_PATH,
    one OpenMP thread (the bench counts MPI ranks as cores)."""
    env = dict(os.environ)
    lib = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(lmp))), "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    env["OMP_NUM_THREADS"] = "1"
    return env


LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
BUILDS = re.compile(r"Neighbor list builds = (\d+)")
DANGEROUS = re.compile(r"Dangerous builds = (\d+)")
# the avg time column of each section of the timing breakdown (s)
SECTION = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|\s*(?:[0-9.eE+-]+\s*\|\s*)?([0-9.eE+-]+)", re.M)
NEIGHS = re.compile(r"Ave neighs/atom = ([0-9.eE+-]+)")


def run(lmp: str, script: str, workdir: str, *, ranks: int = 1, mpirun: str | None = None,
        timeout: float = 3600) -> dict:
    """Run ``script`` in ``workdir`` (on ``ranks`` MPI ranks) and parse its log: per run the
    loop time (s), steps, atoms, neighbour builds, dangerous builds, pairs per atom and the
    timing breakdown (``sections``: Pair, Neigh, Comm, Output, Modify, Other; avg s)."""
    path = os.path.join(workdir, "in.lammps")
    with open(path, "w") as fh:
        fh.write(script)
    cmd = [lmp, "-in", path, "-log", os.path.join(workdir, "log.lammps"), "-screen", "none", "-nocite"]
    if ranks > 1:
        mpirun = mpirun or os.path.join(os.path.dirname(lmp), "mpirun")
        cmd = [mpirun, "-np", str(ranks)] + cmd
    p = subprocess.run(cmd, cwd=workdir, env=lammps_env(lmp), capture_output=True, text=True, timeout=timeout)
    log_path = os.path.join(workdir, "log.lammps")
    log = open(log_path).read() if os.path.exists(log_path) else ""
    if p.returncode != 0 or "ERROR" in log:
        err = [ln for ln in log.splitlines() if "ERROR" in ln] or (p.stderr or p.stdout).splitlines()[-5:]
        raise RuntimeError(f"LAMMPS failed (rc {p.returncode}): " + " | ".join(err))
    runs = [{"seconds": float(a), "ranks": int(b), "steps": int(c), "atoms": int(d)}
            for a, b, c, d in LOOP.findall(log)]
    for r, b, g, a in zip(runs, BUILDS.findall(log), DANGEROUS.findall(log), NEIGHS.findall(log)):
        r["neighbour_builds"], r["dangerous_builds"], r["neighbours_per_atom"] = int(b), int(g), float(a)
    for r, block in zip(runs, log.split("MPI task timing breakdown:")[1:]):
        r["sections"] = {m.group(1): float(m.group(2)) for m in SECTION.finditer(block.split("Nlocal")[0])}
    warnings = sorted({ln.strip() for ln in log.splitlines() if ln.startswith("WARNING")})
    return {"runs": runs, "warnings": warnings, "version": _version(log)}


def _version(log: str) -> str:
    m = re.search(r"LAMMPS \(([^)]*)\)", log)
    return m.group(1) if m else "unknown"


def read_dump(path: str) -> tuple[np.ndarray, np.ndarray]:
    """A ``dump custom id x y vx vy`` file (sorted by id) -> steps (T,), data (T, n, 4)."""
    steps, frames = [], []
    with open(path) as fh:
        lines = fh.read().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            steps.append(int(lines[i + 1]))
            n = int(lines[i + 3])
            rows = np.array([ln.split() for ln in lines[i + 9: i + 9 + n]], dtype=np.float64)
            frames.append(rows[:, 1:5])
            i += 9 + n
        else:
            i += 1
    return np.array(steps), np.array(frames)


class Workdir:
    """A scratch folder for one LAMMPS run (removed afterwards unless ``keep``)."""

    def __init__(self, keep: str | None = None):
        self.keep = keep
        self.path = keep or tempfile.mkdtemp(prefix="grfsim-lammps-")
        os.makedirs(self.path, exist_ok=True)

    def __enter__(self) -> str:
        return self.path

    def __exit__(self, *exc):
        if not self.keep:
            shutil.rmtree(self.path, ignore_errors=True)
