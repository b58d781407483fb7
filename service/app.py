"""The REST job API (FastAPI).  ``create_app(settings)`` builds it; ``grfsim serve`` runs it
under uvicorn with a pool of worker processes (or a Dask cluster) behind it.

Jobs never run in this process: it validates, stores and answers; workers compute.
"""
from __future__ import annotations

import asyncio
import json
import math
import re
from contextlib import asynccontextmanager
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

from fastapi import Depends, FastAPI, Header, HTTPException, Path as PathParam, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse
from pydantic import BaseModel

from grfsim.errors import InputError
from grfsim.scene import Scene

from .config import Settings
from .runner import FILL_PNG, PLOTS, RESULT, STRESS_STRAIN
from .store import STATUSES, TERMINAL, JobStore

JOB_ID = r"^[0-9a-f]{32}$"


# ---- response models (they make the OpenAPI schema say what comes back) -------------------------
class JobError(BaseModel):
    type: Literal["invalid_input", "unstable", "collapse", "worker_lost", "internal"]
    message: str


class Job(BaseModel):
    id: str
    status: Literal["queued", "running", "succeeded", "failed", "canceled"]
    stage: str | None = None
    progress: float
    created: float
    started: float | None = None
    finished: float | None = None
    error: JobError | None = None
    summary: dict[str, Any] | None = None
    worker: str | None = None
    attempts: int = 0
    spec: dict[str, Any]
    links: dict[str, str]


class JobList(BaseModel):
    jobs: list[Job]
    total: int
    limit: int
    offset: int


class Problem(BaseModel):
    detail: str
    field: str | None = None


def _public(job: dict) -> dict:
    base = f"/v1/jobs/{job['id']}"
    links = {"self": base, "events": f"{base}/events"}
    if job["status"] == "succeeded":
        links.update(result=f"{base}/result", stress_strain=f"{base}/stress-strain", plot_svg=f"{base}/plot.svg",
                     plot_png=f"{base}/plot.png")
    err = {"type": job["error_type"], "message": job["error_message"]} if job["error_type"] else None
    return {"id": job["id"], "status": job["status"], "stage": job["stage"], "progress": job["progress"],
            "created": job["created"], "started": job["started"], "finished": job["finished"], "error": err,
            "summary": job["summary"], "worker": job["worker"], "attempts": job["attempts"], "spec": job["spec"],
            "links": links}


def estimate_particles(scene: Scene) -> int:
    """An estimate of the body's particle count made before any work, for the limit check:
    the region's measure over that of one first-size particle shrunk by the overlap allowed
    (GRF), or the close pack's count.  The true count is checked again after the fill."""
    f = scene.fill
    if f.method == "body":
        return 0
    from grfsim.regions import make_region

    region = make_region(f.region.model_dump())
    dim = region.dim
    if f.method == "close_pack":
        if f.count is not None:
            return int(f.count)
        r = f.radius
    else:
        r = f.r1 * (1.0 - f.o_max)
    cell = math.pi * r * r if dim == 2 else 4.0 / 3.0 * math.pi * r**3
    return int(min(region.measure / cell, 1e18))


def create_app(settings: Settings | None = None, start_workers: bool = True) -> FastAPI:
    settings = settings or Settings.from_env()
    store = JobStore(settings.data_dir)

    @asynccontextmanager
    async def lifespan(app):
        pool = None
        if start_workers and (settings.workers > 0 or settings.dask_scheduler):
            from .workers import make_pool
            pool = make_pool(settings, store)
            pool.start()
        app.state.pool = pool
        try:
            yield
        finally:
            if pool is not None:
                pool.stop()

    app = FastAPI(title="grfsim job service", version=_version(), lifespan=lifespan,
                  description="Submit graduated-random-fill / cure / cut / compression-test jobs, poll them, "
                              "fetch HDF5 results and stress-strain JSON.  Scene documents: the grfsim scene "
                              "schema (SPEC section 7).")
    app.state.store = store
    app.state.settings = settings
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"],
                           allow_headers=["*"], expose_headers=["ETag", "Content-Length", "Content-Range"])

    @app.middleware("http")
    async def body_limit(request: Request, call_next):
        n = request.headers.get("content-length")
        if n is not None and (not n.isdigit() or int(n) > settings.max_body_bytes):
            return JSONResponse({"detail": f"request body over the limit of {settings.max_body_bytes} bytes "
                                           "(max_body_bytes)", "field": "body"}, status_code=413)
        return await call_next(request)

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError):
        errs = exc.errors()
        first = errs[0] if errs else {"loc": ["body"], "msg": "invalid request"}
        field = ".".join(str(x) for x in first.get("loc", []) if x != "body") or "body"
        return JSONResponse({"detail": f"{field}: {first.get('msg')}", "field": field}, status_code=422)

    def auth(authorization: str | None = Header(None, description="Bearer token (when the service has one)")):
        if settings.token is None:
            return None
        if authorization is None or not authorization.startswith("Bearer ") or \
                not _same(authorization[7:].strip(), settings.token):
            raise HTTPException(401, "missing or wrong token: send 'Authorization: Bearer <token>'",
                                headers={"WWW-Authenticate": "Bearer"})
        return "token"

    def client_of(request: Request, who=Depends(auth)) -> str:
        return who or (request.client.host if request.client else "unknown")

    def job_or_404(job_id: str) -> dict:
        job = store.get(job_id)
        if job is None:
            raise HTTPException(404, f"no job {job_id}")
        return job

    errors = {401: {"model": Problem}, 404: {"model": Problem}, 413: {"model": Problem}, 422: {"model": Problem}}

    @app.get("/healthz", tags=["service"])
    def healthz():
        pool = app.state.pool
        return {"status": "ok", "version": _version(), "workers": pool.describe() if pool else None}

    @app.post("/v1/jobs", status_code=201, response_model=Job, responses=errors, tags=["jobs"])
    async def submit(request: Request, client: str = Depends(client_of),
                     idempotency_key: str | None = Header(None, max_length=200)):
        """Submit a scene document (JSON).  With an ``Idempotency-Key`` header already used by
        this client, the existing job comes back (200) instead of a second one."""
        raw = await request.body()
        if len(raw) > settings.max_body_bytes:  # a chunked body has no length to check up front
            return JSONResponse({"detail": f"request body over the limit of {settings.max_body_bytes} bytes "
                                           "(max_body_bytes)", "field": "body"}, status_code=413)
        if "toml" in request.headers.get("content-type", ""):
            import tomllib
            try:
                doc = tomllib.loads(raw.decode())
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
                raise HTTPException(422, f"body: not valid TOML ({e})") from None
        else:
            try:
                doc = json.loads(raw or b"null")
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                raise HTTPException(422, f"body: not valid JSON ({e})") from None
        if not isinstance(doc, dict):
            raise HTTPException(422, "body: the scene document must be a JSON object")
        try:
            scene = Scene.from_dict(doc)
            if scene.fill.method == "body":
                if scene.fill.from_job is None:
                    raise InputError("fill.path", "the service starts from an earlier job's body: use "
                                                  "fill.from_job, not a path on the server")
                src = store.get(scene.fill.from_job) if re.match(JOB_ID, scene.fill.from_job) else None
                if src is None:
                    raise InputError("fill.from_job", f"no job {scene.fill.from_job!r}")
                if src["status"] in ("failed", "canceled"):
                    raise InputError("fill.from_job", f"job {src['id']} {src['status']}: it has no body to start from")
            n = estimate_particles(scene)
        except InputError as e:
            return JSONResponse({"detail": str(e), "field": e.field}, status_code=422)
        if n > settings.max_particles:
            return JSONResponse({"detail": f"fill.region: about {n} particles, over the limit of "
                                           f"{settings.max_particles} (max_particles)", "field": "fill.region"},
                                status_code=422)
        if scene.cure is not None and scene.cure.max_steps > settings.max_steps:
            return JSONResponse({"detail": f"cure.max_steps: {scene.cure.max_steps} is over the limit of "
                                           f"{settings.max_steps} (max_steps)", "field": "cure.max_steps"},
                                status_code=422)
        if idempotency_key is None and store.count_queued(client) >= settings.max_queued_per_client:
            return JSONResponse({"detail": f"{settings.max_queued_per_client} jobs already queued for this client "
                                           "(max_queued_per_client): wait for some to start",
                                 "field": "max_queued_per_client"}, status_code=422)
        job, created = store.create(scene.to_dict(), client=client, idempotency_key=idempotency_key)
        return JSONResponse(_public(job), status_code=201 if created else 200,
                            headers={"Location": f"/v1/jobs/{job['id']}"})

    @app.get("/v1/jobs", response_model=JobList, responses=errors, tags=["jobs"])
    def list_jobs(status: Literal["queued", "running", "succeeded", "failed", "canceled"] | None = None,
                  limit: int = Query(50, ge=1, le=500), offset: int = Query(0, ge=0, le=10**9),
                  _=Depends(auth)):
        """Jobs, newest first."""
        jobs, total = store.list(status, limit, offset)
        return {"jobs": [_public(j) for j in jobs], "total": total, "limit": limit, "offset": offset}

    IdParam = PathParam(..., pattern=JOB_ID, description="a job id (32 hex digits)")

    @app.get("/v1/jobs/{job_id}", response_model=Job, responses=errors, tags=["jobs"])
    def get_job(job_id: str = IdParam, _=Depends(auth)):
        return _public(job_or_404(job_id))

    @app.delete("/v1/jobs/{job_id}", response_model=Job, responses=errors, tags=["jobs"])
    def cancel_job(job_id: str = IdParam, _=Depends(auth)):
        """Cancel a queued job (at once) or a running one (it stops at the next step boundary,
        within a few seconds, and its partial files are removed).  A finished job is unchanged."""
        job_or_404(job_id)
        return _public(store.request_cancel(job_id))

    def finished_file(job_id: str, name: str) -> str:
        job = job_or_404(job_id)
        if job["status"] != "succeeded":
            raise HTTPException(409 if job["status"] in ("queued", "running") else 404,
                                f"job {job_id} is {job['status']}: no {name}")
        path = store.job_dir(job_id) / name
        if not path.exists():
            raise HTTPException(404, f"job {job_id} has no {name}")
        return str(path)

    file_errors = {**errors, 409: {"model": Problem}}

    @app.get("/v1/jobs/{job_id}/result", responses={**file_errors, 200: {"content": {"application/x-hdf5": {}}}},
             response_class=FileResponse, tags=["results"])
    def result(job_id: str = IdParam, _=Depends(auth)):
        """The job's HDF5 (range requests and ETag supported)."""
        return FileResponse(finished_file(job_id, RESULT), media_type="application/x-hdf5",
                            filename=f"grfsim-{job_id}.h5")

    @app.get("/v1/jobs/{job_id}/stress-strain", responses=file_errors, tags=["results"])
    def stress_strain(job_id: str = IdParam, _=Depends(auth)):
        return FileResponse(finished_file(job_id, STRESS_STRAIN), media_type="application/json")

    @app.get("/v1/jobs/{job_id}/plot.svg", responses={**file_errors, 200: {"content": {"image/svg+xml": {}}}},
             response_class=FileResponse, tags=["results"])
    def plot_svg(job_id: str = IdParam, _=Depends(auth)):
        return FileResponse(finished_file(job_id, PLOTS[1]), media_type="image/svg+xml")

    @app.get("/v1/jobs/{job_id}/plot.png", responses={**file_errors, 200: {"content": {"image/png": {}}}},
             response_class=FileResponse, tags=["results"])
    def plot_png(job_id: str = IdParam, _=Depends(auth)):
        return FileResponse(finished_file(job_id, PLOTS[0]), media_type="image/png")

    @app.get("/v1/jobs/{job_id}/fill.png", responses={**file_errors, 200: {"content": {"image/png": {}}}},
             response_class=FileResponse, tags=["results"])
    def fill_png(job_id: str = IdParam, _=Depends(auth)):
        """A picture of the job's body after the fill (disks coloured by radius)."""
        return FileResponse(finished_file(job_id, FILL_PNG), media_type="image/png")

    @app.get("/v1/examples", tags=["service"], responses=errors)
    def examples(_=Depends(auth)):
        """The example scenes shipped with grfsim (TOML text and the parsed document)."""
        return {"examples": _examples()}

    static = Path(__file__).parent / "static"

    @app.get("/", include_in_schema=False)
    def dashboard():
        return FileResponse(static / "index.html", media_type="text/html")

    from fastapi.staticfiles import StaticFiles
    app.mount("/static", StaticFiles(directory=static), name="static")

    @app.get("/v1/jobs/{job_id}/events", responses={**errors, 200: {"content": {"text/event-stream": {}}}},
             tags=["jobs"])
    async def events(job_id: str = IdParam, _=Depends(auth)):
        """Server-sent events: a ``progress`` event whenever status, stage or progress
        changes, then one ``end`` event with the final job."""
        job_or_404(job_id)

        async def stream():
            last = None
            while True:
                job = await asyncio.to_thread(store.get, job_id)
                pub = _public(job)
                now = (pub["status"], pub["stage"], round(pub["progress"], 3))
                if now != last:
                    last = now
                    kind = "end" if job["status"] in TERMINAL else "progress"
                    yield f"event: {kind}\ndata: {json.dumps(pub)}\n\n"
                    if kind == "end":
                        return
                await asyncio.sleep(0.3)

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    return app


@lru_cache(maxsize=1)
def _examples() -> list[dict]:
    """examples/*.toml beside the package (the repository or the image): name, the first
    comment line as a description, the text and the parsed scene."""
    import tomllib

    out = []
    import os

    candidates = [os.environ.get("GRFSIM_EXAMPLES_DIR"), Path(__file__).resolve().parents[1] / "examples",
                  Path.cwd() / "examples"]
    folder = next((Path(c) for c in candidates if c and Path(c).is_dir()), None)
    for p in sorted(folder.glob("*.toml")) if folder else ():
        text = p.read_text()
        first = next((ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")), "")
        try:
            Scene.from_dict(tomllib.loads(text))
        except Exception:  # noqa: BLE001 - only valid scenes are offered
            continue
        out.append({"name": p.stem, "description": first, "toml": text})
    return out


def _same(a: str, b: str) -> bool:
    import hmac
    return hmac.compare_digest(a.encode(), b.encode())


def _version() -> str:
    from grfsim import __version__
    return __version__


assert set(STATUSES) == {"queued", "running", "succeeded", "failed", "canceled"}
