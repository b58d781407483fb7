"""The redesign oracle: the reference jobs give bit-identical results (tests/oracle.py).

A change that moves code must not move a single bit of these; a change that means to change
results re-records them (``python tests/oracle.py record KIND``) in its own commit, saying why."""
import json

import pytest

import oracle


def first_difference(a, b, path="$"):
    """The first path where document ``a`` does not reproduce the recorded ``b``, or None:
    every recorded value must come back bit for bit; ``a`` may hold fields ``b`` lacks (a
    result may gain fields without changing one recorded)."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        if not b.keys() <= a.keys():
            return f"{path}: recorded keys {sorted(set(b) - set(a))} missing"
        for k in b:
            d = first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    same = a == b or (isinstance(a, float) and a != a and b != b)  # NaN equals NaN here
    return None if same else f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize("kind", list(oracle.KINDS))
def test_reference_job_is_bit_identical(kind):
    got = json.loads(json.dumps(oracle.KINDS[kind]()))  # through JSON, as recorded
    assert first_difference(got, oracle.load(kind)) is None


def test_first_difference_finds_one_bit():
    a = {"x": [1.0, 2.0, {"y": 0.1}]}
    b = {"x": [1.0, 2.0, {"y": 0.1 + 2**-56}]}
    assert first_difference(a, a) is None
    assert first_difference({"x": 1, "new": 2}, {"x": 1}) is None  # a field added
    assert "missing" in first_difference({"new": 2}, {"x": 1})  # a field lost
    assert (first_difference(a, b) or "").startswith("$.x[2].y: 0.1 != ")
