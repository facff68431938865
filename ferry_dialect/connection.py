"""MAVLink connection strings both ends accept, checked before anything is opened.

Both ``ferry-gcs`` (``--connect``, ``--field-connect``) and ``ferry-sitl`` (``--link``,
``--autopilot``) hand their connection string to ``pymavlink.mavutil.mavlink_connection``,
which answers a typo with a ``ValueError``/``OSError`` traceback, a missing serial device with
``serial.SerialException`` and a missing pyserial with ``ModuleNotFoundError``. This module is
the wire contract's half of that: ``connection_problem(url)`` says in one line what is wrong
(or None), so each CLI can print it and exit 2 (docs/PROTOCOL.md §10).

Accepted (``ACCEPTED``): ``udpin:HOST:PORT`` (listen; PORT 0 = any free one),
``udpout:HOST:PORT`` (send to), ``udp:HOST:PORT`` (= udpin), ``udpbcast:HOST:PORT``,
``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen), and a serial device path
(``/dev/ttyUSB0``, ``/dev/serial/by-id/...``, ``COM3``) opened at ``--baud``. HOST is an IPv4
address or a name that resolves; PORT is 1..65535 (0 only for listening).
"""

from __future__ import annotations

import importlib.util
import os
import re
import socket

__all__ = ["ACCEPTED", "connection_problem"]

ACCEPTED = (
    "udpin:HOST:PORT, udpout:HOST:PORT, udp:HOST:PORT, udpbcast:HOST:PORT, "
    "tcp:HOST:PORT, tcpin:HOST:PORT or a serial device (/dev/ttyUSB0, COM3)"
)
_NET = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
_LISTEN = ("udpin", "udp", "tcpin")


def connection_problem(url: str) -> str | None:
    """What is wrong with ``url`` as a MAVLink connection string, in one line; None if fine.

    Names resolve through the system resolver (a network lookup for a non-numeric HOST); a
    serial device must exist and pyserial be installed. Nothing is opened.
    """
    if not url or url != url.strip():
        return f"{url!r} is not a connection string (expected {ACCEPTED})"
    scheme, sep, rest = url.partition(":")
    if sep and scheme in _NET:
        return _net_problem(url, scheme, rest)
    if _is_serial(url):
        return _serial_problem(url)
    return f"{url!r} is not a connection string (expected {ACCEPTED})"


def _net_problem(url: str, scheme: str, rest: str) -> str | None:
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        return f"{url!r}: expected {scheme}:HOST:PORT (accepted: {ACCEPTED})"
    if not port_text.isdigit():
        return f"{url!r}: port {port_text!r} is not a number (expected {scheme}:HOST:PORT)"
    port = int(port_text)
    lowest = 0 if scheme in _LISTEN else 1
    if not lowest <= port <= 65535:
        return f"{url!r}: port {port} is outside {lowest}..65535"
    try:
        socket.getaddrinfo(host, port, socket.AF_INET)
    except (OSError, UnicodeError) as exc:
        return f"{url!r}: host {host!r} does not resolve ({exc})"
    return None


def _is_serial(url: str) -> bool:
    device = url.split(",", 1)[0]
    return device.startswith("/dev/") or re.fullmatch(r"COM\d+", device) is not None


def _serial_problem(url: str) -> str | None:
    device, _, baud = url.partition(",")
    if baud and not baud.isdigit():
        return f"{url!r}: baud {baud!r} is not a number (use DEVICE or DEVICE,BAUD)"
    if importlib.util.find_spec("serial") is None:
        return f"{url!r}: serial links need pyserial, which is not installed (pip install pyserial)"
    if device.startswith("/dev/") and not os.path.exists(device):
        return f"{url!r}: no such serial device {device}"
    return None
