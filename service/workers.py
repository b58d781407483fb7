"""Where jobs run: a pool of local worker processes (the default), or a Dask cluster.

Local pool: N processes, each claiming one job at a time from the store.  A supervisor
thread restarts a worker that dies (SIGKILL, out of memory) and marks the job it held
``failed`` with ``worker_lost`` — not retried: a job that killed its worker would likely
kill the next one too; the client resubmits.  At start-up, jobs left ``running`` by an
earlier service are marked the same way; queued jobs simply run.
"""
from __future__ import annotations

import multiprocessing as mp
import socket
import threading
import time

from .runner import dask_task, worker_loop
from .store import JobStore


class LocalPool:
    def __init__(self, settings, store: JobStore):
        self.settings, self.store = settings, store
        self.procs: list[mp.Process | None] = [None] * settings.workers
        self._stop = threading.Event()
        self._thread = None
        self.restarts = 0
        self._gpus = []

    def _device(self, i: int):
        d = self.settings.worker_devices or self._gpus
        return d[i % len(d)] if d else None

    def _spawn(self, i: int):
        ctx = mp.get_context("spawn")
        p = ctx.Process(target=worker_loop, args=(str(self.settings.data_dir), self.settings.limits, self._device(i)),
                        name=f"grfsim-worker-{i}", daemon=True)
        p.start()
        self.procs[i] = p

    def start(self):
        self.store.lose_workers(None, "the service restarted while this job ran; submit it again")
        # GPUs present and no devices named: hand them out to the workers in turn
        self._gpus = [] if self.settings.worker_devices else _cuda_devices()
        for i in range(len(self.procs)):
            self._spawn(i)
        self._thread = threading.Thread(target=self._supervise, name="grfsim-supervisor", daemon=True)
        self._thread.start()

    def _supervise(self):
        host = socket.gethostname()
        while not self._stop.wait(0.5):
            for i, p in enumerate(self.procs):
                if p is not None and not p.is_alive():
                    lost = self.store.lose_workers([f"{host}:{p.pid}"])
                    self.restarts += 1
                    if not self._stop.is_set():
                        self._spawn(i)
                    del lost

    def describe(self) -> dict:
        return {"kind": "local", "processes": [p.pid for p in self.procs if p is not None],
                "devices": [self._device(i) or "auto" for i in range(len(self.procs))],
                "alive": sum(1 for p in self.procs if p is not None and p.is_alive()), "restarts": self.restarts}

    def stop(self):
        self._stop.set()
        for p in self.procs:
            if p is not None and p.is_alive():
                p.terminate()
        for p in self.procs:
            if p is not None:
                p.join(5)
                if p.is_alive():
                    p.kill()


def _cuda_devices() -> list[str]:
    try:
        import warp as wp

        wp.config.quiet = True
        wp.init()
        return [f"cuda:{i}" for i in range(wp.get_cuda_device_count())]
    except Exception:  # noqa: BLE001 - no GPU (or no driver): workers use the CPU
        return []


class DaskPool:
    """Submit each queued job to a Dask cluster as one task (named by the job id, so it is
    submitted once).  If a Dask worker dies mid-task, Dask reruns the task elsewhere; the
    rerun finds the job already running and marks it worker_lost (same policy as local)."""

    def __init__(self, settings, store: JobStore, client=None):
        self.settings, self.store = settings, store
        self._client = client
        self._own = client is None
        self.futures = {}
        self._stop = threading.Event()
        self._thread = None

    def start(self):
        from distributed import Client

        if self._client is None:
            self._client = Client(self.settings.dask_scheduler, timeout=30)
        self.store.lose_workers(None, "the service restarted while this job ran; submit it again")
        self._thread = threading.Thread(target=self._dispatch, name="grfsim-dask", daemon=True)
        self._thread.start()

    def _dispatch(self):
        while not self._stop.wait(0.3):
            for job_id in self.store.queued_ids():
                if job_id not in self.futures:
                    self.futures[job_id] = self._client.submit(
                        dask_task, str(self.settings.data_dir), job_id, self.settings.limits, key=f"grfsim-{job_id}",
                        pure=False, retries=0)
            for job_id, f in list(self.futures.items()):
                if f.done():
                    if f.status == "error":
                        job = self.store.get(job_id)
                        if job and job["status"] == "running":
                            self.store.fail(job_id, "worker_lost", f"the Dask task failed: {f.exception()}")
                    del self.futures[job_id]

    def describe(self) -> dict:
        info = self._client.scheduler_info() if self._client else {}
        return {"kind": "dask", "scheduler": self.settings.dask_scheduler, "workers": len(info.get("workers", {}))}

    def stop(self):
        self._stop.set()
        if self._own and self._client is not None:
            self._client.close()


def make_pool(settings, store):
    return DaskPool(settings, store) if settings.dask_scheduler else LocalPool(settings, store)
