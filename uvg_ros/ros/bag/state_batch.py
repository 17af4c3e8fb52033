"""``/biped_state_batch`` messages read straight from their CDR bytes: one Python tuple
per state, its arrays as numpy views, instead of mcap_ros2's decoder, which builds a
Python object per field in pure Python (about 35 us per state here, most of an
``uvg-ros analyze``'s time on a long recording).

The layout is ``uvg_ros_msgs/BipedStateBatch`` of this package (XCDR1, little-endian,
each primitive aligned to its size from the end of the 4-byte encapsulation header). A
message that does not end where the layout says (another version of the message) is a
``ValueError``, and ``matches`` compares the reading of one message with the generic
decoder's, field by field, so a caller can keep the generic decoder for any other
schema.
"""

from __future__ import annotations

import struct

import numpy as np

#: (stamp ns, names, position, velocity, stance_leg, effort names, effort, effort stamp ns)
State = tuple
#: How many string lists (coordinate and motor names) are remembered.
RECENT = 4
_RECENT_NAMES: list[tuple[bytes, tuple[str, ...]]] = []


class _Cursor:
    def __init__(self, data: bytes):
        if data[:2] != b"\x00\x01":  # CDR little-endian
            raise ValueError("not little-endian CDR")
        self.data, self.at = data, 4

    def align(self, size: int):
        self.at += -(self.at - 4) % size

    def u32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<I", self.data, self.at)
        self.at += 4
        return value

    def stamp(self) -> int:
        self.align(4)
        sec, nanosec = struct.unpack_from("<iI", self.data, self.at)
        self.at += 8
        return sec * 1_000_000_000 + nanosec

    def string(self) -> str:
        n = self.u32()
        if n < 1 or self.at + n > len(self.data):
            raise ValueError("bad string length")
        text = self.data[self.at:self.at + n - 1].decode()
        self.at += n
        return text

    def strings(self) -> list[str]:
        # Every state repeats the same names: bytes equal to a list read before, from
        # an aligned start, read as that list (the same bytes parse the same way).
        self.align(4)
        for blob, names in _RECENT_NAMES:
            if self.data.startswith(blob, self.at):
                self.at += len(blob)
                return list(names)
        start = self.at
        names = [self.string() for _ in range(self.u32())]
        _RECENT_NAMES.insert(0, (self.data[start:self.at], tuple(names)))
        del _RECENT_NAMES[RECENT:]
        return names

    def doubles(self) -> np.ndarray:
        n = self.u32()
        if n:
            self.align(8)
        if self.at + 8 * n > len(self.data):
            raise ValueError("bad array length")
        values = np.frombuffer(self.data, "<f8", n, self.at)
        self.at += 8 * n
        return values

    def skip_u64(self):
        self.align(8)
        self.at += 8

    def u8(self) -> int:
        value = self.data[self.at]
        self.at += 1
        return value


def read(data: bytes) -> list[State]:
    """The states of one BipedStateBatch message's CDR bytes; ValueError when the bytes
    are not that layout."""
    try:
        c = _Cursor(data)
        c.stamp()
        c.string()        # the batch's header
        c.skip_u64()      # first_seq
        states = []
        for _ in range(c.u32()):
            stamp = c.stamp()
            c.string()    # frame_id
            c.skip_u64()  # seq
            stance = c.u8()
            states.append((stamp, c.strings(), c.doubles(), c.doubles(), stance,
                           c.strings(), c.doubles(), c.stamp()))
    except (struct.error, IndexError, UnicodeDecodeError) as err:
        raise ValueError(f"not a BipedStateBatch ({err})") from None
    if len(data) - c.at >= 4:  # more than CDR's end padding: another layout
        raise ValueError("not a BipedStateBatch (bytes left over)")
    return states


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def matches(states: list[State], decoded) -> bool:
    """Whether ``states`` (``read``) hold what the generic decoder made of the same
    message, ``decoded``, field by field."""
    if len(states) != len(decoded.states):
        return False
    for mine, theirs in zip(states, decoded.states, strict=True):
        if not hasattr(theirs, "effort"):  # an older schema, without the torques
            return False
        reference = (_ns(theirs.header.stamp), list(theirs.name), theirs.position,
                     theirs.velocity, int(theirs.stance_leg), list(theirs.effort_name),
                     theirs.effort, _ns(theirs.effort_stamp))
        for a, b in zip(mine, reference, strict=True):
            if isinstance(a, np.ndarray):
                if not np.array_equal(a, np.asarray(b, float)):
                    return False
            elif a != b:
                return False
    return True
