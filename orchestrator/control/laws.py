"""The chapter-4 quarter-car laws by name, and the roads each is designed on.

Plain data with no numerical import, so that the command line can offer the
names (``design --law``, ``--road``) without loading numpy or scipy.
"""

__all__ = ["DESIGN_ROADS"]

#: The road model each law can be designed on; the first is the default.
#: Thompson's law (and the sub-optimal one built from its gains) is the Riccati
#: law for integrated white noise; the five-gain law needs the absolute road
#: height, which is bounded only for filtered white noise.
DESIGN_ROADS = {
    "limited": ("filtered", "integrated"),
    "thompson": ("integrated",),
    "suboptimal": ("integrated",),
    "full": ("filtered",),
}
