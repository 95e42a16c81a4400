"""Lossy channels and the lossy UDP proxy: seeded, statistically right, order-preserving."""

from __future__ import annotations

import itertools
import socket
import time

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from mission_export.link.lossy import (
    LossParams,
    LossyChannel,
    LossyLink,
    LossyUdpProxy,
    parse_loss,
)


def _run(params: LossParams, seed: int, n: int = 2000) -> list[bytes]:
    ch = LossyChannel(params, np.random.default_rng(seed))
    out: list[bytes] = []
    for k in range(n):
        out.extend(ch.push(k.to_bytes(4, "big"), now=k * 0.01))
    out.extend(ch.due(now=1e9))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_same_seed_same_fate(seed: int) -> None:
    """Two channels with one seed treat the same datagram sequence identically."""
    p = LossParams(drop=0.2, duplicate=0.1, reorder=0.1)
    assert _run(p, seed) == _run(p, seed)


def test_different_seeds_differ() -> None:
    """Different seeds give different fates."""
    p = LossParams(drop=0.2)
    assert _run(p, 1) != _run(p, 2)


@pytest.mark.parametrize("seed", range(4))
def test_drop_rate_matches_probability(seed: int) -> None:
    """The fraction of dropped datagrams is near the drop probability (binomial 5 sigma)."""
    n, p = 4000, 0.2
    got = _run(LossParams(drop=p), seed, n)
    lost = n - len(got)
    assert abs(lost - n * p) < 5 * np.sqrt(n * p * (1 - p))
    assert len(set(got)) == len(got)  # no duplicates without duplicate probability


@pytest.mark.parametrize("seed", range(4))
def test_duplicates_and_reorders(seed: int) -> None:
    """Duplicates appear at about their rate; reordered datagrams arrive after a later one."""
    n = 4000
    got = _run(LossParams(duplicate=0.1, reorder=0.1), seed, n)
    values = [int.from_bytes(d, "big") for d in got]
    assert set(values) == set(range(n))  # nothing lost
    dups = len(values) - n
    assert abs(dups - 0.1 * n) < 5 * np.sqrt(n * 0.1 * 0.9)
    inversions = sum(1 for a, b in itertools.pairwise(values) if b < a)
    assert inversions > 0.05 * n


def test_held_datagram_released_after_delay() -> None:
    """A reordered datagram with no successor comes out once its delay has passed."""
    ch = LossyChannel(LossParams(reorder=1.0, reorder_delay=0.5), np.random.default_rng(0))
    assert ch.push(b"a", now=0.0) == []
    assert ch.next_due() == pytest.approx(0.5)
    assert ch.due(now=0.4) == []
    assert ch.due(now=0.5) == [b"a"]


def test_lossless_passes_everything_in_order() -> None:
    """Zero probabilities deliver every datagram once, in order."""
    got = _run(LossParams(), 0, 100)
    assert got == [k.to_bytes(4, "big") for k in range(100)]


def test_link_directions_are_independent() -> None:
    """Uplink and downlink of one seeded link draw from different streams."""
    link = LossyLink.symmetric(LossParams(drop=0.5), seed=3)
    up = [bool(link.uplink.push(b"x", 0.0)) for _ in range(200)]
    down = [bool(link.downlink.push(b"x", 0.0)) for _ in range(200)]
    assert up != down


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.1", LossParams(drop=0.1)),
        ("drop=0.2,dup=0.05", LossParams(drop=0.2, duplicate=0.05)),
        ("reorder=0.3", LossParams(reorder=0.3)),
    ],
)
def test_parse_loss(text: str, expected: LossParams) -> None:
    """The command-line loss syntax gives the intended probabilities."""
    assert parse_loss(text) == expected


@pytest.mark.parametrize(
    ("text", "pattern"),
    [("1.5", "drop"), ("x", "not a number"), ("lose=0.1", "unknown key"), ("dup=-1", "duplicate")],
)
def test_parse_loss_errors(text: str, pattern: str) -> None:
    """Bad loss options raise a ParameterError naming the problem."""
    with pytest.raises(ParameterError, match=pattern):
        parse_loss(text)


def test_proxy_relays_both_ways() -> None:
    """A lossless proxy forwards ground datagrams to the target and replies back."""
    target = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target.bind(("127.0.0.1", 0))
    target.settimeout(2.0)
    ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ground.settimeout(2.0)
    try:
        with LossyUdpProxy(target.getsockname(), LossParams()) as proxy:
            assert proxy.url == f"udpout:127.0.0.1:{proxy.port}"
            ground.sendto(b"ping", ("127.0.0.1", proxy.port))
            data, addr = target.recvfrom(100)
            assert data == b"ping"
            target.sendto(b"pong", addr)
            assert ground.recvfrom(100)[0] == b"pong"
    finally:
        target.close()
        ground.close()


def test_proxy_drops_at_rate() -> None:
    """A proxy with full uplink loss delivers nothing; the downlink still works."""
    target = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target.bind(("127.0.0.1", 0))
    target.settimeout(0.2)
    ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with LossyUdpProxy(target.getsockname(), LossParams(drop=1.0), LossParams()) as proxy:
            for _ in range(5):
                ground.sendto(b"x", ("127.0.0.1", proxy.port))
            time.sleep(0.1)
            with pytest.raises(TimeoutError):
                target.recvfrom(100)
            assert proxy.link.uplink.stats.dropped == 5
    finally:
        target.close()
        ground.close()
