"""A long run's files in its run folder (docs/trajectories.md): the trajectory of each
dynamic stage (``trajectory.h5`` with an XDMF temporal collection a stage,
``trajectory.<key>.xdmf``) and each stage's checkpoint (``checkpoints/<key>.h5``), from
which ``grfsim run --resume DIR`` continues.

Both hook on the one sampled-run loop (``grfsim.engine.sampling.sampled_run``'s
``observe``): frames and checkpoints are taken at the stage's samples, never between, and
read the state without changing it, so a run with ``[output]`` steps as one without.  A
stage's key is its name ('cure', 'settle', 'test'), with '-2', '-3', ... for a later stage
of the same name in the job (a resumed job runs its stages in the same order, so the keys
match)."""
from __future__ import annotations

import hashlib
import json
import shutil
import time
from pathlib import Path

import h5py
import numpy as np

from .engine import checkpoint
from .errors import GrfsimError
from .io import atomic_path

FORMAT = 1  # the checkpoint's layout; a checkpoint of another is refused


class Stopped(GrfsimError):
    """The run stopped on SIGTERM after writing its checkpoint."""

    def __init__(self, folder):
        super().__init__(f"stopped on SIGTERM; the checkpoint is in {folder}: continue with "
                         f"grfsim run --resume {folder}")
        self.folder = folder


class RunFiles:
    """The run folder of one job.  ``output``: the scene's ``[output]`` (or None: no
    trajectory, no checkpoints but the final one of a stage when ``checkpoints``);
    ``resume``: continue each stage from its checkpoint where it has one."""

    def __init__(self, folder, output=None, resume: bool = False):
        self.folder = Path(folder)
        self.output, self.resume = output, bool(resume)
        self.terminate = False  # set by a SIGTERM handler: checkpoint at the next sample, then stop
        self.resumed = []  # (key, step) of each stage continued from its checkpoint
        self.on_resume = None  # (key, step) -> None: told as a stage continues (the CLI says so)
        self._seen = {}

    @property
    def trajectory_path(self) -> Path:
        return self.folder / "trajectory.h5"

    def checkpoint_path(self, key: str) -> Path:
        return self.folder / "checkpoints" / f"{key}.h5"

    def stage(self, name: str, sim, host=None) -> "StageFiles":
        """The files of the next stage called ``name``; ``host()``: the stage's own state to
        checkpoint (its history so far), JSON-able."""
        self._seen[name] = self._seen.get(name, 0) + 1
        key = name if self._seen[name] == 1 else f"{name}-{self._seen[name]}"
        return StageFiles(self, key, sim, host)


class StageFiles:
    """One stage's trajectory and checkpoints.  ``resumed()`` loads the checkpoint into the
    simulation and returns the stage's state then; ``observe`` is sampled_run's hook."""

    def __init__(self, run: RunFiles, key: str, sim, host):
        self.run, self.key, self.sim, self.host = run, key, sim, host or (lambda: {})
        out = run.output
        self.every = getattr(out, "every", None)
        self.every_seconds = getattr(out, "every_seconds", None)
        self.checkpoint_every = getattr(out, "checkpoint_every", None)
        self.checkpoint_seconds = getattr(out, "checkpoint_every_seconds", None)
        self.extras = None  # () -> {name: array}: a stage's per-frame extras (the test's stress)
        self.last_frame = self.last_checkpoint = None
        self.last_frame_time = self.last_checkpoint_time = time.monotonic()
        self._fingerprint = None

    @property
    def traces(self) -> bool:
        return self.every is not None or self.every_seconds is not None

    def resumed(self) -> dict | None:
        """The stage's state at its checkpoint, the simulation put back there; None (and
        the stage's old frames dropped) where it has none or the run does not resume."""
        path = self.run.checkpoint_path(self.key)
        host, step = None, None
        if self.run.resume and path.exists():
            arrays, scalars, host = read_checkpoint(path)
            if host.get("input") != self.fingerprint():
                raise GrfsimError(f"{path}: the stage's input is not the one this checkpoint was taken from (another "
                                  f"scene, grfsim version or fill): it cannot be resumed; start the run afresh")
            checkpoint.restore(self.sim, arrays, scalars)
            step = self.sim.step_count
            self.last_frame = self.last_checkpoint = host["done"]
            self.run.resumed.append((self.key, host["done"]))
            if self.run.on_resume is not None:
                self.run.on_resume(self.key, host["done"])
        if self.traces:
            trajectory = Trajectory(self.run.trajectory_path, self.key)
            trajectory.truncate(step)
            trajectory.keep()
        return host

    def begin(self, d=None) -> None:
        """A fresh stage's first frame (step 0)."""
        if self.traces:
            self._frame(d, 0)

    def observe(self, sim, d, done: int, total: int) -> None:
        """At each sample: a frame when ``every`` steps (or ``every_seconds``) have passed
        since the last; a checkpoint likewise (``checkpoint_every``, ``checkpoint_every_seconds``),
        at the stage's end and on SIGTERM (then ``Stopped``)."""
        if self.traces:
            due = self.every is not None and done - (self.last_frame or 0) >= self.every
            due |= self.every_seconds is not None and time.monotonic() - self.last_frame_time >= self.every_seconds
            if due or done >= total:
                self._frame(d, done)
        stop = self.run.terminate
        due = self.checkpoint_every is not None and done - (self.last_checkpoint or 0) >= self.checkpoint_every
        due |= self.checkpoint_seconds is not None and \
            time.monotonic() - self.last_checkpoint_time >= self.checkpoint_seconds
        if stop or due or done >= total:
            self.save(done, total)
        if stop:
            raise Stopped(self.run.folder)

    def save(self, done: int, total: int) -> None:
        arrays, scalars = checkpoint.capture(self.sim)
        write_checkpoint(self.run.checkpoint_path(self.key), arrays, scalars,
                         {"done": done, "total": total, "stage": self.host(), "input": self.fingerprint()})
        self.last_checkpoint, self.last_checkpoint_time = done, time.monotonic()

    def fingerprint(self) -> dict:
        """What the stage started from: the grfsim version and a hash of its input body
        (positions, velocities, radii): a checkpoint resumes only the same stage."""
        from .version import __version__

        if self._fingerprint is None:
            b = self.sim.body
            h = hashlib.sha256()
            for a in (b.position, b.velocity, b.radius):
                h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
            self._fingerprint = {"grfsim": __version__, "n": int(b.n), "sha256": h.hexdigest()}
        return self._fingerprint

    def _frame(self, d, done: int) -> None:
        sim = self.sim
        frame = {"position": sim.positions(), "velocity": sim.velocities(), "force": sim.forces()}
        if sim.walls:
            t = sim.time
            frame["wall_point"] = np.array([w.point + w.velocity * t for w in sim.walls])
            if d is not None:
                frame["wall_force"] = np.asarray(d.wall_forces, dtype=np.float64)
        if self.extras is not None:
            frame.update({k: np.asarray(v, dtype=np.float64) for k, v in self.extras().items()})
        Trajectory(self.run.trajectory_path, self.key).append(sim.step_count, sim.time, frame,
                                                              radius=sim.body.radius)
        self.last_frame, self.last_frame_time = done, time.monotonic()


def write_checkpoint(path: Path, arrays: dict, scalars: dict, host: dict) -> None:
    """One HDF5 file, written whole beside ``path`` and renamed onto it."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["scalars"] = json.dumps(scalars, default=_plain)
            f.attrs["host"] = json.dumps(host, default=_plain)
            for k, v in arrays.items():
                f.create_dataset(k, data=np.asarray(v))


def _plain(o):
    """numpy scalars and arrays as JSON (a float64 scalar is a float already)."""
    if isinstance(o, (np.integer, np.floating, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def read_checkpoint(path) -> tuple[dict, dict, dict]:
    """(arrays, scalars, host) of a checkpoint file."""
    with h5py.File(path, "r") as f:
        if int(f.attrs.get("format", -1)) != FORMAT:
            raise GrfsimError(f"{path}: a checkpoint of another format ({f.attrs.get('format')}, this is {FORMAT})")
        return ({k: f[k][()] for k in f}, json.loads(f.attrs["scalars"]), json.loads(f.attrs["host"]))


class Trajectory:
    """Stage ``key``'s frames in group ``/<key>`` of the trajectory file: ``step`` and
    ``time`` (F,), and per frame (F, n, dim) ``position``, ``velocity``, ``force``, (F,
    walls, dim) ``wall_point`` and ``wall_force``, and the stage's extras (F, ...); each
    chunked a frame and compressed, grown a frame at a time (the file is closed after
    each, so a run killed between frames leaves every earlier frame readable); and the
    XDMF beside it rewritten (temporary file, then rename) to the frames written."""

    def __init__(self, path: Path, key: str):
        self.path, self.key = Path(path), key

    @property
    def xdmf_path(self) -> Path:
        return self.path.with_name(f"{self.path.stem}.{self.key}.xdmf")

    def append(self, step: int, t: float, frame: dict, radius=None) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(self.path, "a") as f:
            g = f.require_group(self.key)
            if radius is not None and "radius" not in g:
                g.create_dataset("radius", data=np.asarray(radius, dtype=np.float64))
            k = g["step"].shape[0] if "step" in g else 0
            for name, value in (("step", np.int64(step)), ("time", np.float64(t)), *frame.items()):
                a = np.asarray(value)
                if name not in g:
                    g.create_dataset(name, shape=(0,) + a.shape, maxshape=(None,) + a.shape, dtype=a.dtype,
                                     chunks=(max(1, 4096 // max(a.size, 1)),) + a.shape if a.ndim else (1024,),
                                     compression="gzip", compression_opts=4, shuffle=True)
                ds = g[name]
                ds.resize(k + 1, axis=0)
                ds[k] = a
        self.write_xdmf()

    @property
    def kept_path(self) -> Path:
        return self.path.with_name(f"{self.path.name}.kept")

    def keep(self) -> None:
        """A copy of the file as it stands (temporary file, then rename), taken as a stage
        starts: the frames of the stages before it, which a kill in one of its own appends
        cannot then take with the file."""
        if self.path.exists():
            with atomic_path(self.kept_path) as tmp:
                shutil.copyfile(self.path, tmp)

    def truncate(self, step: int | None) -> None:
        """Keep the frames up to ``step`` (None: none) and the XDMF to match.  A file damaged
        by a kill while it appended is put aside and the copy ``keep`` took at the stage's
        start put back (this stage's frames before the kill are lost with the damaged file;
        the earlier stages' are not)."""
        if not self.path.exists():
            return
        try:
            self._truncate(step)
        except OSError:
            self.path.rename(self.path.with_name(f"{self.path.name}.damaged-{int(time.time())}"))
            if not self.kept_path.exists():
                return
            shutil.copyfile(self.kept_path, self.path)
            self._truncate(step)
        if step is None or not self._has_frames():
            self.xdmf_path.unlink(missing_ok=True)
        else:
            self.write_xdmf()

    def _has_frames(self) -> bool:
        with h5py.File(self.path, "r") as f:
            return self.key in f and "step" in f[self.key] and f[self.key]["step"].shape[0] > 0

    def _truncate(self, step: int | None) -> None:
        with h5py.File(self.path, "a") as f:
            if self.key not in f:
                return
            if step is None:
                del f[self.key]
            else:
                g = f[self.key]
                keep = int(np.count_nonzero(g["step"][()] <= step))
                for name in g:
                    if name != "radius":
                        g[name].resize(keep, axis=0)

    def write_xdmf(self) -> None:
        """An XDMF 3 temporal collection, a polyvertex grid per frame whose geometry and
        point data are hyperslabs of the frame's rows (ParaView: File > Open, the Xdmf3
        reader, then play; points as spheres scaled by 'radius')."""
        name, key = self.path.name, self.key
        with h5py.File(self.path, "r") as f:
            g = f[self.key]
            times = g["time"][()]
            F, n, dim = g["position"].shape
            vectors = [v for v in ("velocity", "force") if v in g]

        def slab(ds, i):
            return (f'<DataItem ItemType="HyperSlab" Dimensions="{n} {dim}" Type="HyperSlab">'
                    f'<DataItem Dimensions="3 3" Format="XML">{i} 0 0 1 1 1 1 {n} {dim}</DataItem>'
                    f'<DataItem Dimensions="{F} {n} {dim}" NumberType="Float" Precision="8" Format="HDF">'
                    f'{name}:/{key}/{ds}</DataItem></DataItem>')

        radius = (f'<Attribute Name="radius" AttributeType="Scalar" Center="Node"><DataItem Dimensions="{n}" '
                  f'NumberType="Float" Precision="8" Format="HDF">{name}:/{key}/radius</DataItem></Attribute>')
        grids = []
        for i, t in enumerate(times):
            attrs = "".join(f'<Attribute Name="{v}" AttributeType="Vector" Center="Node">{slab(v, i)}</Attribute>'
                            for v in vectors)
            grids.append(f'<Grid Name="{key}_{i}" GridType="Uniform"><Time Value="{float(t)!r}"/>'
                         f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                         f'<Geometry GeometryType="{"XY" if dim == 2 else "XYZ"}">{slab("position", i)}</Geometry>'
                         f'{radius}{attrs}</Grid>')
        text = (f'<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain><Grid Name="{key}" GridType="Collection" '
                f'CollectionType="Temporal">\n' + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
        with atomic_path(self.xdmf_path) as tmp:
            tmp.write_text(text)
