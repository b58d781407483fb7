"""Every error the API answers is an RFC 9457 problem document, made in one place.

    {"type": "urn:grfsim:problem:limit", "title": "Over a work limit", "status": 422,
     "detail": "fill.region: about 3.1e+09 particles, over ...", "field": "fill.region",
     "estimate": 3.1e9, "limit": 2e6}

``type`` names the kind of problem (``about:blank`` when the HTTP status says it all),
``detail`` says what happened to this request, and the extension members say what to change:
``field`` (a scene field, a header or ``body``), ``estimate`` and ``limit`` for a limit, ``key``
for an idempotency key.  Handlers raise ``Problem``; FastAPI's and Starlette's own errors
(request validation, 404 of an unknown route, 405) come out the same way, and so does any
exception a handler did not expect (500, with nothing of its text: it goes to the log).
"""
from __future__ import annotations

import json
import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response

MEDIA = "application/problem+json"
log = logging.getLogger("grfsim.service")

TITLES = {400: "Bad request", 401: "Not authenticated", 403: "Forbidden", 404: "Not found",
          405: "Method not allowed", 409: "Conflict", 413: "Request body too large", 415: "Unsupported media type",
          422: "Invalid request", 429: "Too many requests", 500: "Internal error"}


class ProblemModel(BaseModel):
    """The problem document (RFC 9457) and grfsim's extension members."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str | None = None
    field: str | None = None
    estimate: float | None = None
    limit: float | None = None
    key: str | None = None


class Problem(Exception):
    """Raise in a handler to answer with a problem document."""

    def __init__(self, status: int, detail: str, *, type: str = "about:blank", title: str | None = None,
                 field: str | None = None, headers: dict | None = None, **extensions: Any):
        super().__init__(detail)
        self.status, self.detail, self.type = status, detail, type
        self.title = title or TITLES.get(status, "Error")
        self.field, self.headers, self.extensions = field, headers or {}, extensions


def invalid(field: str, detail: str, status: int = 422) -> Problem:
    return Problem(status, detail, type="urn:grfsim:problem:invalid-input", title="Invalid input", field=field)


def response(p: Problem, instance: str | None = None) -> Response:
    doc = {"type": p.type, "title": p.title, "status": p.status, "detail": p.detail}
    if instance:
        doc["instance"] = instance
    if p.field is not None:
        doc["field"] = p.field
    for k, v in p.extensions.items():
        if v is not None:
            doc[k] = v if not isinstance(v, float) or math.isfinite(v) else None
    body = json.dumps(doc, ensure_ascii=True, allow_nan=False).encode()  # ASCII: any text renders
    return Response(body, status_code=p.status, media_type=MEDIA, headers=p.headers)


def documented(*statuses: int) -> dict:
    """The ``responses`` entry of a route for these error statuses (problem+json)."""
    ref = {"schema": {"$ref": "#/components/schemas/ProblemModel"}}
    return {s: {"model": ProblemModel, "description": TITLES.get(s, "Error"), "content": {MEDIA: ref}}
            for s in statuses}


def install(app: FastAPI) -> None:
    """Route every error through ``response``."""

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem):
        return response(exc, request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else TITLES.get(exc.status_code, "Error")
        return response(Problem(exc.status_code, detail, headers=getattr(exc, "headers", None)), request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errs = exc.errors()
        first = errs[0] if errs else {"loc": ["body"], "msg": "invalid request"}
        loc = [str(x) for x in first.get("loc", []) if x not in ("body", "query", "path", "header")]
        field = ".".join(loc) or "request"
        if first.get("loc", [None])[0] == "header":
            field = field.replace("_", "-").title()
        return response(invalid(field, f"{field}: {first.get('msg')}"), request.url.path)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return response(Problem(500, "internal error: the service logged it; please report it",
                                type="urn:grfsim:problem:internal"), request.url.path)
