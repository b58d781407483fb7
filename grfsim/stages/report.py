"""The isotropy report as the pipeline's last stage (``grfsim.isotropy.report``): the
fabric of the body and its specimens, and with a test the isotropic deviation; its HDF5
group."""
from __future__ import annotations

import json

import numpy as np

from ..isotropy import angle_key, report


def run_isotropy(job) -> None:
    res, test = job.result, job.scene.test
    res.isotropy = report(res.test, res.body, res.specimens, target_strain=test.strain if test else None)


def write_isotropy(f, res) -> None:
    """/isotropy: delta and the fabric's anisotropy by angle, the body's, the whole report."""
    iso = res.isotropy
    ig = f.create_group("isotropy")
    ig.create_dataset("angle", data=np.asarray(iso.angles, dtype=np.float64))
    # one value per angle always (NaN without a test: no curve, no delta), so the table's shape is fixed
    delta = iso.isotropic_deviation or {}
    ig.create_dataset("isotropic_deviation", data=np.asarray([delta.get(angle_key(a), np.nan) for a in iso.angles],
                                                             dtype=np.float64))
    ig.create_dataset("fabric_anisotropy",
                      data=np.asarray([iso.specimen_fabric[angle_key(a)].anisotropy for a in iso.angles]))
    ig.attrs["body_fabric_anisotropy"] = iso.body_fabric.anisotropy
    ig.attrs["report"] = json.dumps(iso.to_dict())
