"""The one place pymavlink is imported: MAVLink 2, the common dialect.

pymavlink picks the wire protocol from the ``MAVLINK20`` environment variable when it is first
imported, and mission_type, signing and other extension fields need MAVLink 2. Everything in
mission_export imports ``mavutil`` and ``mavlink`` from here.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

mavutil.set_dialect("common")

__all__ = ["mavlink", "mavutil"]
