"""The linear stage in a job: settled specimens shared with the quasi-static test, the
report in the stress-strain JSON and the HDF5, and a body off balance refused by name."""
import json

import numpy as np
import pytest

import grfsim
from grfsim.linear import NotAtBalance
from grfsim.results import read_job_result
from grfsim.scene import Linear
from pathlib import Path

TINY = Path(__file__).resolve().parents[1] / "examples" / "tiny.toml"


@pytest.fixture(scope="module")
def with_linear():
    scene = grfsim.Scene.from_file(TINY).model_copy(update={"linear": Linear()})
    return grfsim.run(scene, device="cpu")


def test_linear_stage_reports_each_specimen_and_the_tensor(with_linear):
    lin = with_linear.linear
    assert set(lin.stiffness) == {"0", "45", "90"} and all(s > 0 for s in lin.stiffness.values())
    S = np.array(list(lin.stiffness.values()))
    want = 200 * np.abs(S - S.mean()) / (S + S.mean())
    np.testing.assert_allclose(list(lin.isotropic_deviation.values()), want, rtol=1e-12)
    C = lin.tensor.C
    assert np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > 0)  # a stable body: C positive definite
    assert all(s.balance < 1e-4 for s in lin.specimens)  # settled first


def test_the_test_after_the_linear_stage_is_the_test_alone(with_linear):
    """The linear stage's settle is the quasi-static test's: the test reuses it, bit for bit."""
    alone = grfsim.run(grfsim.Scene.from_file(TINY), device="cpu")
    for a, b in zip(alone.test.specimens, with_linear.test.specimens):
        assert np.array_equal(a.stress, b.stress) and np.array_equal(a.strain, b.strain)


def test_linear_report_in_json_and_hdf5(with_linear, tmp_path):
    doc = json.loads(json.dumps(with_linear.stress_strain()))
    assert doc["linear"]["stiffness"] == with_linear.linear.stiffness
    with_linear.write(tmp_path / "j.h5", xdmf=False)
    back = read_job_result(tmp_path / "j.h5")
    assert back["linear"]["isotropic_deviation"] == with_linear.linear.isotropic_deviation
    import h5py
    with h5py.File(tmp_path / "j.h5") as f:
        np.testing.assert_array_equal(f["linear/tensor/C"][()], with_linear.linear.tensor.C)
        np.testing.assert_array_equal(f["linear/stiffness"][()], [s.stiffness for s in with_linear.linear.specimens])


def test_a_body_off_balance_is_refused_by_name():
    """Straight from the fill the body is far from balance: its tensor is refused, naming the
    residual force and the tolerance (the linear stage brings a body to balance first)."""
    doc = grfsim.Scene.from_file(TINY).to_dict()
    for k in ("cure", "cut", "test"):
        doc.pop(k)
    body = grfsim.run(doc, device="cpu").body
    with pytest.raises(NotAtBalance, match="balance_tol.*residual force.*k_c D0"):
        grfsim.linear_response(body)
