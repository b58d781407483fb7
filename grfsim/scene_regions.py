"""The scene document's fill regions (``fill.region``): their shapes, each a strict model
discriminated by ``shape``, and a region's dimension.  Part of ``grfsim.scene``, which
re-exports them."""
from __future__ import annotations

from typing import Annotated, Union, Literal

import numpy as np
from pydantic import Field, field_validator
from pydantic_core import PydanticCustomError

from .documents import MAX_POLYGON_VERTICES, polygon_problem
from .scene_values import Coord, Num, Point2, Point3, StrictModel


class Disk(StrictModel):
    shape: Literal["disk"]
    center: Point2 = (0.0, 0.0)
    radius: Num = Field(gt=0)


class Rectangle(StrictModel):
    shape: Literal["rectangle"]
    min: Point2
    max: Point2

    @field_validator("max")
    @classmethod
    def _above_min(cls, v, info):
        return _above(v, info)


class Polygon(StrictModel):
    shape: Literal["polygon"]
    vertices: list[Point2] = Field(min_length=3, max_length=MAX_POLYGON_VERTICES)

    @field_validator("vertices")
    @classmethod
    def _simple(cls, v):
        problem = polygon_problem(np.asarray(v, dtype=np.float64))
        if problem:
            raise PydanticCustomError("polygon", problem)
        return v


class Sphere(StrictModel):
    shape: Literal["sphere"]
    center: Point3 = (0.0, 0.0, 0.0)
    radius: Num = Field(gt=0)


class Box(StrictModel):
    shape: Literal["box"]
    min: Point3
    max: Point3

    @field_validator("max")
    @classmethod
    def _above_min(cls, v, info):
        return _above(v, info)


class PeriodicBox(StrictModel):
    """A periodic cell (SPEC section 10): 2D or 3D by its corners, every axis periodic."""
    shape: Literal["periodic_box"]
    min: Annotated[list[Coord], Field(min_length=2, max_length=3)]
    max: Annotated[list[Coord], Field(min_length=2, max_length=3)]

    @field_validator("max")
    @classmethod
    def _above_min(cls, v, info):
        lo = info.data.get("min")
        if lo is not None and len(lo) != len(v):
            raise PydanticCustomError("box", "must have as many coordinates as min ({n})", {"n": len(lo)})
        return _above(v, info)


class Cylinder(StrictModel):
    shape: Literal["cylinder"]
    center: Point2 = (0.0, 0.0)
    radius: Num = Field(gt=0)
    height: Num = Field(gt=0)
    z_min: Coord = 0.0


def _above(v, info):
    lo = info.data.get("min")
    if lo is not None and not all(b > a for a, b in zip(lo, v)):
        raise PydanticCustomError("box", "must exceed min in every axis (min={lo}, max={hi})",
                                  {"lo": list(lo), "hi": list(v)})
    return v


RegionSpec = Annotated[Union[Disk, Rectangle, Polygon, Sphere, Box, Cylinder, PeriodicBox],
                      Field(discriminator="shape")]
REGION_DIM = {"disk": 2, "rectangle": 2, "polygon": 2, "sphere": 3, "box": 3, "cylinder": 3}


def region_dim(region) -> int:
    """A region spec's dimension (a periodic box's by its corners)."""
    return len(region.min) if region.shape == "periodic_box" else REGION_DIM[region.shape]
