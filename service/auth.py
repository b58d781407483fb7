"""Who is calling: the client a request acts for.

With tokens (GRFSIM_API_TOKENS_FILE, GRFSIM_API_TOKEN) a client is the name its token is
given to, and a request without a known token is refused (401).  Without tokens the service
listens on loopback only, and a client is its network address (the peer's, or the one a
trusted proxy forwards: uvicorn believes X-Forwarded-For only from GRFSIM_TRUSTED_PROXIES).
Every job belongs to the client that submitted it; every route answers another client's job
as it answers a job that does not exist (404).
"""
from __future__ import annotations

import hmac

from fastapi import Header, Request

from .problems import Problem


def client_of(request: Request, authorization: str | None = Header(
        None, description="Bearer token (when the service has tokens)")) -> str:
    """The calling client's name, as the store keeps it ('token:NAME' or 'addr:HOST')."""
    settings = request.app.state.settings
    if not settings.tokens:
        host = request.client.host if request.client else "unknown"
        return f"addr:{host}"
    name = _name_of(settings.tokens, authorization)
    if name is None:
        raise Problem(401, "missing or unknown token: send 'Authorization: Bearer <token>'",
                      headers={"WWW-Authenticate": "Bearer"}, field="Authorization")
    return f"token:{name}"


def _name_of(tokens: dict[str, str], authorization: str | None) -> str | None:
    if not authorization or not authorization.startswith("Bearer "):
        return None
    given = authorization[7:].strip().encode("utf-8", "surrogateescape")
    found = None
    for token, name in tokens.items():  # every token compared, in constant time each
        if hmac.compare_digest(given, token.encode()):
            found = name
    return found


LOOPBACK = ("127.0.0.1", "::1", "localhost")


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")
