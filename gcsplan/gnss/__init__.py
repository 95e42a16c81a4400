"""GNSS-challenging zones from the 3D city and the satellite sky at mission time.

Pipeline (paper, Section 2): :mod:`~gcsplan.gnss.constellation` (nominal GPS and
Galileo, or :mod:`~gcsplan.gnss.tle`) -> :mod:`~gcsplan.gnss.sky` (lines of sight
in the scenario's ENU frame) -> :mod:`~gcsplan.gnss.blocking` (exact ray/prism
shadows of the buildings) -> :mod:`~gcsplan.gnss.dop` (satellites in view, PDOP)
-> :mod:`~gcsplan.gnss.regions` (failing cells to zone prisms with fathers) ->
:mod:`~gcsplan.gnss.zones` (:func:`~gcsplan.gnss.zones.analyse`,
:func:`~gcsplan.gnss.zones.derive_zones`). :mod:`~gcsplan.gnss.geojson` writes the
zones into a scenario and :mod:`~gcsplan.gnss.plot` draws the map.

Nothing heavy is imported here, so ``gcsplan --help`` stays fast.
"""
