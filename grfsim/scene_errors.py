"""A scene document's problems in the project's words: every problem at once, each with its
field (``fill.region.center[2]: required``), none in the schema library's phrasing."""
from __future__ import annotations

import re

from pydantic import ValidationError

from .errors import InputError
from .regions import KINDS

# the schema's own names for the members of a tagged union: not fields of the document
_TAGS = {"grf", "close_pack", "body", *KINDS, "table", "lognormal"}


class SceneError(InputError):
    """The problems of a scene document: ``problems`` lists (field, message), every one; the
    first names ``field`` and ``message`` holds them all, one a line."""

    def __init__(self, problems: list[tuple[str, str]]):
        self.problems = problems
        first, msg = problems[0]
        rest = "".join(f"\n{f}: {m}" for f, m in problems[1:])
        super().__init__(first, msg + rest)

    def __reduce__(self):
        return (type(self), (self.problems,))


def scene_error(e: ValidationError) -> SceneError:
    """The ``ValidationError`` of a scene as a SceneError (duplicates dropped)."""
    out = []
    for err in e.errors():
        p = (field_of(err["loc"]), message(err))
        m = _NAMED.match(p[1]) if p[0] == "scene" else None
        if m:  # a check across fields that names the field it is about
            p = (m.group(1), p[1][m.end():])
        if p not in out:
            out.append(p)
    return SceneError(out)


def field_of(loc) -> str:
    """``('fill', 'grf', 'region', 'sphere', 'center', 2)`` -> ``fill.region.center[2]``."""
    out = ""
    for x in loc:
        if isinstance(x, int):
            out += f"[{x}]"
            continue
        x = str(x)
        if x in _TAGS or x.startswith(("function-", "tagged-union", "json-or-python")):
            continue
        out += ("." if out else "") + _shown(x)
    return out or "scene"


def message(err: dict) -> str:
    t, ctx, msg = err["type"], err.get("ctx") or {}, err["msg"]
    if t == "missing":
        return "required"
    if t == "extra_forbidden":
        return "unknown field (not part of the scene document)"
    if t == "value_error":
        return str(ctx.get("error", msg)).removeprefix("Value error, ")
    if t == "union_tag_invalid":
        return f"{ctx.get('tag')!r} is not one of {ctx.get('expected_tags')}"
    if t == "union_tag_not_found":
        return f"required: the {ctx.get('discriminator', 'kind').strip(chr(39))} field, to say which kind this is"
    if t in _BOUNDS:
        return _BOUNDS[t].format(**ctx)
    if t == "literal_error":
        return f"must be {ctx.get('expected')}"
    if t in ("too_short", "too_long"):
        n = ctx.get("min_length" if t == "too_short" else "max_length")
        return f"must have at {'least' if t == 'too_short' else 'most'} {n} item{'s' if n != 1 else ''}, " \
               f"not {ctx.get('actual_length')}"
    if t in ("model_type", "dict_type", "model_attributes_type"):
        return "must be a table/object"
    if t in ("list_type", "tuple_type"):
        return "must be a list"
    return _plain(msg)


_NAMED = re.compile(r"^([a-z_]+(?:\.[a-z_]+)+): ")
_BOUNDS = {"greater_than": "must be greater than {gt}", "greater_than_equal": "must be at least {ge}",
           "less_than": "must be less than {lt}", "less_than_equal": "must be at most {le}",
           "string_pattern_mismatch": "must match {pattern}"}


def _plain(msg: str) -> str:
    """The library's remaining phrasings in ours ("Input should be" -> "must be")."""
    msg = msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")
    return re.sub(r"^Input should be ", "must be ", msg)


def _shown(name: str) -> str:
    """A field name as a message may print it: printable (escaped otherwise) and short."""
    if not name.isprintable():
        name = name.encode("unicode_escape", "backslashreplace").decode("ascii")
    return name if len(name) <= 80 else name[:77] + "..."
