"""A minimal Foxglove WebSocket client (standard library only) for the live-view tests
and benchmarks/bench_live.py: RFC 6455 framing, Foxglove's JSON control messages
(serverInfo, advertise, subscribe) and binary message data.

Binary message data (opcode 0x01): u32 subscription id, u64 log time (ns), payload,
little endian.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


class LiveClient:
    """Connects to ``host:port``; ``channels`` {id: advertised channel} once advertised."""

    def __init__(self, host: str, port: int, timeout: float = 10.0,
                 subprotocol: str = SUBPROTOCOL):
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           f"Sec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {subprotocol}\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError("closed during the handshake")
            head += chunk
        status = head.split(b"\r\n", 1)[0]
        if b" 101 " not in status + b" ":
            raise ConnectionError(f"handshake refused: {head.decode(errors='replace')}")
        self.channels: dict[int, dict] = {}
        self.server_info: dict | None = None
        self.subscribed: dict[int, int] = {}  # subscription id -> channel id

    def _exact(self, n: int) -> bytes:
        out = b""
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError("connection closed")
            out += chunk
        return out

    def frame(self) -> tuple[int, bytes]:
        """(opcode, payload) of the next complete message (continuations joined)."""
        payload, first = b"", None
        while True:
            b0, b1 = self._exact(2)
            opcode, fin = b0 & 0x0F, b0 & 0x80
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._exact(8))[0]
            mask = self._exact(4) if b1 & 0x80 else None
            data = self._exact(n)
            if mask:
                data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
            if opcode == 0x9:  # ping
                self._send(0xA, data)
                continue
            if opcode == 0x8:
                raise ConnectionError("closed by the server")
            first = opcode if first is None else first
            payload += data
            if fin:
                return first, payload

    def _send(self, opcode: int, data: bytes):
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data)))

    def send_json(self, message: dict):
        self._send(0x1, json.dumps(message).encode())

    def next(self):
        """The next message: ("json", dict) or ("data", (channel id, log time ns, bytes))."""
        opcode, payload = self.frame()
        if opcode == 0x1:
            message = json.loads(payload)
            if message.get("op") == "serverInfo":
                self.server_info = message
            elif message.get("op") == "advertise":
                self.channels.update({c["id"]: c for c in message["channels"]})
            return "json", message
        if payload and payload[0] == MESSAGE_DATA:
            sub, log_time = struct.unpack_from("<IQ", payload, 1)
            return "data", (self.subscribed.get(sub), log_time, payload[13:])
        return "other", payload

    def subscribe_all(self):
        subs = []
        for channel_id in self.channels:
            if channel_id not in self.subscribed.values():
                sub = len(self.subscribed) + 1
                self.subscribed[sub] = channel_id
                subs.append({"id": sub, "channelId": channel_id})
        if subs:
            self.send_json({"op": "subscribe", "subscriptions": subs})

    def collect(self, topics: set[str], timeout: float) -> dict[str, list]:
        """Subscribe to everything advertised; {topic: [(log time, bytes)]} until each of
        ``topics`` has a message, ``timeout`` s pass or the server closes."""
        got: dict[str, list] = {}
        end = time.monotonic() + timeout
        self.sock.settimeout(1.0)
        while time.monotonic() < end and not topics <= {t for t, m in got.items() if m}:
            try:
                kind, value = self.next()
            except TimeoutError:
                continue
            except ConnectionError:
                break
            if kind == "json" and value.get("op") == "advertise":
                self.subscribe_all()
            elif kind == "data" and value[0] in self.channels:
                got.setdefault(self.channels[value[0]]["topic"], []).append(value[1:])
        return got

    def close(self):
        try:
            self._send(0x8, b"")
        except OSError:
            pass
        self.sock.close()


def connect(host: str, port: int, timeout: float) -> LiveClient:
    """A client, retrying until the server accepts or ``timeout`` s pass."""
    end = time.monotonic() + timeout
    while True:
        try:
            return LiveClient(host, port)
        except (ConnectionRefusedError, ConnectionError):
            if time.monotonic() > end:
                raise
            time.sleep(0.1)
