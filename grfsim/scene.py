"""The scene document (SPEC section 7): one schema for the CLI, the Python API and the REST API.

JSON and TOML carry the same fields; unknown fields are errors.  ``Scene.from_file(path)``
and ``Scene.from_dict(d)`` raise ``InputError`` naming the field (``fill.alpha: ...``).

The document is strict: a number is a JSON/TOML number (an integer is a valid float; a
string or a boolean is not a number), finite (NaN and infinities are refused with "must be a
finite number"); an integer field takes integers only, each with a bound (the seed to 64
bits); ``device`` names a device (``auto``, ``cpu``, ``cuda``, ``cuda:N``); text is printable;
lists and polygons have a length cap.  ``parse(text, kind)`` reads JSON or TOML with limits on
size, nesting depth and integer length, so a hostile document is an ``InputError``, never a
crash.  Whether the work a valid scene asks for is affordable is ``grfsim.estimate``'s to say.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, Field, WithJsonSchema, ValidationError, field_validator, model_serializer, model_validator
from pydantic_core import PydanticCustomError

from .documents import (MAX_DEPTH, MAX_DOCUMENT_BYTES, MAX_INT_DIGITS, MAX_POLYGON_VERTICES,  # noqa: F401
                        check_depth, parse, polygon_problem)
from . import material as defaults
from .engine import integrators
from .errors import InputError
from .scene_doc import SCENE_DOC
from .scene_errors import scene_error
from .scene_regions import (REGION_DIM, Box, Cylinder, Disk, PeriodicBox, Polygon, Rectangle,  # noqa: F401
                            RegionSpec, Sphere, region_dim)
from .scene_values import (INT64, Bool, Device, Int, Num, StrictModel, Text, strict_integer,
                           strict_number, strict_text, word_or_number)

MAX_ANGLES = 64  # specimens per test (they run side by side in one simulation)


Critical = Literal["critical_middle"]
Damping = Annotated[Union[float, Critical], BeforeValidator(word_or_number("critical_middle"))]


HERTZ_FIELDS = ("law", "youngs_modulus", "poisson_ratio", "restitution", "overlap")


class Material(StrictModel):
    density: Num = Field(defaults.DENSITY, gt=0)
    k_c: Num = Field(defaults.K_C, gt=0)
    k_t: Num = Field(defaults.K_T, ge=0)
    c_c: Damping = defaults.DAMPING
    c_t: Damping = defaults.DAMPING
    beta: Num = Field(defaults.BETA, gt=0, description="band sharpness, per D0 (non-dimensional)")
    attraction_ratio: Num = Field(defaults.ATTRACTION_RATIO, ge=1.0, le=100.0, description="R = attraction_ratio * r")
    stiffness_law: Literal["constant", "proportional_to_mass"] = defaults.STIFFNESS_LAW
    # the contact law (grfsim.laws, docs/contact_laws.md); the fields below are the Hertz law's
    law: Literal["banded", "hertz"] = defaults.LAW
    youngs_modulus: Num | None = Field(None, gt=0, description="E (force / length^2), law = 'hertz'")
    poisson_ratio: Num = Field(defaults.POISSON_RATIO, gt=-1.0, lt=0.5, description="nu, law = 'hertz'")
    restitution: Num = Field(defaults.RESTITUTION, gt=0.0, le=1.0,
                             description="restitution coefficient e of the Hertz dashpot (1: undamped)")
    overlap: Num = Field(defaults.HERTZ_OVERLAP, gt=0.0, le=0.5,
                         description="the largest overlap expected, in D0: the Hertz law's step is set at it")

    @model_validator(mode="after")
    def _damping(self):
        for name in ("c_c", "c_t"):
            v = getattr(self, name)
            if not isinstance(v, str) and not v >= 0:
                raise ValueError(f"{name} must be >= 0 or 'critical_middle'")
        if self.law == "hertz" and self.youngs_modulus is None:
            raise ValueError("youngs_modulus must be given for law = 'hertz'")
        stray = sorted((set(HERTZ_FIELDS) - {"law"}) & self.model_fields_set) if self.law == "banded" else []
        if stray:  # a field the banded law never reads is a mistaken document, not a default
            raise ValueError(f"{', '.join(stray)}: read only by law = 'hertz' (this material's law is 'banded')")
        return self

    @model_serializer(mode="wrap")
    def _law_fields(self, handler):
        """A banded material's document leaves the Hertz law's fields out (as before they existed)."""
        d = handler(self)
        if self.law == "banded":
            for name in HERTZ_FIELDS:
                d.pop(name, None)
        return d


def registered(allowed):
    """A validator's check that a method is one of ``allowed()`` (the integrator registry's
    names, asked at validation time), its message as a Literal's."""
    def check(v):
        names = allowed()
        if not (isinstance(v, str) and v in names):
            raise ValueError(f"must be {integrators.choices(names)}")
        return v
    return check


def method_names(allowed):
    """A method name checked against ``allowed()`` when validated; the schema lists the names
    registered when the scene module is imported."""
    return Annotated[str, BeforeValidator(registered(allowed)), WithJsonSchema({"type": "string", "enum": list(allowed())})]


# the methods by name, from the registry: the dynamics for integrator.method, the minimisers
# (beside the cure's own 'auto' and 'damped') for cure.method
Dynamics = method_names(lambda: integrators.names(minimiser=False))
CureMethod = method_names(lambda: ("auto", "damped") + integrators.names(minimiser=True))


class Integrator(StrictModel):
    method: Dynamics = "rk2"
    steps_per_period: Num = Field(50.0, gt=0)
    skin: Num = Field(0.3, gt=0, le=100.0, description="neighbour-list buffer, in D0")


class TableRadii(StrictModel):
    """Size classes: ``radii`` and their ``fractions`` (any positive scale), by number or by
    volume (area in 2D); the sequence holds ``count`` particles or a ``packing_fraction`` of
    the region's measure (grfsim.fill.distribution)."""
    distribution: Literal["table"]
    radii: list[Annotated[float, BeforeValidator(strict_number), Field(gt=0)]] = Field(min_length=1, max_length=256)
    fractions: list[Annotated[float, BeforeValidator(strict_number), Field(ge=0)]] = Field(min_length=1, max_length=256)
    by: Literal["number", "volume"] = "number"
    count: Int | None = Field(None, ge=1, le=INT64)
    packing_fraction: Num | None = Field(None, gt=0, le=1)

    @model_validator(mode="after")
    def _classes(self):
        if len(self.fractions) != len(self.radii):
            raise ValueError(f"fractions must have one share per radius ({len(self.radii)}), got {len(self.fractions)}")
        if len(set(self.radii)) != len(self.radii):
            raise ValueError("radii must be distinct")
        if not sum(self.fractions) > 0:
            raise ValueError("fractions must not all be 0")
        return _one_length(self)


class LogNormalRadii(StrictModel):
    """ln r normal: ``median`` of the number (or volume) law and ``sigma``, optionally
    truncated to [min_radius, max_radius] (grfsim.fill.distribution)."""
    distribution: Literal["lognormal"]
    median: Num = Field(gt=0)
    sigma: Num = Field(gt=0, le=2)
    min_radius: Num | None = Field(None, gt=0)
    max_radius: Num | None = Field(None, gt=0)
    by: Literal["number", "volume"] = "number"
    count: Int | None = Field(None, ge=1, le=INT64)
    packing_fraction: Num | None = Field(None, gt=0, le=1)

    @model_validator(mode="after")
    def _bounds(self):
        if self.min_radius is not None and self.max_radius is not None and not self.max_radius > self.min_radius:
            raise ValueError(f"max_radius must exceed min_radius ({self.min_radius}), got {self.max_radius}")
        return _one_length(self)


def _measure(region) -> float:
    """A region spec's area (volume): the fill's ``regions.make_region`` figure."""
    from .regions import make_region

    return make_region(region.model_dump()).measure


def _one_length(m):
    if (m.count is None) == (m.packing_fraction is None):
        raise ValueError("give exactly one of 'count' and 'packing_fraction'")
    return m


RadiiSpec = Annotated[Union[TableRadii, LogNormalRadii], Field(discriminator="distribution")]


class GRFFill(StrictModel):
    method: Literal["grf"]
    region: RegionSpec
    r1: Num = Field(1.0, gt=0)
    alpha: Num = Field(0.999925, gt=0, le=1)
    o_max: Num = Field(0.285, ge=0, lt=1)
    max_rejections: Int = Field(100_000, ge=0, le=INT64)
    rejection_count: Literal["total", "consecutive"] = "total"
    sampling: Literal["bbox", "region"] = "bbox"
    radii: RadiiSpec | None = Field(None, description="a target size distribution, placed largest first in place "
                                                      "of r1 alpha^(i-1) (r1 and alpha are then not given)")

    @model_validator(mode="after")
    def _radii_or_series(self):
        if self.radii is not None:
            given = sorted({"r1", "alpha"} & self.model_fields_set)
            if given:
                raise ValueError(f"{given[0]} is not used with fill.radii (the distribution sets the radii)")
            # r1 reads as the sequence's largest radius (the fill's grid, a mass-proportional
            # stiffness's reference); alpha has no meaning here and is not written out
            self.__dict__["r1"] = float(self.distribution().sequence(_measure(self.region), region_dim(self.region))
                                        .first(1)[0])
        return self

    @model_serializer(mode="wrap")
    def _without_series(self, handler):
        d = handler(self)
        if self.radii is not None:
            d.pop("r1", None)
            d.pop("alpha", None)
        return d

    def distribution(self):
        """The ``grfsim.fill.distribution.SizeDistribution`` of ``radii`` (None without)."""
        if self.radii is None:
            return None
        from .fill.distribution import SizeDistribution

        d = self.radii.model_dump()
        kind = d.pop("distribution")
        if kind == "table":
            d["radii"], d["fractions"] = tuple(d["radii"]), tuple(d["fractions"])
        return SizeDistribution(kind=kind, **d)


class ClosePackFill(StrictModel):
    method: Literal["close_pack"]
    region: RegionSpec
    radius: Num | None = Field(None, gt=0)
    count: Int | None = Field(None, ge=1, le=INT64)

    @model_validator(mode="after")
    def _one(self):
        if (self.radius is None) == (self.count is None):
            raise ValueError("give exactly one of 'radius' and 'count'")
        return self


class BodyFill(StrictModel):
    method: Literal["body"]
    path: Text | None = None
    from_job: Annotated[str, BeforeValidator(strict_text), Field(pattern=r"^[0-9a-f]{32}$")] | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.path is None) == (self.from_job is None):
            raise ValueError("give exactly one of 'path' (CLI) and 'from_job' (API)")
        return self


FillSpec = Annotated[Union[GRFFill, ClosePackFill, BodyFill], Field(discriminator="method")]


class Cure(StrictModel):
    method: CureMethod = Field(
        "auto", description="damped: dynamics with the material's damping (and the background drag) to rest; "
                            "fire: the FIRE minimiser on the undamped forces, to force balance; auto: damped "
                            "below 100,000 particles (the thesis's cure), fire from there (a damped cure's "
                            "slowest modes take steps that grow with the body's size)")
    max_steps: Int = Field(200_000, ge=0, le=INT64)
    ke_tolerance: Num = Field(1e-8, gt=0, description="kinetic energy per particle, in m0 (D0 omega0)^2")
    speed_tolerance: Num = Field(1e-5, gt=0, description="largest speed, in D0 omega0")
    accelerator: Literal["none", "background"] = "background"
    background_damping: Annotated[Union[float, Literal["auto"]], BeforeValidator(word_or_number("auto"))] = Field(
        "auto", description="damping ratio of the absolute-velocity drag, in omega0; 'auto': critical for the "
                          "body's slowest elastic mode (stages.slowest_mode_damping)")
    check_every: Int = Field(200, ge=1, le=(1 << 31) - 1)

    @field_validator("background_damping")
    @classmethod
    def _damping_ratio(cls, v):
        if v != "auto" and not (0.0 <= v <= 100.0):
            raise PydanticCustomError("damping", "{v}: must be between 0 and 100, or 'auto'", {"v": v})
        return v
    force_tolerance: Num = Field(1e-5, gt=0, le=1.0, description="the elastic residual: the largest force on a "
                                                                "particle at zero velocity, in k_c D0 (k_c the "
                                                                "body's largest); cured only below it")
    precision: Literal["auto", "float32", "float64"] = Field(
        "auto", description="the cure's arithmetic; auto: the scene's, made float64 where float32 positions cannot "
                            "hold the body at force_tolerance (a body whose farthest coordinate is some 250 D0 "
                            "from the origin: stages.cure_precision)")
    fire_rules: Literal["fire", "fire2"] = Field(
        "fire", description="fire: Bitzek et al. 2006's rules; fire2: FIRE 2.0's (Guenole et al. 2020: a longer "
                            "delay, a least step, half a step back on a step uphill)")
    skin: Annotated[Union[float, Literal["auto"]], BeforeValidator(word_or_number("auto"))] = Field(
        "auto", description="the cure's neighbour-list buffer, in D0; auto: integrator.skin for the damped cure, "
                            "at least 0.6 for FIRE (a minimiser's fill expands fast: fewer list builds pay for "
                            "the longer lists; stages.cure_skin)")

    @field_validator("skin")
    @classmethod
    def _skin(cls, v):
        if v != "auto" and not (0.0 < v <= 100.0):
            raise PydanticCustomError("skin", "{v}: must be above 0 and at most 100 (D0), or 'auto'", {"v": v})
        return v


class Cut(StrictModel):
    angles: list[Num] = Field(default_factory=lambda: [0.0, 30.0, 60.0, 90.0], min_length=1, max_length=MAX_ANGLES)
    width: Num = Field(gt=0)
    height: Num = Field(gt=0)
    depth: Num | None = Field(None, gt=0, description="3D only: the box's third side")


class Test(StrictModel):
    __test__ = False  # not a pytest test class
    strain: Num = Field(0.04, gt=0, lt=0.5)
    samples: Int = Field(1375, ge=2, le=10_000_000)
    protocol: Literal["quasi_static", "thesis"] = "quasi_static"
    wall_speed: Num | None = Field(None, gt=0, description="each wall's speed in D0 omega0; default by protocol")
    settle: Bool | None = Field(None, description="let the cut specimens come to rest (a cure with the default "
                                                   "tolerances) before the walls close; default: yes for "
                                                   "quasi_static, no for thesis (its code tests straight after "
                                                   "the cut)")
    platen: Literal["walls", "glued"] = Field("walls", description="walls: frictionless rigid walls (the "
                                             "thesis's test); glued: the platen layers the linear stage glues "
                                             "(the surfaces within one largest diameter of each end) move with "
                                             "their platen, the stress their reaction")

    @property
    def settles(self) -> bool:
        return self.protocol == "quasi_static" if self.settle is None else self.settle


class Linear(StrictModel):
    """The linear response (SPEC section 8): each specimen's stiffness (the specimens settled
    first, as the quasi-static test settles them) and the body's elastic tensor."""
    platen: Literal["glued", "wall_springs"] = "glued"
    specimens: Bool = Field(True, description="each cut specimen's stiffness (needs a cut stage)")
    tensor: Bool = Field(True, description="the body's elastic tensor (the body must be at force balance)")
    balance_tolerance: Num = Field(1e-4, gt=0, le=1, description="the largest residual force on a free particle, "
                                                                "in k_c D0")


MAX_FRAME_STEP = (1 << 31) - 1


class Output(StrictModel):
    """A long run's files (docs/trajectories.md): trajectory frames every ``every`` steps
    and/or ``every_seconds`` of wall time, taken at the stages' samples; a checkpoint every
    ``checkpoint_every`` steps and/or ``checkpoint_every_seconds`` (and at each stage's end)."""

    every: Int | None = Field(None, ge=1, le=MAX_FRAME_STEP, description="steps between trajectory frames")
    every_seconds: Num | None = Field(None, gt=0, description="wall-clock seconds between trajectory frames")
    checkpoint_every: Int | None = Field(None, ge=1, le=MAX_FRAME_STEP, description="steps between checkpoints")
    checkpoint_every_seconds: Num | None = Field(None, gt=0, description="wall-clock seconds between checkpoints")


class Scene(StrictModel):
    dimension: Annotated[Literal[2, 3], BeforeValidator(strict_integer)] = 2
    seed: Int = Field(0, ge=0, lt=1 << 64)
    device: Device = "auto"
    precision: Literal["float32", "float64"] = "float32"
    material: Material = Field(default_factory=Material)
    integrator: Integrator = Field(default_factory=Integrator)
    fill: FillSpec
    cure: Cure | None = None
    cut: Cut | None = None
    test: Test | None = None
    linear: Linear | None = None
    output: Output | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.fill.method != "body" and region_dim(self.fill.region) != self.dimension:
            raise ValueError(f"fill.region.shape: {self.fill.region.shape!r} is {region_dim(self.fill.region)}D "
                             f"but dimension is {self.dimension}")
        if self.fill.method != "body" and self.fill.region.shape == "periodic_box":
            _periodic_range(self)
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
        if not isinstance(data, dict):
            raise InputError("scene", "the document must be a table/object")
        check_depth(data)
        try:
            return cls.model_validate(data)
        except ValidationError as e:
            raise scene_error(e) from None

    @classmethod
    def from_text(cls, text: str | bytes, kind: str = "json") -> "Scene":
        """A scene from the text of a JSON or TOML document (``kind``), with ``parse``'s limits."""
        return cls.from_dict(parse(text, kind))

    @classmethod
    def from_file(cls, path: str | Path) -> "Scene":
        path = Path(path)
        try:
            with open(path, "rb") as f:
                text = f.read(MAX_DOCUMENT_BYTES + 1)
        except OSError as e:
            raise InputError(str(path), f"cannot read it: {e.strerror}") from None
        try:
            return cls.from_text(text, "toml" if path.suffix.lower() == ".toml" else "json")
        except InputError as e:
            if e.field == "body":  # the document's text, not a field of it: name the file
                raise InputError(str(path), e.message) from None
            raise

    def to_dict(self) -> dict:
        return self.model_dump(mode="json", exclude_none=True)


def _periodic_range(scene: "Scene") -> None:
    """A periodic cell must exceed twice every interaction range (SPEC section 10): refuse one
    not above twice the band's last edge, 2 attraction_ratio r_max (the tail and the skin
    come on top: the engine checks the whole range when it runs)."""
    f = scene.fill
    L = min(b - a for a, b in zip(f.region.min, f.region.max))
    if f.method == "grf":
        r_max = f.r1  # with fill.radii, the sequence's largest
    elif f.radius is not None:
        r_max = f.radius
    else:
        return  # by count: the radius is the pack's to find; the engine checks it
    edge = 2.0 * scene.material.attraction_ratio * r_max
    if not edge < 0.5 * L:
        raise ValueError(f"fill.region: the periodic cell is too small: its shortest edge {L:.6g} must exceed twice "
                         f"the attraction range 2 attraction_ratio r_max = {edge:.6g} (plus the band's tail and the "
                         f"skin)")


Scene.__doc__ = SCENE_DOC  # help(grfsim.Scene): the document's sections and fields
