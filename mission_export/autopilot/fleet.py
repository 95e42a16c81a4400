"""A fleet of simulated vehicles in one process, on one shared clock.

::

    with Fleet.launch(3, speedup=20) as fleet:         # sysids 1..3, OS-chosen ports
        urls = fleet.urls                               # ["udpout:127.0.0.1:PORT", ...]
        ...                                             # upload, arm, start, watch

All vehicles share one :class:`~mission_export.clock.ScaledClock`, so "now" is the same
instant for every vehicle and for a ground side that uses ``fleet.clock``; one runner thread
serves them all.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from gcsplan.errors import LinkError, ParameterError

from ..clock import Clock, ScaledClock
from .params import VehicleParams
from .runner import VehicleRunner
from .vehicle import Vehicle

__all__ = ["Fleet"]


class Fleet:
    """Vehicles on consecutive or OS-chosen UDP ports, run by one :class:`VehicleRunner`.

    Parameters
    ----------
    params : sequence of VehicleParams
        One per vehicle (distinct sysids).
    clock : Clock or None
        Shared clock; ``ScaledClock(1)`` if None.
    host : str
        Interface the vehicles listen on.
    base_port : int or None
        First port (vehicle ``i`` listens on ``base_port + i``); None lets the OS choose.
    max_rate : float
        Runner's idle wakeups per second.
    """

    def __init__(
        self,
        params: Sequence[VehicleParams],
        clock: Clock | None = None,
        host: str = "127.0.0.1",
        base_port: int | None = None,
        max_rate: float = 200.0,
    ) -> None:
        sysids = [p.sysid for p in params]
        if len(set(sysids)) != len(sysids):
            raise ParameterError(f"fleet: sysids must be distinct, got {sysids}")
        if base_port is not None and not 0 < base_port <= 65535 - len(params):
            raise ParameterError(
                f"fleet: base port {base_port} leaves no room for {len(params)} vehicles"
            )
        self.clock: Clock = clock or ScaledClock(1.0)
        self.vehicles: list[Vehicle] = []
        try:
            for i, p in enumerate(params):
                port = 0 if base_port is None else base_port + i
                self.vehicles.append(Vehicle(p, self.clock, f"udpin:{host}:{port}"))
        except LinkError:
            for v in self.vehicles:
                v.close()
            raise
        self.runner = VehicleRunner(self.vehicles, max_rate=max_rate)

    @classmethod
    def launch(
        cls,
        count: int,
        template: VehicleParams | None = None,
        speedup: float = 1.0,
        first_sysid: int = 1,
        base_port: int | None = None,
        homes: Sequence[tuple[float, float, float]] | None = None,
    ) -> Fleet:
        """``count`` vehicles like ``template`` with sysids from ``first_sysid``, started.

        ``homes`` gives each vehicle its own home (default: the template's for all); each
        vehicle's lossy link (if any) gets its own seed, ``template.seed + i``.
        """
        if count < 1 or first_sysid + count - 1 > 255:
            raise ParameterError(f"fleet: cannot number {count} vehicles from sysid {first_sysid}")
        if homes is not None and len(homes) != count:
            raise ParameterError(f"fleet: {len(homes)} homes for {count} vehicles")
        base = template or VehicleParams()
        params = [
            replace(
                base,
                sysid=first_sysid + i,
                seed=base.seed + i,
                home=tuple(homes[i]) if homes is not None else base.home,  # type: ignore[arg-type]
            )
            for i in range(count)
        ]
        return cls(params, ScaledClock(speedup), base_port=base_port).start()

    @property
    def ports(self) -> list[int]:
        """UDP port of each vehicle, in order."""
        return [v.port for v in self.vehicles]

    @property
    def urls(self) -> list[str]:
        """Ground-side connection URL of each vehicle (``udpout:HOST:PORT``)."""
        return [v.url for v in self.vehicles]

    def by_sysid(self, sysid: int) -> Vehicle:
        """The vehicle with this system id."""
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise ParameterError(f"fleet: no vehicle with sysid {sysid}")

    def start(self) -> Fleet:
        """Start the runner thread; returns self."""
        self.runner.start()
        return self

    def stop(self) -> None:
        """Stop the runner and close every socket."""
        self.runner.stop(close=True)

    def __enter__(self) -> Fleet:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
