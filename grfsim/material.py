"""Material defaults, in one place: the scene document's (SPEC section 7) and the thesis's.

The thesis text takes k_c = 3 k_t = 20 pi r1^2 (r1 = 1: 62.83..., 20.94...); the scene
document's defaults are those values to four digits, as SPEC section 7 prints them.
``grfsim paper`` uses the thesis's exact values.  Damping ``critical_middle`` is critical
for the middle particle (index n/2 in fill order): c = 2 sqrt(k m)."""
import math

DENSITY = 1.0
K_C = 62.83  # compressive stiffness (force / length)
K_T = 20.94  # tensile stiffness
DAMPING = "critical_middle"  # c_c and c_t
BETA = 50.0  # band sharpness, per D0
ATTRACTION_RATIO = 1.5  # R = 1.5 r (the thesis code's 1.5 "diameters")
STIFFNESS_LAW = "constant"
LAW = "banded"  # the contact law (grfsim.laws)
POISSON_RATIO = 0.3  # nu (the Hertz law)
RESTITUTION = 1.0  # e (the Hertz law's dashpot; 1: none)
HERTZ_OVERLAP = 0.05  # the largest overlap expected, in D0: the Hertz law's step is set at it

THESIS_K_C = 20.0 * math.pi  # the thesis text, r1 = 1
THESIS_K_T = THESIS_K_C / 3.0
