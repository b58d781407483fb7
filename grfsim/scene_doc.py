"""The scene document described for ``help(grfsim.Scene)`` (the schema is ``grfsim.scene``'s)."""

SCENE_DOC = """A job's scene document (SPEC section 7): the same fields in TOML, JSON and Python.

    scene = grfsim.Scene.from_file("examples/tiny.toml")   # or .from_dict({...}), .from_text(text, "json")
    result = grfsim.run(scene, device="cpu")

Unknown fields are errors; every problem of a document is reported at once, each with its
field (``fill.region.center[2]: required``).  Lengths are in r1 units (the first GRF radius),
times and rates in the engine's units (D0, m0, omega0: ``grfsim.units``).

Top level
    dimension   2 or 3 (default 2)
    seed        the fill's random stream, 0 <= seed < 2**64 (default 0)
    device      "auto", "cpu", "cuda" or "cuda:N" (default "auto")
    precision   "float32" or "float64": the engine's floats (default "float32")

[material]  the contact law: law ("banded" | "hertz", docs/contact_laws.md)
    banded (SPEC section 1): density (1.0), k_c (62.83), k_t (20.94): compression and
    tension stiffness, c_c, c_t: damping, a number or "critical_middle" (default), beta
    (50.0): band slope, attraction_ratio (1.5), stiffness_law ("constant")
    hertz (SPEC section 11): youngs_modulus (required), poisson_ratio (0.3), restitution
    (1.0: undamped), overlap (0.05 D0: the largest overlap expected, sets the step)

[integrator]
    method ("rk2"), steps_per_period (50.0), skin (0.3 D0): the neighbour lists' buffer

[fill]  required; method picks the kind
    method = "grf": graduated random fill (SPEC section 4)
        region (below), r1 (1.0), alpha (0.999925): r_i = r1 alpha^(i-1), o_max (0.285): the
        overlap allowed, max_rejections (100000), rejection_count ("total" or "consecutive"),
        sampling ("bbox" or "region"), radii: a size distribution instead of r1 and alpha:
        {distribution = "table", radii, fractions, by = "number"|"volume", count | packing_fraction}
        or {distribution = "lognormal", median, sigma, min_radius, max_radius, by, count | packing_fraction}
    method = "close_pack": a hexagonal (fcc in 3D) pack: region, and radius or count
    method = "body": start from an earlier result: path (command line, an HDF5 file) or
        from_job (the job service: a job id)
    region: {shape = "disk", center, radius} | {shape = "rectangle", min, max} |
        {shape = "polygon", vertices} (2D); {shape = "sphere", center, radius} |
        {shape = "box", min, max} | {shape = "cylinder", center, radius, height, z_min} (3D);
        {shape = "periodic_box", min, max} (2D or 3D, every axis periodic)

[cure]  bring the body to rest, at force balance, with no external force
    method ("auto": damped below 100,000 particles, fire from there; "damped" or "fire"),
    max_steps (200000), ke_tolerance (1e-8 m0 (D0 omega0)^2), speed_tolerance (1e-5 D0 omega0),
    force_tolerance (1e-5 k_c D0: the elastic residual, the largest force at zero velocity),
    accelerator ("background" or "none"), background_damping ("auto" or a ratio 0-100),
    check_every (200), fire_rules ("fire" or "fire2": FIRE 2.0's), precision ("auto": the
    scene's, float64 where float32 positions cannot hold the balance; "float32" or "float64")

[cut]  specimens rotated out of the body
    angles (degrees, default [0, 30, 60, 90]), width, height (required), depth (3D)

[test]  compression of the specimens between walls (needs [cut])
    strain (0.04), samples (1375), protocol ("quasi_static" or "thesis"), wall_speed
    (D0 omega0; default by protocol), settle (default: yes for quasi_static)

[linear]  the linear response (SPEC section 8)
    platen ("glued" or "wall_springs"), specimens (true: needs [cut]), tensor (true),
    balance_tolerance (1e-4 k_c D0)

[output]  a long run's files in its run folder (docs/trajectories.md; ``grfsim run --run-dir``)
    every (steps between trajectory frames), every_seconds, checkpoint_every (steps),
    checkpoint_every_seconds

The stages run are those present, in order: fill -> cure -> cut -> [linear] -> test
(``Scene.stages``).  Whether the work is affordable is ``grfsim.estimate``'s to say; a result
that is not what the stages promise carries ``warnings`` (``grfsim.quality``).
"""
