"""MAVLink I/O: open a pymavlink link from a user string, send HEARTBEATs and one OPTICAL_FLOW_RAD per pair.

The fields come ready from :mod:`prgflow.autopilot.optical_flow_rad`; this
module only packs and paces them.  MAVLink 2 framing, ``common`` dialect.
We identify as system ``source_system`` (default 1, the usual vehicle id: a
PX4Flow is a component *of* the vehicle), component
``MAV_COMP_ID_PERIPHERAL`` (158), and announce ourselves once a second with
``HEARTBEAT(type=MAV_TYPE_ONBOARD_CONTROLLER, autopilot=MAV_AUTOPILOT_INVALID)``
as the MAVLink heartbeat service asks of a component that is not a flight
controller.

Pacing: ``"realtime"`` sends message ``k`` when its integration interval
ends on the log clock (``time_usec`` rebased to the start of the first
interval), ``"max"`` sends as fast as the link takes them.  Heartbeats go
out at the start and then every ``heartbeat_period_s`` of wall time in both
modes.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from prgflow.autopilot.optical_flow_rad import DistanceSensor, OpticalFlowRad
from prgflow.errors import ConfigError
from prgflow.optional import require

# MAVLink enum values (minimal.xml / common.xml)
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAV_COMP_ID_PERIPHERAL = 158

# scheme -> what pymavlink does with it
SCHEMES: dict[str, str] = {
    "udpout": "send datagrams to HOST:PORT",
    "udpin": "listen on HOST:PORT and answer whoever sends to it",
    "udp": "the same as udpin (pymavlink's legacy form)",
    "tcp": "connect to a TCP server at HOST:PORT",
    "tcpin": "listen for one TCP client on HOST:PORT",
}
LISTENING = ("udpin", "udp", "tcpin")
RATES = ("realtime", "max")
EXAMPLE = "udpout:127.0.0.1:14550"


@dataclass(frozen=True)
class Address:
    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"

    @property
    def listening(self) -> bool:
        return self.scheme in LISTENING


def parse_address(text: str) -> Address:
    """``SCHEME:HOST:PORT`` (``udpout``, ``udpin``, ``udp``, ``tcp``, ``tcpin``) -> :class:`Address`; ConfigError otherwise."""
    forms = ", ".join(f"{s}:HOST:PORT" for s in SCHEMES)
    parts = str(text).strip().split(":")
    if len(parts) != 3:
        raise ConfigError(f"--mavlink {text!r}: expected SCHEME:HOST:PORT, one of {forms} (e.g. {EXAMPLE})")
    scheme, host, port_s = parts
    if scheme not in SCHEMES:
        raise ConfigError(f"--mavlink {text!r}: unknown scheme {scheme!r}; use one of {forms} (e.g. {EXAMPLE})")
    try:
        port = int(port_s)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or (port == 0 and scheme not in LISTENING):
        raise ConfigError(f"--mavlink {text!r}: port must be a number 1-65535, got {port_s!r} (e.g. {EXAMPLE})")
    if not host:
        if scheme not in LISTENING:
            raise ConfigError(f"--mavlink {text!r}: {scheme} needs a host to send to (e.g. {EXAMPLE})")
        host = "0.0.0.0"  # listen on every interface
    try:
        socket.getaddrinfo(host, port, socket.AF_INET)
    except (socket.gaierror, UnicodeError) as err:
        raise ConfigError(f"--mavlink {text!r}: cannot resolve host {host!r} ({err})") from None
    return Address(scheme, host, port)


def open_link(address: str | Address, source_system: int = 1, source_component: int = MAV_COMP_ID_PERIPHERAL):
    """A pymavlink connection (``mavutil.mavfile``) speaking MAVLink 2, ``common`` dialect."""
    addr = address if isinstance(address, Address) else parse_address(address)
    for name, v in (("source system", source_system), ("source component", source_component)):
        if not 1 <= v <= 255:
            raise ConfigError(f"MAVLink {name} id must be 1-255, got {v}")
    # pymavlink picks the wire protocol from this variable when it loads the dialect (its documented switch)
    os.environ.setdefault("MAVLINK20", "1")
    mavutil = require("pymavlink.mavutil", "the MAVLink link")

    try:
        return mavutil.mavlink_connection(
            str(addr), source_system=source_system, source_component=source_component, dialect="common",
            retries=1, reconnect_delay=0.5,
        )
    except (OSError, ValueError) as err:
        hint = "is the autopilot (or router) listening there?" if addr.scheme == "tcp" else "is the port free?"
        raise ConfigError(f"cannot open MAVLink link {addr}: {err}; {hint}") from None


def send_heartbeat(conn) -> None:
    conn.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)


def send_optical_flow_rad(conn, rec: dict) -> None:
    """One message from a :meth:`OpticalFlowRad.records` row (floats go out as float32)."""
    conn.mav.optical_flow_rad_send(
        rec["time_usec"], rec["sensor_id"], rec["integration_time_us"],
        rec["integrated_x"], rec["integrated_y"],
        rec["integrated_xgyro"], rec["integrated_ygyro"], rec["integrated_zgyro"],
        rec["temperature"], rec["quality"], rec["time_delta_distance_us"], rec["distance"],
    )


def send_distance_sensor(conn, ds: DistanceSensor, j: int) -> None:
    conn.mav.distance_sensor_send(
        int(ds.time_boot_ms[j]), ds.min_distance, ds.max_distance, int(ds.current_distance[j]),
        ds.type, ds.id, ds.orientation, ds.covariance,
    )


@dataclass
class StreamStats:
    flow_sent: int = 0
    distance_sent: int = 0
    heartbeats: int = 0
    wall_s: float = 0.0
    span_s: float = 0.0  # log time the messages cover (first interval start -> last message)
    rate: str = "realtime"
    lateness_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # realtime: send time - due time, per message
    peer_seen: bool = True  # listening links: did anyone connect (else nothing was delivered)

    @property
    def messages_per_s(self) -> float:
        return self.flow_sent / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> str:
        line = (f"sent {self.flow_sent} OPTICAL_FLOW_RAD, {self.distance_sent} DISTANCE_SENSOR, {self.heartbeats} HEARTBEAT "
                f"in {self.wall_s:.2f} s ({self.messages_per_s:.1f} flow msg/s; the log covers {self.span_s:.2f} s)")
        if self.rate == "realtime" and self.lateness_s.size:
            ms = 1e3 * self.lateness_s
            line += (f"; pacing: late by {np.mean(ms):.2f} ms mean, {np.percentile(ms, 99):.2f} ms p99, "
                     f"{np.max(ms):.2f} ms max")
        if not self.peer_seen:
            line += "; WARNING: no peer connected to the listening link, nothing was delivered"
        return line


def _poll(conn, listening: bool) -> None:
    """Read what arrived (a listening link learns its peers this way); the content is not used."""
    if listening:
        for _ in range(64):
            if conn.recv_msg() is None:
                break


def stream(
    conn,
    flow: OpticalFlowRad,
    rate: str = "realtime",
    distance: DistanceSensor | None = None,
    heartbeat_period_s: float = 1.0,
    address: Address | None = None,
    progress: Callable[[int], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
) -> StreamStats:
    """Send every message of ``flow`` (and ``distance``, right after the flow message it goes with).

    ``address``: what ``conn`` was opened with; a listening link is polled
    so that it learns its peers, and the stats say whether one turned up.
    """
    if rate not in RATES:
        raise ConfigError(f"rate must be one of {RATES}, got {rate!r}")
    if heartbeat_period_s <= 0:
        raise ConfigError(f"heartbeat period must be positive, got {heartbeat_period_s}")
    n = len(flow)
    listening = address is not None and address.listening
    stats = StreamStats(rate=rate)
    if n == 0:
        return stats
    t_us = flow.time_usec.astype(np.int64)
    t_start_us = t_us[0] - int(flow.integration_time_us[0])  # start of the first integration interval
    due_rel = (t_us - t_start_us) * 1e-6
    stats.span_s = float(due_rel[-1])
    dist_at = {int(p): j for j, p in enumerate(distance.pair)} if distance is not None else {}
    records = flow.records()
    lateness = np.zeros(n)
    start = clock()
    send_heartbeat(conn)
    stats.heartbeats = 1
    next_hb = start + heartbeat_period_s
    for k, rec in enumerate(records):
        due = start + due_rel[k]
        while True:
            now = clock()
            if now >= next_hb:
                send_heartbeat(conn)
                stats.heartbeats += 1
                while next_hb <= now:  # one heartbeat per period; periods spent blocked are skipped, not caught up
                    next_hb += heartbeat_period_s
            _poll(conn, listening)
            if rate == "max" or now >= due:
                break
            sleep(max(0.0, min(due, next_hb) - now))
        lateness[k] = clock() - due
        send_optical_flow_rad(conn, rec)
        stats.flow_sent += 1
        if k in dist_at:
            send_distance_sensor(conn, distance, dist_at[k])
            stats.distance_sent += 1
        if progress is not None:
            progress(k + 1)
    stats.wall_s = clock() - start
    if rate == "realtime":
        stats.lateness_s = lateness
    if listening:
        stats.peer_seen = _peer_seen(conn, address)
    return stats


def _peer_seen(conn, address: Address) -> bool:
    if address.scheme == "tcpin":
        return getattr(conn, "port", None) is not None  # pymavlink's accepted client socket
    return bool(getattr(conn, "clients", ()))  # pymavlink's set of UDP peers heard from
