"""Service settings, from the environment (each has a safe default).

GRFSIM_DATA_DIR (./grfsim-data): the job store and result files.
GRFSIM_API_TOKENS_FILE: one client a line, ``name token`` (blank lines and ``#`` comments
skipped; names and tokens unique, tokens of at least 16 printable characters without spaces).
GRFSIM_API_TOKEN: one more token, for the client named ``default``.  With any token set, every
/v1 call needs ``Authorization: Bearer <token>`` and each client sees only its own jobs; with
none, the service listens on loopback only and each network address is one client.
GRFSIM_TRUSTED_PROXIES: comma-separated addresses whose X-Forwarded-For / -Proto headers are
believed (default none: the peer's own address is the client's).
GRFSIM_CORS_ORIGINS: comma-separated origins allowed to call the API from a browser.
GRFSIM_WORKERS (2): local worker processes; GRFSIM_WORKER_DEVICES: comma-separated devices
handed out to them in turn (e.g. 'cuda:0,cuda:1'; default: each picks 'auto').
GRFSIM_DASK_SCHEDULER (tcp://host:8786): run jobs on that Dask cluster instead (its workers
must see GRFSIM_DATA_DIR at the same path).
Work limits (``grfsim.limits``): GRFSIM_MAX_PARTICLES (2,000,000), GRFSIM_MAX_STEPS (5,000,000
steps of any stage), GRFSIM_MAX_TRIALS (1e9 fill trials), GRFSIM_MAX_BYTES (4 GiB),
GRFSIM_MAX_JOB_SECONDS (86,400).  Requests: GRFSIM_MAX_BODY_BYTES (1 MiB),
GRFSIM_MAX_QUEUED_PER_CLIENT (100).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from grfsim.limits import DEFAULTS, Limits

NAME = re.compile(r"^[A-Za-z0-9_.@-]{1,64}$")
MIN_TOKEN = 16


def _int(name: str, default: int) -> int:
    v = os.environ.get(name)
    if v is None or v.strip() == "":
        return default
    try:
        n = int(v)
    except ValueError:
        raise SystemExit(f"{name}={v!r}: must be an integer") from None
    if n < 0:
        raise SystemExit(f"{name}={v!r}: must be >= 0")
    return n


def _list(name: str) -> list[str]:
    return [x.strip() for x in os.environ.get(name, "").split(",") if x.strip()]


@dataclass
class Settings:
    """The service's settings (see the module docstring for the environment)."""

    data_dir: Path = Path("grfsim-data")
    tokens: dict[str, str] = field(default_factory=dict)  # token -> client name
    trusted_proxies: list[str] = field(default_factory=list)
    cors_origins: list[str] = field(default_factory=list)
    workers: int = 2
    worker_devices: list[str] = field(default_factory=list)
    dask_scheduler: str | None = None
    limits: Limits = DEFAULTS
    max_body_bytes: int = 1 << 20
    max_queued_per_client: int = 100
    cancel_grace_s: float = 20.0  # a canceled job still running this long after: its worker is killed
    timeout_grace_s: float = 10.0  # a job past its time limit still running this long after: the same

    @property
    def auth(self) -> bool:
        return bool(self.tokens)

    @classmethod
    def from_env(cls, **over) -> "Settings":
        try:
            limits = Limits.from_env()
        except ValueError as e:
            raise SystemExit(str(e)) from None
        s = cls(data_dir=Path(os.environ.get("GRFSIM_DATA_DIR", "grfsim-data")), tokens=_tokens(),
                trusted_proxies=_list("GRFSIM_TRUSTED_PROXIES"), cors_origins=_list("GRFSIM_CORS_ORIGINS"),
                workers=_int("GRFSIM_WORKERS", 2), worker_devices=_list("GRFSIM_WORKER_DEVICES"),
                dask_scheduler=os.environ.get("GRFSIM_DASK_SCHEDULER") or None, limits=limits,
                max_body_bytes=_int("GRFSIM_MAX_BODY_BYTES", 1 << 20),
                max_queued_per_client=_int("GRFSIM_MAX_QUEUED_PER_CLIENT", 100))
        for k, v in over.items():
            if v is not None:
                setattr(s, k, v)
        s.data_dir = Path(s.data_dir)
        return s


def _tokens() -> dict[str, str]:
    """token -> client name, from GRFSIM_API_TOKENS_FILE and GRFSIM_API_TOKEN."""
    out: dict[str, str] = {}
    path = os.environ.get("GRFSIM_API_TOKENS_FILE")
    if path:
        try:
            lines = Path(path).read_text().splitlines()
        except (OSError, UnicodeDecodeError) as e:
            raise SystemExit(f"GRFSIM_API_TOKENS_FILE={path}: {getattr(e, 'strerror', None) or e}") from None
        for i, line in enumerate(lines, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) != 2:
                raise SystemExit(f"{path}:{i}: expected 'name token'")
            _add(out, parts[0], parts[1], f"{path}:{i}")
    token = os.environ.get("GRFSIM_API_TOKEN", "").strip()
    if token:
        _add(out, "default", token, "GRFSIM_API_TOKEN")
    return out


def _add(out: dict, name: str, token: str, where: str) -> None:
    if not NAME.match(name):
        raise SystemExit(f"{where}: the client name {name!r} must be 1-64 letters, digits or _.@-")
    if len(token) < MIN_TOKEN or not token.isprintable() or not token.isascii() or " " in token:
        raise SystemExit(f"{where}: a token must be at least {MIN_TOKEN} printable ASCII characters without spaces")
    if token in out:
        raise SystemExit(f"{where}: this token is already given to client {out[token]!r}")
    if name in out.values():
        raise SystemExit(f"{where}: the client name {name!r} appears twice")
    out[token] = name
