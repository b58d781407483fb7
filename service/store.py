"""The durable job store: one SQLite file (WAL) in the data directory.

A job's life: queued -> running -> succeeded | failed | canceled (queued -> canceled too).
Workers claim a queued job atomically (one UPDATE), so no job runs twice; progress and the
cancel request pass through the same rows, so the API process and the workers (local
processes or Dask tasks on other machines sharing the directory) need nothing else.
"""
from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
import uuid
from pathlib import Path

TERMINAL = ("succeeded", "failed", "canceled")
STATUSES = ("queued", "running") + TERMINAL
ERROR_TYPES = ("invalid_input", "unstable", "collapse", "worker_lost", "internal")

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    seq INTEGER NOT NULL,
    status TEXT NOT NULL,
    stage TEXT,
    progress REAL NOT NULL DEFAULT 0,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    spec TEXT NOT NULL,
    client TEXT,
    idempotency_key TEXT,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    worker TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    error_type TEXT,
    error_message TEXT,
    summary TEXT
);
CREATE UNIQUE INDEX IF NOT EXISTS jobs_idem ON jobs (client, idempotency_key) WHERE idempotency_key IS NOT NULL;
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status, seq);
"""


class JobStore:
    """Thread-safe access to the jobs table (one connection per thread)."""

    def __init__(self, data_dir: str | os.PathLike):
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        (self.data_dir / "jobs").mkdir(exist_ok=True)
        self.path = self.data_dir / "jobs.sqlite3"
        self._local = threading.local()
        with self._conn() as c:
            c.executescript(SCHEMA)

    def _conn(self) -> sqlite3.Connection:
        c = getattr(self._local, "conn", None)
        if c is None:
            c = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
            c.row_factory = sqlite3.Row
            c.execute("PRAGMA journal_mode=WAL")
            c.execute("PRAGMA synchronous=NORMAL")
            c.execute("PRAGMA busy_timeout=30000")
            self._local.conn = c
        return c

    def job_dir(self, job_id: str) -> Path:
        return self.data_dir / "jobs" / job_id

    # ---- writes ---------------------------------------------------------------------------------
    def create(self, spec: dict, client: str | None = None, idempotency_key: str | None = None) -> tuple[dict, bool]:
        """Insert a queued job; with an idempotency key already used by this client, return
        the existing job instead.  Returns (job, created)."""
        c = self._conn()
        job_id = uuid.uuid4().hex
        text = json.dumps(spec, sort_keys=True)
        c.execute("BEGIN IMMEDIATE")
        try:
            if idempotency_key is not None:
                row = c.execute("SELECT * FROM jobs WHERE client IS ? AND idempotency_key = ?",
                                (client, idempotency_key)).fetchone()
                if row is not None:
                    c.execute("COMMIT")
                    return _job(row), False
            seq = c.execute("SELECT COALESCE(MAX(seq), 0) + 1 FROM jobs").fetchone()[0]
            c.execute("INSERT INTO jobs (id, seq, status, created, spec, client, idempotency_key) "
                      "VALUES (?, ?, 'queued', ?, ?, ?, ?)", (job_id, seq, time.time(), text, client, idempotency_key))
            c.execute("COMMIT")
        except BaseException:
            c.execute("ROLLBACK")
            raise
        return self.get(job_id), True

    def claim(self, worker: str) -> dict | None:
        """Atomically take the oldest queued job for ``worker``; None when there is none."""
        c = self._conn()
        row = c.execute("UPDATE jobs SET status = 'running', started = ?, worker = ?, attempts = attempts + 1, "
                        "stage = 'starting' WHERE id = (SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq "
                        "LIMIT 1) AND status = 'queued' RETURNING *", (time.time(), worker)).fetchone()
        return None if row is None else _job(row)

    def claim_id(self, job_id: str, worker: str) -> dict | None:
        """Take one given queued job (the Dask path: the task names its job)."""
        row = self._conn().execute("UPDATE jobs SET status = 'running', started = ?, worker = ?, attempts = attempts + 1,"
                                   " stage = 'starting' WHERE id = ? AND status = 'queued' RETURNING *",
                                   (time.time(), worker, job_id)).fetchone()
        return None if row is None else _job(row)

    def progress(self, job_id: str, stage: str, progress: float) -> None:
        self._conn().execute("UPDATE jobs SET stage = ?, progress = ? WHERE id = ? AND status = 'running'",
                             (stage, float(progress), job_id))

    def finish(self, job_id: str, summary: dict | None = None) -> None:
        self._conn().execute("UPDATE jobs SET status = 'succeeded', progress = 1, stage = 'done', finished = ?, "
                             "summary = ? WHERE id = ? AND status = 'running'",
                             (time.time(), json.dumps(summary or {}), job_id))

    def fail(self, job_id: str, error_type: str, message: str) -> None:
        assert error_type in ERROR_TYPES
        self._conn().execute("UPDATE jobs SET status = 'failed', finished = ?, error_type = ?, error_message = ? "
                             "WHERE id = ? AND status IN ('queued', 'running')",
                             (time.time(), error_type, message, job_id))

    def mark_canceled(self, job_id: str) -> None:
        self._conn().execute("UPDATE jobs SET status = 'canceled', finished = ? WHERE id = ? AND status IN "
                             "('queued', 'running')", (time.time(), job_id))

    def request_cancel(self, job_id: str) -> dict | None:
        """A queued job is canceled at once; a running one is asked to stop (its worker
        checks at step boundaries).  Returns the job after the change."""
        c = self._conn()
        c.execute("UPDATE jobs SET status = 'canceled', finished = ?, cancel_requested = 1 WHERE id = ? AND "
                  "status = 'queued'", (time.time(), job_id))
        c.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND status = 'running'", (job_id,))
        return self.get(job_id)

    def lose_workers(self, workers: list[str] | None = None, message: str = "") -> list[str]:
        """Running jobs of the given workers (None: every running job) -> failed,
        worker_lost.  Returns their ids."""
        c = self._conn()
        if workers is None:
            rows = c.execute("SELECT id FROM jobs WHERE status = 'running'").fetchall()
        else:
            q = ",".join("?" * len(workers))
            rows = c.execute(f"SELECT id FROM jobs WHERE status = 'running' AND worker IN ({q})", workers).fetchall() \
                if workers else []
        ids = [r["id"] for r in rows]
        for i in ids:
            self.fail(i, "worker_lost", message or "the worker running this job stopped before it finished "
                                                   "(killed, out of memory or the service restarted); submit it again")
        return ids

    # ---- reads ----------------------------------------------------------------------------------
    def get(self, job_id: str) -> dict | None:
        row = self._conn().execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else _job(row)

    def cancel_requested(self, job_id: str) -> bool:
        row = self._conn().execute("SELECT cancel_requested FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return bool(row and row[0])

    def list(self, status: str | None = None, limit: int = 50, offset: int = 0) -> tuple[list[dict], int]:
        c = self._conn()
        where, args = ("WHERE status = ?", (status,)) if status else ("", ())
        total = c.execute(f"SELECT COUNT(*) FROM jobs {where}", args).fetchone()[0]
        rows = c.execute(f"SELECT * FROM jobs {where} ORDER BY seq DESC LIMIT ? OFFSET ?",
                         args + (limit, offset)).fetchall()
        return [_job(r) for r in rows], total

    def count_queued(self, client: str | None) -> int:
        return self._conn().execute("SELECT COUNT(*) FROM jobs WHERE status = 'queued' AND client IS ?",
                                    (client,)).fetchone()[0]

    def queued_ids(self) -> list[str]:
        return [r[0] for r in self._conn().execute("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq")]


def _job(row: sqlite3.Row) -> dict:
    d = dict(row)
    d["spec"] = json.loads(d["spec"])
    d["summary"] = json.loads(d["summary"]) if d.get("summary") else None
    d["cancel_requested"] = bool(d["cancel_requested"])
    return d
