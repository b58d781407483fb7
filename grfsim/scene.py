"""The scene document (SPEC section 7): one schema for the CLI, the Python API and the REST API.

JSON and TOML carry the same fields; unknown fields are errors.  ``Scene.from_file(path)``
and ``Scene.from_dict(d)`` raise ``InputError`` naming the field (``fill.alpha: ...``).
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


Critical = Literal["critical_middle"]


class Material(_Model):
    density: float = Field(1.0, gt=0)
    k_c: float = Field(62.83, gt=0)
    k_t: float = Field(20.94, ge=0)
    c_c: Union[float, Critical] = "critical_middle"
    c_t: Union[float, Critical] = "critical_middle"
    beta: float = Field(50.0, gt=0, description="band sharpness, per D0 (non-dimensional)")
    attraction_ratio: float = Field(1.5, ge=1.0, description="R = attraction_ratio * r")
    stiffness_law: Literal["constant", "proportional_to_mass"] = "constant"

    @model_validator(mode="after")
    def _damping(self):
        for name in ("c_c", "c_t"):
            v = getattr(self, name)
            if not isinstance(v, str) and not v >= 0:
                raise ValueError(f"{name} must be >= 0 or 'critical_middle'")
        return self


class Integrator(_Model):
    method: Literal["rk2", "velocity_verlet"] = "rk2"
    steps_per_period: float = Field(50.0, gt=0)
    skin: float = Field(0.3, gt=0, description="neighbour-list buffer, in D0")


class Disk(_Model):
    shape: Literal["disk"]
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = Field(gt=0)


class Rectangle(_Model):
    shape: Literal["rectangle"]
    min: tuple[float, float]
    max: tuple[float, float]


class Polygon(_Model):
    shape: Literal["polygon"]
    vertices: list[tuple[float, float]] = Field(min_length=3)


class Sphere(_Model):
    shape: Literal["sphere"]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = Field(gt=0)


class Box(_Model):
    shape: Literal["box"]
    min: tuple[float, float, float]
    max: tuple[float, float, float]


class Cylinder(_Model):
    shape: Literal["cylinder"]
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = Field(gt=0)
    height: float = Field(gt=0)
    z_min: float = 0.0


RegionSpec = Annotated[Union[Disk, Rectangle, Polygon, Sphere, Box, Cylinder], Field(discriminator="shape")]
REGION_DIM = {"disk": 2, "rectangle": 2, "polygon": 2, "sphere": 3, "box": 3, "cylinder": 3}


class GRFFill(_Model):
    method: Literal["grf"]
    region: RegionSpec
    r1: float = Field(1.0, gt=0)
    alpha: float = Field(0.999925, gt=0, le=1)
    o_max: float = Field(0.285, ge=0, lt=1)
    max_rejections: int = Field(100_000, ge=0)
    rejection_count: Literal["total", "consecutive"] = "total"
    sampling: Literal["bbox", "region"] = "bbox"


class ClosePackFill(_Model):
    method: Literal["close_pack"]
    region: RegionSpec
    radius: float | None = Field(None, gt=0)
    count: int | None = Field(None, ge=1)

    @model_validator(mode="after")
    def _one(self):
        if (self.radius is None) == (self.count is None):
            raise ValueError("give exactly one of 'radius' and 'count'")
        return self


class BodyFill(_Model):
    method: Literal["body"]
    path: str | None = None
    from_job: str | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.path is None) == (self.from_job is None):
            raise ValueError("give exactly one of 'path' (CLI) and 'from_job' (API)")
        return self


FillSpec = Annotated[Union[GRFFill, ClosePackFill, BodyFill], Field(discriminator="method")]


class Cure(_Model):
    method: Literal["damped", "fire"] = Field(
        "damped", description="damped: dynamics with the material's damping (and the background drag) to rest; "
                              "fire: the FIRE minimiser on the undamped forces, to force balance")
    max_steps: int = Field(200_000, ge=0)
    ke_tolerance: float = Field(1e-8, gt=0, description="kinetic energy per particle, in m0 (D0 omega0)^2")
    speed_tolerance: float = Field(1e-5, gt=0, description="largest speed, in D0 omega0")
    accelerator: Literal["none", "background"] = "background"
    background_damping: float | Literal["auto"] = Field(
        "auto", description="damping ratio of the absolute-velocity drag, in omega0; 'auto': critical for the "
                          "body's slowest elastic mode (stages.slowest_mode_damping)")

    @field_validator("background_damping", mode="before")
    @classmethod
    def _damping_ratio(cls, v):
        if v == "auto":
            return v
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{v!r}: must be a number between 0 and 100, or 'auto'") from None
        if not (0.0 <= x <= 100.0):
            raise ValueError(f"{v}: must be between 0 and 100, or 'auto'")
        return x
    check_every: int = Field(200, ge=1)
    force_tolerance: float = Field(1e-5, gt=0, description="fire: the largest residual force on a particle, in "
                                                          "k_c D0 (k_c the body's largest)")


class Cut(_Model):
    angles: list[float] = Field(default_factory=lambda: [0.0, 30.0, 60.0, 90.0], min_length=1)
    width: float = Field(gt=0)
    height: float = Field(gt=0)
    depth: float | None = Field(None, gt=0, description="3D only: the box's third side")


class Test(_Model):
    __test__ = False  # not a pytest test class
    strain: float = Field(0.04, gt=0, lt=0.5)
    samples: int = Field(1375, ge=2)
    protocol: Literal["quasi_static", "thesis"] = "quasi_static"
    wall_speed: float | None = Field(None, gt=0, description="each wall's speed in D0 omega0; default by protocol")
    settle: bool | None = Field(None, description="let the cut specimens come to rest (a cure with the default "
                                                   "tolerances) before the walls close; default: yes for "
                                                   "quasi_static, no for thesis (its code tests straight after "
                                                   "the cut)")

    @property
    def settles(self) -> bool:
        return self.protocol == "quasi_static" if self.settle is None else self.settle


class Linear(_Model):
    """The linear response (SPEC section 8): each specimen's stiffness (the specimens settled
    first, as the quasi-static test settles them) and the body's elastic tensor."""
    platen: Literal["glued", "wall_springs"] = "glued"
    specimens: bool = Field(True, description="each cut specimen's stiffness (needs a cut stage)")
    tensor: bool = Field(True, description="the body's elastic tensor (the body must be at force balance)")
    balance_tolerance: float = Field(1e-4, gt=0, le=1, description="the largest residual force on a free particle, "
                                                                  "in k_c D0")


class Scene(_Model):
    dimension: Literal[2, 3] = 2
    seed: int = Field(0, ge=0)
    device: str = "auto"
    precision: Literal["float32", "float64"] = "float32"
    material: Material = Field(default_factory=Material)
    integrator: Integrator = Field(default_factory=Integrator)
    fill: FillSpec
    cure: Cure | None = None
    cut: Cut | None = None
    test: Test | None = None
    linear: Linear | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.fill.method != "body" and REGION_DIM[self.fill.region.shape] != self.dimension:
            raise ValueError(f"fill.region.shape {self.fill.region.shape!r} is {REGION_DIM[self.fill.region.shape]}D "
                             f"but dimension is {self.dimension}")
        if self.test is not None and self.cut is None:
            raise ValueError("a test stage needs a cut stage (the specimens it compresses)")
        if self.linear is not None and self.linear.specimens and self.cut is None:
            raise ValueError("linear.specimens needs a cut stage (or set linear.specimens = false)")
        return self

    @property
    def stages(self) -> list[str]:
        return ["fill"] + [s for s in ("cure", "cut", "linear", "test") if getattr(self, s) is not None]

    # ---- construction with errors that name the field ------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> "Scene":
        try:
            return cls.model_validate(data)
        except ValidationError as e:
            raise _input_error(e) from None

    @classmethod
    def from_file(cls, path: str | Path) -> "Scene":
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise InputError("scene", f"cannot read {path}: {e.strerror}") from None
        try:
            data = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
            raise InputError("scene", f"{path} is not valid {'TOML' if path.suffix == '.toml' else 'JSON'}: {e}") \
                from None
        if not isinstance(data, dict):
            raise InputError("scene", "the document must be a table/object")
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        return self.model_dump(mode="json", exclude_none=True)


def _input_error(e: ValidationError) -> InputError:
    errs = e.errors()
    first = errs[0]
    loc = [str(x) for x in first["loc"] if not (isinstance(x, str) and x in
                                              ("grf", "close_pack", "body", "disk", "rectangle", "polygon", "sphere",
                                               "box", "cylinder", "function-after[_consistent()]"))]
    loc = [x for x in loc if not x.startswith("function-") and not x.startswith("tagged-union")]
    field = ".".join(loc) or "scene"
    msg = first["msg"]
    if first["type"] == "extra_forbidden":
        msg = "unknown field (not part of the scene document)"
    more = f" (and {len(errs) - 1} more problem{'s' if len(errs) > 2 else ''})" if len(errs) > 1 else ""
    return InputError(field, msg + more)
