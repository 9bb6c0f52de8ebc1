"""The local frame: azimuthal equidistant projection (WGS84) centred on the origin.

x is east, y is north, in metres. pyproj's "aeqd" is exactly invertible, so a
point goes to geodetic and back without drift (tests pin < 1 mm at 800 km).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from pyproj import CRS, Transformer


class LocalFrame:
    """Conversion between local (x east, y north, m) and WGS84 (lat, lon, deg)."""

    def __init__(self, lat: float, lon: float) -> None:
        self.lat = float(lat)
        self.lon = float(lon)

    @cached_property
    def crs(self) -> CRS:
        return CRS.from_proj4(
            f"+proj=aeqd +lat_0={self.lat!r} +lon_0={self.lon!r} +datum=WGS84 +units=m +no_defs"
        )

    @cached_property
    def _forward(self) -> Transformer:
        return Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)

    @cached_property
    def _inverse(self) -> Transformer:
        return Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)

    def to_local(self, lat, lon):
        """(lat, lon) degrees -> (x, y) metres; scalars or arrays."""
        x, y = self._forward.transform(lon, lat)
        return _like(x, lat), _like(y, lat)

    def to_geodetic(self, x, y):
        """(x, y) metres -> (lat, lon) degrees; scalars or arrays."""
        lon, lat = self._inverse.transform(x, y)
        return _like(lat, x), _like(lon, x)


def _like(value, template):
    if np.isscalar(template):
        return float(value)
    return np.asarray(value, dtype=float)
