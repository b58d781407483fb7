"""Service settings, from the environment (each has a safe default)."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path


def _int(name: str, default: int) -> int:
    v = os.environ.get(name)
    if v is None or v == "":
        return default
    try:
        n = int(v)
    except ValueError:
        raise SystemExit(f"{name}={v!r}: must be an integer") from None
    if n < 0:
        raise SystemExit(f"{name}={v!r}: must be >= 0")
    return n


@dataclass
class Settings:
    """GRFSIM_DATA_DIR (./grfsim-data): the job store and result files.
    GRFSIM_API_TOKEN or GRFSIM_API_TOKEN_FILE: when set, /v1 needs 'Authorization: Bearer <token>'.
    GRFSIM_CORS_ORIGINS: comma-separated origins allowed to call the API from a browser.
    GRFSIM_WORKERS (2): local worker processes; GRFSIM_WORKER_DEVICES: comma-separated devices
    handed out to them in turn (e.g. 'cuda:0,cuda:1'; default: each picks 'auto').
    GRFSIM_DASK_SCHEDULER (tcp://host:8786): run jobs on that Dask cluster instead (its
    workers must see GRFSIM_DATA_DIR at the same path).
    Limits: GRFSIM_MAX_PARTICLES (2,000,000), GRFSIM_MAX_STEPS (cure steps, 5,000,000),
    GRFSIM_MAX_BODY_BYTES (1 MiB), GRFSIM_MAX_QUEUED_PER_CLIENT (100)."""

    data_dir: Path = Path("grfsim-data")
    token: str | None = None
    cors_origins: list[str] = field(default_factory=list)
    workers: int = 2
    worker_devices: list[str] = field(default_factory=list)
    dask_scheduler: str | None = None
    max_particles: int = 2_000_000
    max_steps: int = 5_000_000
    max_body_bytes: int = 1 << 20
    max_queued_per_client: int = 100

    @classmethod
    def from_env(cls, **over) -> "Settings":
        token = os.environ.get("GRFSIM_API_TOKEN") or None
        tf = os.environ.get("GRFSIM_API_TOKEN_FILE")
        if token is None and tf:
            try:
                token = Path(tf).read_text().strip() or None
            except OSError as e:
                raise SystemExit(f"GRFSIM_API_TOKEN_FILE={tf}: {e.strerror}") from None
        s = cls(data_dir=Path(os.environ.get("GRFSIM_DATA_DIR", "grfsim-data")), token=token,
                cors_origins=[o.strip() for o in os.environ.get("GRFSIM_CORS_ORIGINS", "").split(",") if o.strip()],
                workers=_int("GRFSIM_WORKERS", 2),
                worker_devices=[d.strip() for d in os.environ.get("GRFSIM_WORKER_DEVICES", "").split(",") if d.strip()],
                dask_scheduler=os.environ.get("GRFSIM_DASK_SCHEDULER") or None,
                max_particles=_int("GRFSIM_MAX_PARTICLES", 2_000_000), max_steps=_int("GRFSIM_MAX_STEPS", 5_000_000),
                max_body_bytes=_int("GRFSIM_MAX_BODY_BYTES", 1 << 20),
                max_queued_per_client=_int("GRFSIM_MAX_QUEUED_PER_CLIENT", 100))
        for k, v in over.items():
            if v is not None:
                setattr(s, k, v)
        s.data_dir = Path(s.data_dir)
        return s

    @property
    def limits(self) -> dict:
        return {"max_particles": self.max_particles, "max_steps": self.max_steps}
