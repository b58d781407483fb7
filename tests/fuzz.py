"""Mutated scene documents for the API fuzz test (tests/test_fuzz_api.py): types swapped,
extreme and non-finite numbers, huge integers, deep nesting, odd unicode, unknown and missing
fields, broken syntax, TOML and wrong content types.  ``run(url, n, seed, limits)`` submits
them and sorts what came back into failure classes."""
from __future__ import annotations

import copy
import json
import math
import random
import urllib.error
import urllib.request
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

DISK = {"shape": "disk", "center": [0.0, 0.0], "radius": 5.0}
SEEDS = [
    {"dimension": 2, "seed": 3, "device": "cpu",
     "fill": {"method": "grf", "region": DISK, "r1": 1.0, "alpha": 0.999, "o_max": 0.2, "max_rejections": 200}},
    {"dimension": 2, "seed": 1, "device": "cpu",
     "fill": {"method": "grf", "region": DISK, "r1": 1.0, "alpha": 0.9995, "o_max": 0.285, "max_rejections": 300},
     "cure": {"max_steps": 200}, "cut": {"angles": [0, 90], "width": 3.0, "height": 6.0},
     "test": {"strain": 0.01, "samples": 10, "protocol": "thesis"}},
    {"dimension": 2, "device": "cpu", "fill": {"method": "close_pack", "region": DISK, "count": 40}},
    {"dimension": 2, "device": "cpu",
     "fill": {"method": "grf", "region": {"shape": "polygon", "vertices": [[0, 0], [8, 0], [8, 6], [0, 6]]},
              "max_rejections": 100}},
    {"dimension": 3, "device": "cpu",
     "fill": {"method": "grf", "region": {"shape": "sphere", "radius": 3.0}, "alpha": 0.999, "o_max": 0.2,
              "max_rejections": 100}},
]
ODD_TEXT = ["\ud800", "\udfff", "a\x00b", "\u202eevil", "\U0001F600", "e\u0301", "\ufeff", "x" * 5000, "", " ",
            "cuda:99999", "../../etc/passwd", "NaN", "1e999", "true", "null", "<script>", "\n"]
EXTREME = [0, -1, -0.0, 1e-320, 1e-200, 1e-30, 1e30, 1e200, 1.7976931348623157e308, 2**31, 2**53 + 1, 2**63,
           2**64, -2**63, 10**40, 0.5, 1.0, 1, 3, 1e15, 1e12, 1e-12, 100000]
NONFINITE = [math.nan, math.inf, -math.inf]
CONTENT_TYPES = ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", None,
                 "application/json; charset=utf-8", "application/xml", "application/jsonx", "*/*"]


def _paths(doc, prefix=()):
    """Every (path, value) in a nested document."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((prefix + (k,), v))
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((prefix + (i,), v))
            out += _paths(v, prefix + (i,))
    return out


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _deep(rng, depth):
    v = 1
    for _ in range(depth):
        v = {"a": v} if rng.random() < 0.5 else [v]
    return v


def _value(rng: random.Random, old):
    kind = rng.choice(["str", "bool", "null", "list", "dict", "extreme", "nonfinite", "bigint", "text", "deep",
                       "neg", "scale"])
    if kind == "str":
        return str(old)
    if kind == "bool":
        return rng.choice([True, False])
    if kind == "null":
        return None
    if kind == "list":
        return [old] * rng.choice([0, 1, 2, 3, 100, 300])
    if kind == "dict":
        return {"value": old}
    if kind == "extreme":
        return rng.choice(EXTREME)
    if kind == "nonfinite":
        return rng.choice(NONFINITE)
    if kind == "bigint":
        return int("9" * rng.choice([20, 40, 400, 4000]))
    if kind == "text":
        return rng.choice(ODD_TEXT)
    if kind == "deep":
        return _deep(rng, rng.choice([5, 50, 500]))
    if isinstance(old, (int, float)) and not isinstance(old, bool):
        try:
            return -old if kind == "neg" else old * rng.choice([1e-9, 1e3, 1e6, 1e12, 1e100])
        except OverflowError:  # an integer past float's range
            return -old
    return old


def mutate(rng: random.Random, doc: dict) -> dict:
    d = copy.deepcopy(doc)
    for _ in range(rng.choice([1, 1, 2, 3])):
        paths = _paths(d)
        leaves = [(p, v) for p, v in paths if not isinstance(v, (dict, list))]
        op = rng.random()
        if op < 0.65 and paths:
            path, old = rng.choice(leaves if leaves and rng.random() < 0.8 else paths)
            try:
                _set(d, path, _value(rng, old))
            except (KeyError, IndexError, TypeError):
                pass
        elif op < 0.75:
            target = rng.choice([d] + [v for _, v in paths if isinstance(v, dict)])
            target[rng.choice(["colour", "\ud800", "fill ", "max_steps", "🙂", "x" * 300])] = rng.choice(EXTREME)
        elif op < 0.85 and paths:
            path, _ = rng.choice(paths)
            node = d
            for k in path[:-1]:
                node = node[k]
            if isinstance(node, dict):
                node.pop(path[-1], None)
        else:
            section = rng.choice(["fill", "cure", "cut", "test", "material", "integrator"])
            d[section] = rng.choice([None, [], "x", 1, {}, {"method": "body", "from_job": "0" * 32},
                                     {"max_steps": 10**12}, {"method": "grf", "region": {"shape": "polygon",
                                                                                          "vertices": _vertices(rng)}}])
    return d


def _vertices(rng):
    m = rng.choice([3, 50, 257, 2000])
    return [[rng.uniform(-10, 10), rng.uniform(-10, 10)] for _ in range(m)]


def _toml(doc) -> str:
    """A TOML rendering (inline tables) good enough for the fuzz: nan and inf as TOML has them."""
    def val(v, depth=0):
        if depth > 100:
            return "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]"
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "nan" if v != v else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x, depth + 1) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(str(k))} = {val(x, depth + 1)}" for k, x in v.items()
                                   if x is not None) + "}"
        return '""'
    return "\n".join(f"{json.dumps(str(k))} = {val(v)}" for k, v in doc.items() if v is not None) + "\n"


def _read_toml(body: bytes):
    import tomllib

    try:
        return tomllib.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return None


def cases(n: int, seed: int = 0):
    """n fuzz cases: (label, body bytes, headers, the document or None)."""
    rng = random.Random(seed)
    for i in range(n):
        doc = mutate(rng, rng.choice(SEEDS))
        r = rng.random()
        headers = {"Content-Type": "application/json"}
        if r < 0.70:
            body, label = json.dumps(doc).encode(), "json"
        elif r < 0.80:
            body, label = _toml(doc).encode("utf-8", "surrogatepass"), "toml"
            headers = {"Content-Type": "application/toml"}
            doc = _read_toml(body)  # what the TOML carries (it has no null: such keys are left out)
        elif r < 0.88:
            ct = rng.choice(CONTENT_TYPES)
            body, label = json.dumps(doc).encode(), f"content-type {ct}"
            headers = {} if ct is None else {"Content-Type": ct}
            if ct is None or not ct.startswith("application/json"):
                doc = None  # the content type alone decides: not a scene the service should take
        else:
            kind = rng.choice(["deep", "bigint", "truncated", "utf8", "empty", "root", "nan-literal", "dup"])
            label, doc = f"raw {kind}", None
            body = {"deep": lambda: b'{"fill": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
                    "bigint": lambda: b'{"seed": ' + b"7" * 5000 + b', "fill": {"method": "grf", "region": {"shape": '
                                                                   b'"disk", "radius": 5.0}}}',
                    "truncated": lambda: json.dumps(SEEDS[0]).encode()[:rng.randint(1, 60)],
                    "utf8": lambda: b'{"device": "\xff\xfe"}',
                    "empty": lambda: b"",
                    "root": lambda: rng.choice([b"[]", b"1", b'"x"', b"null", b"true"]),
                    "nan-literal": lambda: json.dumps(SEEDS[0]).replace('"alpha": 0.999', '"alpha": NaN').encode(),
                    "dup": lambda: b'{"fill": 1, "fill": ' + json.dumps(SEEDS[0]["fill"]).encode() + b"}"}[kind]()
        if rng.random() < 0.05:
            headers["Idempotency-Key"] = rng.choice(["k", "\x7f", "é", "x" * 300, str(i)])
        yield label, body, headers, doc


def post(url: str, body: bytes, headers: dict, token: str | None = None):
    h = dict(headers)
    if token:
        h["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(url + "/v1/jobs", data=body, method="POST", headers=h)
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
    except (urllib.error.URLError, ConnectionError, TimeoutError) as e:
        return 599, str(e).encode()


def verdict(label, status, reply, doc, limits) -> str | None:
    """The failure class of one answer, or None when it is as it should be."""
    from grfsim.errors import InputError
    from grfsim.estimate import check
    from grfsim.scene import Scene

    if status >= 500:
        return f"{status} on submit ({label})"
    if status not in (200, 201):
        return None
    if doc is None:
        return f"accepted a body that is not a scene document ({label})"
    try:
        scene = Scene.from_dict(doc)
    except InputError as e:
        return f"accepted a document the strict scene refuses ({e.field}: {e.message.split(',')[0][:40]})"
    except Exception as e:  # noqa: BLE001 - reported as a class
        return f"accepted a document that breaks the scene ({type(e).__name__})"
    try:
        check(scene, limits)
    except InputError as e:
        return f"accepted a job over a limit ({e.field})"
    return None


def run(url: str, n: int, seed: int, limits, threads: int = 4, token: str | None = None) -> dict:
    """Submit n cases; returns {'cases', 'accepted', 'classes' (Counter), 'ids'}."""
    todo = list(cases(n, seed))

    def one(case):
        label, body, headers, doc = case
        st, reply = post(url, body, headers, token)
        job = None
        if st in (200, 201):
            try:
                job = json.loads(reply)["id"]
            except (ValueError, KeyError, TypeError):
                job = None
        return verdict(label, st, reply, doc, limits), job

    with ThreadPoolExecutor(threads) as ex:
        results = list(ex.map(one, todo))
    classes = Counter(v for v, _ in results if v)
    examples = {}
    for (v, _), case in zip(results, todo):
        if v and v not in examples:
            examples[v] = case[1][:300]
    ids = [j for _, j in results if j]
    return {"cases": len(todo), "accepted": len(ids), "classes": classes, "ids": ids, "examples": examples}


# ---- valid scenes with extreme numbers (for the estimate) -------------------------------------------
NUMERIC_SEEDS = SEEDS + [
    {"dimension": 2, "fill": {"method": "grf", "region": {"shape": "rectangle", "min": [0, 0], "max": [10, 5]}},
     "material": {"k_c": 10.0, "k_t": 3.0, "c_c": 0.5, "c_t": 0.2, "beta": 20.0, "attraction_ratio": 2.0,
                  "density": 2.0},
     "integrator": {"steps_per_period": 40.0}, "cure": {"max_steps": 100, "check_every": 10},
     "cut": {"angles": [0, 45], "width": 2.0, "height": 4.0}, "test": {"strain": 0.02, "samples": 50,
                                                                        "wall_speed": 0.01}},
    {"dimension": 3, "fill": {"method": "close_pack", "region": {"shape": "cylinder", "radius": 3.0, "height": 5.0},
                              "radius": 0.5},
     "cut": {"angles": [0], "width": 2.0, "height": 3.0, "depth": 2.0}, "test": {"protocol": "thesis"}},
    {"dimension": 3, "fill": {"method": "grf", "region": {"shape": "box", "min": [0, 0, 0], "max": [4, 4, 4]},
                              "rejection_count": "consecutive", "sampling": "region"}},
]


def numeric_documents(n: int, seed: int = 0):
    """n documents with 1-3 numbers set to random magnitudes (1e-300 .. 1e300, either sign;
    integers up to 2^63), most of them valid scenes: the estimate's inputs at their extremes."""
    rng = random.Random(seed)
    for _ in range(n):
        d = copy.deepcopy(rng.choice(NUMERIC_SEEDS))
        leaves = [(p, v) for p, v in _paths(d) if isinstance(v, (int, float)) and not isinstance(v, bool)]
        for _ in range(rng.choice([1, 2, 3])):
            p, v = rng.choice(leaves)
            x = 10 ** rng.uniform(-300, 300) * rng.choice([1, 1, 1, -1])
            if isinstance(v, int):
                x = int(min(abs(x), 2**63)) if rng.random() < 0.5 else rng.choice([0, 1, 2, 3, 10, 2**31, 2**62])
            elif rng.random() < 0.5:
                x = v * rng.choice([0.5, 0.999, 1.001, 2, 1e-6, 1e6])
            _set(d, p, x)
        yield d
