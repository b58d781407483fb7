"""The fill: graduated random fill (GRF, ``grf``) and the close-pack comparison body
(``close_pack``), each a ``Fill`` (positions, radii, ``FillStats``), and the body a fill
derives (``make_body``, SPEC section 4).

Rejection counting: ``total`` (the thesis's: k never resets) or ``consecutive`` (reset at
every acceptance).  Sampling: ``bbox`` (the thesis's: trials uniform in the region's
bounding box, a centre outside the region is a rejection) or ``region`` (draws outside the
region are skipped and not counted: uniform inside the region, for thin or hollow shapes).
"""
from .close_pack import close_pack
from .grf import TAIL_CANDIDATES, grf
from .properties import make_body
from .stats import Fill, FillStats, fill_stats
from .stream import radii_table, splitmix64, stream_key, trial_points, trial_points_device

__all__ = ["Fill", "FillStats", "TAIL_CANDIDATES", "close_pack", "fill_stats", "grf", "make_body", "radii_table",
           "splitmix64", "stream_key", "trial_points", "trial_points_device"]
