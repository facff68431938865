"""A MAVLink router for the tests, in the way MAVProxy ``--out`` and mavlink-routerd route.

One upstream (``ferry-sitl serve``'s single ``udpin`` link) and several downstream ports on
127.0.0.1 (the GCS's ``--connect`` and the field's ``--autopilot``): every datagram from
upstream goes to every downstream peer heard so far, every datagram from a downstream peer goes
upstream. That is the layout a real autopilot with one telemetry port needs for a GCS and a
field (docs/OPERATIONS.md, "The two processes and three links"). Whole datagrams are relayed
unparsed; the thread's life is bounded, and ``stop()`` joins it and closes every socket.
"""

from __future__ import annotations

import select
import socket
import threading
import time

_DATAGRAM = 65535


class UdpRouter(threading.Thread):
    def __init__(self, upstream_port: int, downstream: int, *, lifetime_s: float) -> None:
        super().__init__(daemon=True)
        self.upstream = ("127.0.0.1", upstream_port)
        self._up = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._up.bind(("127.0.0.1", 0))
        self._downs = []
        for _ in range(downstream):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            self._downs.append(s)
        self.ports = [s.getsockname()[1] for s in self._downs]
        """The downstream ports, one per peer (each a ``udpout`` target for it)."""
        self._peers: dict[socket.socket, tuple[str, int]] = {}
        self.relayed = [0, 0]
        """Datagrams relayed [upstream → downstream peers, downstream → upstream]."""
        self._lifetime_s = lifetime_s
        self._halt = threading.Event()

    def run(self) -> None:
        end_s = time.monotonic() + self._lifetime_s
        sockets = [self._up, *self._downs]
        while not self._halt.is_set() and time.monotonic() < end_s:
            ready, _, _ = select.select(sockets, [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(_DATAGRAM)
                except OSError:  # ICMP port unreachable from a peer that went away
                    continue
                if s is self._up:
                    for down, peer in list(self._peers.items()):
                        self._send(down, data, peer)
                    self.relayed[0] += 1
                else:
                    self._peers[s] = addr
                    self._send(self._up, data, self.upstream)
                    self.relayed[1] += 1

    @staticmethod
    def _send(s: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        try:
            s.sendto(data, addr)
        except OSError:  # nobody listening there (yet): UDP semantics, drop
            pass

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5.0)
        for s in (self._up, *self._downs):
            s.close()
