"""Messages whose strings and sequence lengths never change, sent and read as CDR bytes
with their numbers written in place: no Python message object per message.

rclpy converts a message object to C and then to CDR on every publish, and back on
every take, strings included. In the control loop only numbers change from one message
to the next: a state's names, frame and array lengths are those of the state before.

A ``FixedLayout`` is the CDR bytes of one template message plus the byte range of each
of its numeric fields. The ranges are found, not computed from CDR's alignment rules:
the template is serialised with each field's bytes all 0x55, then all 0xAA, then all
0x33, and the field's bytes are the one range of its size that follows the pattern in
all three. A writer sets fields in a buffer and hands
``bytes`` to ``Publisher.publish`` (rmw_publish_serialized_message). A reader (a raw
subscription) checks that a message's bytes equal the template's outside the numeric
fields and the alignment padding (same length: same array lengths; same strings)
before it reads numbers from them, and deserialises anything else the ordinary way.
Padding is what CDR leaves between fields for alignment; its bytes are whatever the
serialiser's buffer held, so they differ between messages that are equal. They are
found as the bytes whose change leaves the deserialised message as it was. The
construction checks itself: every field written with distinct values must deserialise
to exactly those values.
"""

from __future__ import annotations

import contextlib
import copy
import os
import struct
import sys

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

#: The byte values a field is filled with, one serialisation each, to find its bytes.
PATTERNS = (0x55, 0xAA, 0x33)
#: CDR's little-endian numeric types by their ROS IDL names.
_DTYPES = {"double": "<f8", "float": "<f4", "int8": "i1", "uint8": "u1", "int16": "<i2",
           "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8",
           "uint64": "<u8"}


@contextlib.contextmanager
def _stderr_silenced():
    """File descriptor 2 pointed at /dev/null for the block (C code writes there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class LayoutError(ValueError):
    """A template or field the fixed layout cannot describe."""


def _field_type(msg, attr: str) -> str:
    types = type(msg).get_fields_and_field_types()
    if attr not in types:
        raise LayoutError(f"{type(msg).__name__} has no field {attr!r}")
    return types[attr]


def _resolve(msg, path: str):
    """(parent message, attribute, element dtype, count or None for a scalar)."""
    *parents, attr = path.split(".")
    for name in parents:
        _field_type(msg, name)
        msg = getattr(msg, name)
    ros_type = _field_type(msg, attr)
    if ros_type.startswith("sequence<") and ros_type.endswith(">"):
        element, count = ros_type[len("sequence<"):-1], len(getattr(msg, attr))
    elif ros_type.endswith("]") and "[" in ros_type:
        element, count = ros_type[:ros_type.index("[")], len(getattr(msg, attr))
    else:
        element, count = ros_type, None
    if element not in _DTYPES:
        raise LayoutError(f"{path}: {ros_type} is not numeric")
    return msg, attr, np.dtype(_DTYPES[element]), count


def _filled(dtype: np.dtype, count: int | None, pattern: bytes):
    """The value whose every byte is ``pattern``: a list of ``count`` or a scalar."""
    values = np.frombuffer(pattern * (dtype.itemsize * (1 if count is None else count)),
                           dtype).tolist()
    return values[0] if count is None else values


class FixedLayout:
    """The CDR bytes of ``template`` (a message; copied) with ``fields`` (dotted paths of
    numeric fields and arrays, e.g. ``"header.stamp.sec"``, ``"position"``) writable in
    place: ``view(path)`` is a numpy array over the field's bytes in ``buffer`` (shape
    (1,) for a scalar), ``bytes()`` the message to publish. For readers:
    ``matches(data)`` whether serialised ``data`` has this layout, ``read(data, path)``
    a field's values in ``data`` (read-only), ``unpack(data, fmt, path)`` a scalar."""

    def __init__(self, template, fields):
        self.msg_type = type(template)
        self.template = copy.deepcopy(template)
        base = serialize_message(self.template)
        self.size = len(base)
        self.spans: dict[str, tuple[int, int, np.dtype]] = {}  # path: (offset, count, dtype)
        for path in fields:
            parent, attr, dtype, count = _resolve(self.template, path)
            n = 1 if count is None else count
            self.spans[path] = (self._locate(path, parent, attr, dtype, count), n, dtype)
        self.buffer = bytearray(base)
        self._const = bytes(base)
        self._views = {path: np.frombuffer(self.buffer, dtype, count, offset)
                       for path, (offset, count, dtype) in self.spans.items()}
        self._fixed: list | None = None  # for readers: ``prepare_reading`` makes it
        self._check()

    def _locate(self, path, parent, attr, dtype, count) -> int:
        """The offset of field ``attr`` of ``parent`` (part of the template): the one
        range of its size whose bytes follow the pattern the field is filled with, in
        each of three serialisations. (Comparing two serialisations is not enough: the
        padding holds whatever the serialiser's buffer held, so it can differ too.)"""
        nbytes = dtype.itemsize * (1 if count is None else count)
        kept = getattr(parent, attr)
        hits = np.ones(self.size, bool)
        try:
            for pattern in PATTERNS:
                setattr(parent, attr, _filled(dtype, count, bytes([pattern])))
                image = np.frombuffer(serialize_message(self.template), np.uint8)
                if len(image) != self.size:
                    raise LayoutError(f"{path}: the message's size depends on the field")
                hits &= image == pattern
        finally:
            setattr(parent, attr, kept)
        if nbytes == 0:
            return 0
        full = np.convolve(hits, np.ones(nbytes, int), "valid") == nbytes
        starts = np.flatnonzero(full)
        if len(starts) != 1:
            raise LayoutError(f"{path}: its bytes are not one range of the message")
        return int(starts[0])

    def _check(self):
        """Every field written with distinct values deserialises to exactly them."""
        rng = np.random.default_rng(1)
        expected = {}
        for path, view in self._views.items():
            if view.dtype.kind in "iu":
                info = np.iinfo(view.dtype)
                values = rng.integers(max(info.min, -2**31), min(info.max, 2**31 - 1),
                                      size=len(view), endpoint=True).astype(view.dtype)
            else:
                values = rng.standard_normal(len(view)).astype(view.dtype)
            view[:] = values
            expected[path] = values
        msg = deserialize_message(bytes(self.buffer), self.msg_type)
        for path, values in expected.items():
            parent, attr, _, count = _resolve(msg, path)
            got = np.asarray(getattr(parent, attr) if count is not None
                             else [getattr(parent, attr)])
            if not np.array_equal(got, values):
                raise LayoutError(f"{path}: wrote {values}, read back {got}")
        self.buffer[:] = self._const

    def _fixed_ranges(self) -> list[tuple[int, int, bytes]]:
        """(start, end, bytes) of the ranges that every message of this layout repeats:
        all bytes but the numeric fields' and the padding's."""
        keep = np.ones(self.size, bool)
        for offset, count, dtype in self.spans.values():
            keep[offset:offset + count * dtype.itemsize] = False
        with _stderr_silenced():  # the C deserialiser reports each bad length there
            for i in np.flatnonzero(keep):
                if self._is_padding(int(i)):
                    keep[i] = False
        edges = np.flatnonzero(np.diff(np.concatenate(([0], keep.view(np.int8), [0]))))
        return [(int(a), int(b), self._const[a:b])
                for a, b in zip(edges[::2], edges[1::2], strict=True)]

    def _is_padding(self, i: int) -> bool:
        """Whether no change of byte ``i`` (two tried) changes the message."""
        for flip in (0x01, 0x80):
            changed = bytearray(self._const)
            changed[i] ^= flip
            try:
                if deserialize_message(bytes(changed), self.msg_type) != self.template:
                    return False
            except Exception:  # noqa: BLE001 - a length that no longer fits: it counts
                return False
        return True

    def prepare_reading(self):
        """Find what ``matches`` compares now (a few ms of deserialising), not at the
        first message read."""
        if self._fixed is None:
            self._fixed = self._fixed_ranges()

    def view(self, path: str) -> np.ndarray:
        return self._views[path]

    def bytes(self) -> bytes:
        return bytes(self.buffer)

    def matches(self, data: bytes) -> bool:
        if len(data) != self.size:
            return False
        if self._fixed is None:
            self.prepare_reading()
        return all(data[a:b] == fixed for a, b, fixed in self._fixed)

    def read(self, data: bytes, path: str) -> np.ndarray:
        offset, count, dtype = self.spans[path]
        return np.frombuffer(data, dtype, count, offset)

    def unpack(self, data: bytes, fmt: str, path: str):
        return struct.unpack_from(fmt, data, self.spans[path][0])[0]
