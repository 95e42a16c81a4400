"""Write ``features.geojson`` of the helsinki-centre scenario from metric coordinates.

The depot, targets and challenging zones were placed on the building clip in
metres east/north of a reference point (60.1707 N, 24.9398 E, the clip's centre);
this script converts them to GeoJSON lon/lat. Run it after changing a number
here, or edit ``features.geojson`` directly (for example in QGIS) and forget
this script.

    python scenarios/helsinki-centre/make_features.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcsplan.geodesy import LocalFrame

REFERENCE = LocalFrame(60.1707, 24.9398, 10.0)

DEPOT = ("depot", (0.0, 40.0), 0.0, "Elielinaukio, the open square west of the railway station")

# (id, (east, north) m, alt m above ground, service s, what is inspected)
TARGETS = [
    ("t01", (147.0, 45.0), 53.5, 5.0, "railway station clock tower, top"),
    ("t02", (22.0, 140.0), 8.0, 5.0, "railway station west wing facade (zone d)"),
    ("t03", (95.0, -4.0), 12.0, 5.0, "railway station south facade"),
    ("t04", (215.0, 120.0), 10.0, 5.0, "railway station east wing facade"),
    ("t05", (-100.0, 200.0), 31.0, 5.0, "Sanomatalo roof"),
    ("t06", (-100.0, 155.0), 8.0, 5.0, "Sanomatalo south facade (zone a)"),
    ("t07", (-85.0, 52.0), 37.0, 5.0, "Postitalo south wing roof"),
    ("t08", (-165.0, 120.0), 24.0, 5.0, "Kiasma roof"),
    ("t09", (-5.0, 64.0), 5.0, 5.0, "Vltava south facade"),
    ("t10", (40.0, -50.0), 12.0, 5.0, "Kaivotalo north facade on Kaivokatu"),
    ("t11", (-27.0, -126.0), 10.0, 5.0, "Uusi ylioppilastalo west facade on Mannerheimintie"),
    ("t12", (-100.0, -160.0), 25.0, 5.0, "Forum roof"),
    ("t13", (165.0, -140.0), 10.0, 5.0, "Citycenter east facade on Keskuskatu (zone c)"),
    ("t14", (174.0, -175.0), 12.0, 5.0, "World Trade Center west facade on Keskuskatu (zone c)"),
    ("t15", (210.0, -135.0), 28.0, 5.0, "WTC Plaza roof"),
    ("t16", (230.0, -80.0), 24.0, 5.0, "Ateneum roof"),
]

# (id, ring (east, north) m, ceiling m, fathers, description)
ZONES = [
    ("a", [(-120.0, 144.0), (-106.0, 145.7), (-92.0, 147.5), (-81.0, 149.1), (-81.0, 163.0),
           (-120.0, 158.0)], 15.0, 1, "canyon between Sanomatalo and Postitalo"),
    ("b", [(-110.0, 11.8), (-90.6, 14.0), (-43.0, 20.3), (-49.0, 49.3), (-111.0, 41.0)], 12.0, 1,
     "street between Postitalo and the block south of it"),
    ("c", [(159.5, -120.0), (177.5, -120.0), (179.0, -149.0), (181.5, -195.0), (161.8, -195.0),
           (159.5, -150.0)], 16.0, 2, "Keskuskatu between Citycenter and World Trade Center"),
    ("d", [(-5.5, 93.0), (31.5, 93.0), (28.0, 119.0), (27.5, 160.0), (-10.0, 160.0)], 12.0, 1,
     "bus platforms between the railway station west wing and the platform canopy"),
    ("e", [(-148.4, 97.0), (-131.6, 97.0), (-136.7, 138.0), (-153.0, 138.0)], 12.0, 1,
     "street between Kiasma and Postitalo"),
]  # fmt: skip


def _lonlat(points: list[tuple[float, float]]) -> list[list[float]]:
    xy = np.asarray(points, dtype=float)
    lat, lon, _ = REFERENCE.to_geodetic(np.column_stack([xy, np.full(len(xy), REFERENCE.alt)]))
    return [[round(float(a), 7), round(float(b), 7)] for a, b in zip(lon, lat, strict=True)]


def features() -> dict:
    """The FeatureCollection."""
    out = []
    _, xy, alt, what = DEPOT
    out.append(
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": _lonlat([xy])[0]},
            "properties": {"kind": "depot", "alt": alt, "description": what},
        }
    )
    for tid, xy, alt, service, what in TARGETS:
        out.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": _lonlat([xy])[0]},
                "properties": {
                    "kind": "target",
                    "id": tid,
                    "alt": alt,
                    "service_time": service,
                    "description": what,
                },
            }
        )
    for zid, ring, ceiling, fathers, what in ZONES:
        coords = _lonlat([*ring, ring[0]])
        out.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [coords]},
                "properties": {
                    "kind": "challenging",
                    "id": zid,
                    "ceiling": ceiling,
                    "fathers": fathers,
                    "description": what,
                },
            }
        )
    return {"type": "FeatureCollection", "features": out}  # fmt: skip


def main() -> None:
    """Write features.geojson next to this script."""
    path = Path(__file__).with_name("features.geojson")
    path.write_text(json.dumps(features(), indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
