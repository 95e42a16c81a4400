"""The numbers Causa & Fasano (Sensors 2018, Section 7) report, typed in from the paper's text.

Used by ``bench/paper.py`` to print the paper's figures beside ours. Nothing here is
computed; each constant cites the table or sentence it comes from. The paper's
times were measured in MATLAB on a 2.2 GHz Windows PC (Table 2, footnote 1).
"""

from __future__ import annotations

__all__ = [
    "DELTA_RHO_BOUND",
    "MILP_MAX_TARGETS",
    "MISSION_TIME_FLAT_FROM",
    "SATURATION_M",
    "TABLE1",
    "TABLE2",
    "TABLE3",
    "TABLE4",
    "TABLE4_M",
]

# Table 1: zone -> (father ids, son id, arrival time s, exit time s), m = 3, n = 16.
# Zones b and c hold no target and have no entry.
TABLE1: dict[str, tuple[tuple[int, ...], int, float, float]] = {
    "a": ((1,), 3, 24.06, 36.35),
    "e": ((2, 3), 1, 65.80, 78.15),
    "f": ((3,), 1, 90.45, 98.96),
    "d": ((3,), 2, 125.39, 151.91),
}

# Table 2: m -> (edge cost, target assignment, UAV timing, polynomial trajectory,
# total time, mission time), seconds; n = 16 (start + 14 targets + end).
TABLE2: dict[int, tuple[float, float, float, float, float, float]] = {
    3: (0.23, 0.78, 0.01, 0.07, 1.09, 496.46),
    4: (0.22, 0.65, 0.01, 0.06, 0.94, 394.27),
    5: (0.23, 0.68, 0.01, 0.08, 1.00, 333.39),
    6: (0.23, 0.72, 0.01, 0.05, 1.01, 321.64),
    7: (0.22, 0.75, 0.01, 0.06, 1.04, 265.74),
    8: (0.23, 0.75, 0.01, 0.06, 1.05, 265.74),
    9: (0.23, 0.75, 0.01, 0.06, 1.05, 265.74),
    10: (0.23, 0.79, 0.01, 0.08, 1.11, 265.74),
    11: (0.22, 0.78, 0.01, 0.08, 1.09, 265.74),
    12: (0.22, 0.80, 0.01, 0.08, 1.11, 265.74),
    13: (0.24, 0.88, 0.01, 0.08, 1.21, 265.74),
    14: (0.23, 0.83, 0.01, 0.08, 1.15, 265.74),
    15: (0.23, 0.83, 0.01, 0.08, 1.15, 265.74),
    16: (0.23, 0.83, 0.01, 0.08, 1.15, 265.74),
    17: (0.23, 0.81, 0.01, 0.08, 1.13, 265.74),
    18: (0.22, 0.83, 0.01, 0.09, 1.15, 265.74),
    19: (0.22, 0.87, 0.01, 0.09, 1.19, 265.74),
    20: (0.22, 0.85, 0.01, 0.08, 1.17, 265.74),
}

# Section 7.2.3, after Table 4: "mission time reduction with UAVs number remains
# constant after m = 7".
MISSION_TIME_FLAT_FROM = 7

# Table 3: waypoint sequence of each UAV for m = 8, 9, 10, 11 and 11-20 (1 = start,
# 16 = end, 2-15 targets, 17-21 father points). Key: column label -> sequences of
# UAVs 1, 2, ...; UAVs 12-20 of the last column fly 1-16 (no waypoint).
TABLE3: dict[str, tuple[str, ...]] = {
    "8": ("1-3-19-9-4-16", "1-13-5-8-10-16", "1-17-16", "1-6-18-16", "1-7-15-16",
          "1-12-20-16", "1-3-21-16", "1-11-2-14-16"),
    "9": ("1-3-19-9-4-16", "1-13-5-8-10-16", "1-17-16", "1-6-18-16", "1-7-16",
          "1-12-2-20-16", "1-3-21-16", "1-11-14-16", "1-15-16"),
    "10": ("1-3-19-9-4-16", "1-13-5-8-10-16", "1-17-16", "1-6-18-16", "1-7-16",
           "1-12-2-20-16", "1-3-21-16", "1-11-16", "1-15-16", "1-14-16"),
    "11": ("1-19-9-4-16", "1-13-5-8-10-16", "1-17-16", "1-6-18-16", "1-7-16",
           "1-12-20-16", "1-3-21-16", "1-11-16", "1-15-16", "1-14-16", "1-2-16"),
    "11-20": ("1-19-9-4-16", "1-13-5-8-10-16", "1-17-16", "1-6-18-16", "1-7-16",
              "1-12-20-16", "1-3-21-16", "1-11-16", "1-15-16", "1-14-16", "1-2-16"),
}  # fmt: skip

# Section 7.2.3: "the UAVs saturation point is obtained at m = 11".
SATURATION_M = 11

# Table 4: computation time (s) by number of targets n (rows) and UAVs m (columns).
TABLE4_M = (3, 9, 15, 20)
TABLE4: dict[int, tuple[float, float, float, float]] = {
    30: (7.41, 7.35, 7.18, 7.14),
    35: (12.53, 12.39, 11.74, 11.55),
    40: (19.04, 20.35, 20.0, 19.83),
    50: (58.75, 60.84, 55.35, 60.03),
    60: (109.54, 108.90, 108.84, 108.95),
    70: (223.12, 225.89, 224.79, 226.57),
    80: (339.47, 336.90, 337.45, 338.40),
    90: (594.79, 595.54, 593.70, 596.80),
}

# Section 7.1, on Figure 11: "the algorithm ... is able to guarantee a maximum path
# length that is at maximum 8% higher than the optimal".
DELTA_RHO_BOUND = 0.08

# Section 7.1, on Figure 10: with both MILP formulations "no solution is actually
# available when more than nine targets are considered".
MILP_MAX_TARGETS = 9
