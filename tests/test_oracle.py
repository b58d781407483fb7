"""The redesign oracle: the reference jobs give bit-identical results (tests/oracle.py).

A change that moves code must not move a single bit of these; a change that means to change
results re-records them (``python tests/oracle.py record KIND``) in its own commit, saying why."""
import json

import pytest

import oracle


def first_difference(a, b, path="$"):
    """The first path where two canonical documents differ, or None."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(set(a) ^ set(b))} differ"
        for k in a:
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
    assert (first_difference(a, b) or "").startswith("$.x[2].y: 0.1 != ")
