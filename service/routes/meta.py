"""The service itself: health, the shipped example scenes and the dashboard."""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse

from grfsim.errors import InputError
from grfsim.scene import Scene

from ..auth import client_of
from ..problems import documented

router = APIRouter()
STATIC = Path(__file__).resolve().parents[1] / "static"


@router.get("/healthz", tags=["service"])
def healthz(request: Request):
    """No auth: the service is up, and its worker pool's state."""
    from grfsim import __version__

    pool = request.app.state.pool
    return {"status": "ok", "version": __version__, "workers": pool.describe() if pool else None}


@router.get("/v1/examples", tags=["service"], responses=documented(401))
def examples(_: str = Depends(client_of)):
    """The example scenes shipped with grfsim (name, description and TOML text)."""
    return {"examples": _examples()}


@router.get("/", include_in_schema=False)
def dashboard():
    return FileResponse(STATIC / "index.html", media_type="text/html")


@lru_cache(maxsize=1)
def _examples() -> list[dict]:
    """examples/*.toml beside the package (the repository or the image): name, the first
    comment line as a description, and the text; only scenes that validate."""
    candidates = [os.environ.get("GRFSIM_EXAMPLES_DIR"), Path(__file__).resolve().parents[2] / "examples",
                  Path.cwd() / "examples"]
    folder = next((Path(c) for c in candidates if c and Path(c).is_dir()), None)
    out = []
    for p in sorted(folder.glob("*.toml")) if folder else ():
        try:
            text = p.read_text()
            Scene.from_text(text, "toml")
        except (OSError, UnicodeDecodeError, InputError):
            continue
        first = next((ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")), "")
        out.append({"name": p.stem, "description": first, "toml": text})
    return out
