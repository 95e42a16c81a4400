"""Write ``features.geojson`` of the paper-synthetic scenario from its metric layout.

A synthetic 300 m x 280 m district of tower blocks at 40.857 N, 14.283 E, set up
like Section 7.2 of Causa & Fasano (Sensors 2018): challenging zones a-f in the
canyons between towers, b and c without targets, e needing two fathers, 14
targets plus the depot (n = 16 when start and end are counted), 5 targets in
zones. Coordinates are metres east/north of the district centre.

    python scenarios/paper-synthetic/make_features.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcsplan.geodesy import LocalFrame

CENTRE = LocalFrame(40.857, 14.283, 15.0)

# (id, x_min, y_min, x_max, y_max, height m)
BUILDINGS = [
    ("B1", -150.0, 70.0, -95.0, 140.0, 60.0),
    ("B2", -80.0, 75.0, -35.0, 140.0, 90.0),
    ("B3", -20.0, 70.0, 30.0, 140.0, 45.0),
    ("B4", 45.0, 80.0, 95.0, 140.0, 70.0),
    ("B5", 110.0, 65.0, 150.0, 140.0, 35.0),
    ("B6", -150.0, -20.0, -100.0, 50.0, 40.0),
    ("B7", -85.0, -10.0, -40.0, 50.0, 75.0),
    ("B8", -25.0, -25.0, 20.0, 45.0, 100.0),
    ("B9", 35.0, -15.0, 85.0, 50.0, 55.0),
    ("B10", 100.0, -20.0, 150.0, 45.0, 65.0),
    ("B11", -150.0, -140.0, -90.0, -60.0, 50.0),
    ("B12", -75.0, -120.0, -30.0, -45.0, 30.0),
    ("B13", 15.0, -140.0, 60.0, -50.0, 80.0),
    ("B14", 75.0, -125.0, 120.0, -55.0, 45.0),
]

# (id, x_min, y_min, x_max, y_max, ceiling m, fathers)
ZONES = [
    ("a", -94.5, 76.0, -80.5, 139.0, 30.0, 1),
    ("b", -39.5, -9.0, -25.5, 44.0, 35.0, 1),
    ("c", 85.5, -14.0, 99.5, 44.0, 30.0, 1),
    ("d", 60.5, -124.0, 74.5, -56.0, 25.0, 1),
    ("e", 30.5, 81.0, 44.5, 139.0, 25.0, 2),
    ("f", 20.5, -14.0, 34.5, 44.0, 30.0, 1),
]

DEPOT = (-8.0, -100.0)

# (id, x, y, alt m); service 1 s inside zones, 0 s outside. Numbered as the paper
# numbers waypoints: 1 is the start, 16 the end, 4, 6, 7, 8 and 10 lie in zones.
TARGETS = [
    ("t02", -120.0, -55.0, 15.0),
    ("t03", -52.0, -80.0, 34.0),
    ("t04", -86.0, 100.0, 12.0),
    ("t05", -122.0, 15.0, 44.0),
    ("t06", 37.5, 100.0, 12.0),
    ("t07", 67.0, -75.0, 12.0),
    ("t08", 68.0, -110.0, 15.0),
    ("t09", 122.0, 12.0, 69.0),
    ("t10", 27.5, 10.0, 15.0),
    ("t11", 128.0, 60.0, 20.0),
    ("t12", 70.0, 105.0, 74.0),
    ("t13", -156.0, 100.0, 20.0),
    ("t14", 97.0, -90.0, 49.0),
    ("t15", 60.0, -20.0, 20.0),
]
IN_ZONES = {"t04", "t06", "t07", "t08", "t10"}


def _lonlat(points: list[tuple[float, float]]) -> list[list[float]]:
    xy = np.asarray(points, dtype=float)
    lat, lon, _ = CENTRE.to_geodetic(np.column_stack([xy, np.full(len(xy), CENTRE.alt)]))
    return [[round(float(a), 7), round(float(b), 7)] for a, b in zip(lon, lat, strict=True)]


def _rect(x0: float, y0: float, x1: float, y1: float) -> dict:
    ring = _lonlat([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)])
    return {"type": "Polygon", "coordinates": [ring]}


def features() -> dict:
    """The FeatureCollection."""
    out: list[dict] = [
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": _lonlat([DEPOT])[0]},
            "properties": {"kind": "depot", "alt": 0.0, "description": "start and end point"},
        }
    ]
    for tid, x, y, alt in TARGETS:
        service = 1.0 if tid in IN_ZONES else 0.0
        out.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": _lonlat([(x, y)])[0]},
                "properties": {"kind": "target", "id": tid, "alt": alt, "service_time": service},
            }
        )
    for zid, x0, y0, x1, y1, ceiling, fathers in ZONES:
        out.append(
            {
                "type": "Feature",
                "geometry": _rect(x0, y0, x1, y1),
                "properties": {
                    "kind": "challenging",
                    "id": zid,
                    "ceiling": ceiling,
                    "fathers": fathers,
                },
            }
        )
    for bid, x0, y0, x1, y1, height in BUILDINGS:
        out.append(
            {
                "type": "Feature",
                "geometry": _rect(x0, y0, x1, y1),
                "properties": {"kind": "building", "id": bid, "height": height},
            }
        )
    return {"type": "FeatureCollection", "features": out}  # fmt: skip


def main() -> None:
    """Write features.geojson next to this script."""
    path = Path(__file__).with_name("features.geojson")
    path.write_text(json.dumps(features(), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
