"""``/biped_state_batch`` messages read straight from their CDR bytes instead of
mcap_ros2's decoder, which builds a Python object per field in pure Python (about 35 us
per state here, most of an ``uvg-ros analyze``'s time on a long recording).

``read_arrays`` gives a batch as numpy arrays (:class:`Batch`): when every state of the
message has the same names and array lengths (all but a run's first batch, whose first
state holds no torques yet), the states lie at a fixed stride and one structured
``np.frombuffer`` view reads them all, no Python object per state; otherwise it is
built from ``read``, one Python tuple per state, its arrays as numpy views.

The layout is ``uvg_ros_msgs/BipedStateBatch`` of this package (XCDR1, little-endian,
each primitive aligned to its size from the end of the 4-byte encapsulation header). A
message that does not end where the layout says (another version of the message) is a
``ValueError``, and ``matches`` compares the reading of one message with the generic
decoder's, field by field, so a caller can keep the generic decoder for any other
schema.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

#: (stamp ns, names, position, velocity, stance_leg, effort names, effort, effort stamp ns)
State = tuple
#: How many string lists (coordinate and motor names) are remembered.
RECENT = 4
_RECENT_NAMES: list[tuple[bytes, tuple[str, ...]]] = []


@dataclass(frozen=True)
class Batch:
    """The states of one message as arrays: ``names`` and ``effort_names`` (the same for
    every state), ``stamps`` (N,) int64 ns, ``stance`` (N,), ``position`` and ``velocity``
    (N, len(names)), ``effort`` (N, len(effort_names)) where ``has_effort`` (N,) (the
    rest zero), ``effort_stamps`` (N,) int64 ns, ``order`` (N,) each state's place among
    every state read (``Collector``)."""

    names: tuple[str, ...]
    effort_names: tuple[str, ...]
    stamps: np.ndarray
    stance: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    has_effort: np.ndarray
    effort: np.ndarray
    effort_stamps: np.ndarray
    order: np.ndarray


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


#: The fixed layouts read so far, by the offset of the first state (see ``_period``).
_LAYOUTS: dict[int, tuple] = {}
#: The fields of a state as read into a Batch (the rest, frame id, seq, are skipped).
_FIELDS = ("sec", "nanosec", "stance", "position", "velocity", "effort", "effort_sec",
           "effort_nanosec")


def _layout(data: bytes, at: int) -> tuple:
    """The state starting at ``at``, parsed: its record dtype (itemsize: up to its end),
    the positions in it of the bytes that fix its layout (frame id, names, array
    lengths), those bytes, its names and its effort names."""
    c = _Cursor(data)
    c.at = at
    offsets = {"sec": at, "nanosec": at + 4}
    c.at += 8
    c.string()  # frame_id
    fixed = [range(at + 8, c.at)]
    c.skip_u64()  # seq
    offsets["stance"] = c.at
    c.at += 1
    names = _strings(c, fixed)
    lengths = {}
    for field in ("position", "velocity", "effort_names", "effort"):
        if field == "effort_names":
            effort_names = _strings(c, fixed)
            continue
        c.align(4)
        fixed.append(range(c.at, c.at + 4))
        values = c.doubles()
        offsets[field], lengths[field] = c.at - 8 * len(values), len(values)
    c.align(4)
    offsets["effort_sec"], offsets["effort_nanosec"] = c.at, c.at + 4
    end = c.at + 8
    if end > len(data):
        raise ValueError("bad state length")
    formats = {"sec": "<i4", "nanosec": "<u4", "stance": "u1", "effort_sec": "<i4",
               "effort_nanosec": "<u4", **{f: ("<f8", (n,)) for f, n in lengths.items()}}
    dtype = np.dtype({"names": list(_FIELDS), "formats": [formats[f] for f in _FIELDS],
                      "offsets": [offsets[f] - at for f in _FIELDS], "itemsize": end - at})
    where = np.concatenate([np.arange(r.start, r.stop) for r in fixed]) - at
    constant = np.frombuffer(data, np.uint8, end - at, at)[where].copy()
    return dtype, where, constant, names, effort_names


def _strings(c: _Cursor, fixed: list) -> tuple[str, ...]:
    """A string sequence read at ``c``; the ranges of its count and of each string's
    length and characters go into ``fixed`` (not the padding between the strings, which
    a writer need not clear)."""
    c.align(4)
    fixed.append(range(c.at, c.at + 4))
    strings = []
    for _ in range(c.u32()):
        c.align(4)
        start = c.at
        strings.append(c.string())
        fixed.append(range(start, c.at))
    return tuple(strings)


def _period(data: bytes, at: int) -> tuple | None:
    """The layouts of the states from ``at`` until one starts as aligned as one before:
    CDR aligns doubles to 8, so a state's padding depends on where it starts (4 or 0
    modulo 8), and so may its length. Returns (head, cycle, stride): the layouts
    (offset, layout) of the states before the repeating part (none or one), those of
    one cycle (one or two states) and the cycle's length in bytes; None when the bytes
    end first or the states differ in names or lengths."""
    states, start = [], at
    while len(states) < 3:
        seen = [offset % 8 for offset, _ in states]
        if (start - at) % 8 in seen:
            if len({(layout[3], layout[4], layout[0]["position"].shape,
                     layout[0]["effort"].shape) for _, layout in states}) != 1:
                return None  # states of different names or lengths
            head = seen.index((start - at) % 8)
            return tuple(states[:head]), tuple(states[head:]), start - at - states[head][0]
        try:
            layout = _layout(data, start)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError):
            return None
        states.append((start - at, layout))
        start += layout[0].itemsize + (-layout[0].itemsize % 4)
    return None


def read_arrays(data: bytes) -> Batch:
    """The states of one BipedStateBatch message's CDR bytes as arrays (``Collector``);
    ValueError when the bytes are not that layout or its states differ in names."""
    collector = Collector()
    collector.add(data)
    batches = collector.batches()
    if len(batches) != 1:
        raise ValueError("states of different names in one BipedStateBatch")
    return batches[0]


class Collector:
    """The states of many messages, gathered into arrays: ``add`` takes a
    BipedStateBatch's CDR bytes, ``add_states`` states as ``read`` gives them;
    ``batches()`` gives them all, one Batch per names (in the order added, ``order``
    saying each state's place).

    A message whose states lie at a fixed stride is not parsed state by state: the
    first states (one period, ``_period``) are parsed, or equal in their names and
    lengths states parsed before at the same offset; every state's names and lengths
    must equal those of the state a period before (so it ends where that one's length
    says, and the next starts aligned alike), and the message must end with the last
    state; then the states' bytes are kept as rows, and a block of messages' rows at a
    time is viewed as records (one ``np.frombuffer``-like view per layout). Any other
    message is read by ``read`` (which says what is wrong with it, if anything)."""

    #: Messages whose rows are kept as bytes before they are turned into arrays.
    BLOCK = 1024

    def __init__(self):
        self.states = 0
        self._rows: dict[tuple, tuple[list, list]] = {}  # (dtype, names..): rows, order
        self._tuples: list[tuple[int, State]] = []
        self._pending = 0
        self._done: list[Batch] = []

    def add(self, data: bytes) -> None:
        try:
            c = _Cursor(data)
            c.stamp()
            c.string()
            c.skip_u64()
            count = c.u32()
            c.align(4)
            at = c.at
            rows = _strided_rows(data, at, count, _LAYOUTS.get(at))
            if rows is None and count >= 2:  # not the batches' before: parse this one's
                period = _period(data, at)
                if period is not None:
                    _LAYOUTS[at] = period
                    rows = _strided_rows(data, at, count, period)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError):
            rows = None  # read says what is wrong
        if rows is None:
            self.add_states(read(data))
            return
        for key, raw, places in rows:
            kept = self._rows.setdefault(key, ([], []))
            kept[0].append(raw)
            kept[1].append(places + self.states)
        self.states += count
        self._pending += 1
        if self._pending >= self.BLOCK:
            self._flush()

    def add_states(self, states: list[State]) -> None:
        for state in states:
            self._tuples.append((self.states, state))
            self.states += 1
        self._pending += 1
        if self._pending >= self.BLOCK:
            self._flush()

    def batches(self) -> list[Batch]:
        self._flush()
        return self._done

    def _flush(self) -> None:
        parts: dict[tuple, list[Batch]] = {}
        for (dtype, names, effort_names), (raws, places) in self._rows.items():
            records = np.concatenate(raws).view(dtype)[:, 0]
            parts.setdefault((names, effort_names), []).append(_from_records(
                records, names, effort_names, np.concatenate(places)))
        groups: dict[tuple, list] = {}
        for place, state in self._tuples:  # the torques' names: those of the states with
            key = (tuple(state[1]), tuple(state[5]) if len(state[6]) else None)
            groups.setdefault(key, []).append((place, state))
        for names, _ in [key for key in groups if key[1] is None]:
            with_effort = [key for key in groups if key[0] == names and key[1] is not None]
            if len(with_effort) == 1:  # states without torques join those with
                groups[with_effort[0]] += groups.pop((names, None))
        for (names, effort_names), chosen in groups.items():
            parts.setdefault((names, effort_names or ()), []).append(from_states(
                [state for _, state in chosen], np.array([p for p, _ in chosen], np.int64)))
        for chunks in parts.values():
            self._done.append(_in_order(chunks))
        self._rows.clear()
        self._tuples.clear()
        self._pending = 0


def _from_records(records: np.ndarray, names, effort_names, order) -> Batch:
    count = len(records)
    return Batch(names, effort_names,
                 records["sec"].astype(np.int64) * 1_000_000_000 + records["nanosec"],
                 records["stance"].copy(), records["position"].copy(),
                 records["velocity"].copy(),
                 np.full(count, records["effort"].shape[1] > 0), records["effort"].copy(),
                 records["effort_sec"].astype(np.int64) * 1_000_000_000
                 + records["effort_nanosec"], order)


def _in_order(chunks: list[Batch]) -> Batch:
    """One Batch of ``chunks`` (the same names), its states in their ``order``."""
    if len(chunks) == 1 and np.all(np.diff(chunks[0].order) > 0):
        return chunks[0]
    order = np.concatenate([b.order for b in chunks])
    by_place = np.argsort(order, kind="stable")
    joined = [np.concatenate([getattr(b, f) for b in chunks])[by_place]
              for f in ("stamps", "stance", "position", "velocity", "has_effort", "effort",
                        "effort_stamps")]
    return Batch(chunks[0].names, chunks[0].effort_names, *joined, order[by_place])


def _strided_rows(data: bytes, at: int, count: int, period) -> list | None:
    """The ``count`` states from ``at`` with ``period`` (``_period``), as rows of bytes:
    ((dtype, names, effort names), rows (M, itemsize) uint8, the states' places in the
    message) per layout; None when a state's names or lengths are not its layout's, or
    the message does not end with the last state."""
    if period is None or count < 2:
        return None
    head, cycle, stride = period
    layouts = (*head, *cycle)
    if count < len(head):
        return None
    last = count - 1
    if last < len(head):
        offset, entry = head[last][0], layouts[last]
    else:
        entry = layouts[len(head) + (last - len(head)) % len(cycle)]
        offset = entry[0] + (last - len(head)) // len(cycle) * stride
    end = at + offset + entry[1][0].itemsize
    if end > len(data) or len(data) - end >= 4:  # CDR's end padding: less than 4 bytes
        return None
    rows = []
    for i, (offset, (dtype, fixed, constant, names, effort_names)) in enumerate(layouts):
        places = np.arange(i, i + 1) if i < len(head) else np.arange(i, count, len(cycle))
        raw = np.ndarray((len(places), dtype.itemsize), np.uint8, data, at + offset,
                         (stride, 1))
        if not (raw[:, fixed] == constant).all():
            return None
        rows.append(((dtype, names, effort_names), raw.copy(), places))
    return rows


def from_states(states: list[State], order=None) -> Batch:
    """A Batch of states as ``read`` gives them (ValueError if their names differ);
    ``order`` their places (default 0, 1, ...)."""
    if not states:
        raise ValueError("a BipedStateBatch without states")
    names = tuple(states[0][1])
    with_effort = [s for s in states if len(s[6])]
    effort_names = tuple(with_effort[0][5]) if with_effort else ()
    if any(tuple(s[1]) != names or (len(s[6]) and tuple(s[5]) != effort_names)
           or len(s[2]) != len(names) or len(s[3]) != len(names)
           or len(s[6]) not in (0, len(effort_names)) for s in states):
        raise ValueError("states of different names in one BipedStateBatch")
    effort = np.zeros((len(states), len(effort_names)))
    has = np.array([len(s[6]) > 0 for s in states])
    for k, s in enumerate(states):
        if has[k]:
            effort[k] = s[6]
    return Batch(names, effort_names, np.array([s[0] for s in states], np.int64),
                 np.array([s[4] for s in states], np.uint8),
                 np.array([s[2] for s in states]).reshape(len(states), len(names)),
                 np.array([s[3] for s in states]).reshape(len(states), len(names)),
                 has, effort, np.array([s[7] for s in states], np.int64),
                 np.arange(len(states)) if order is None else np.asarray(order, np.int64))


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


def batch_matches(batch: Batch, decoded) -> bool:
    """Whether ``batch`` (``read_arrays``) holds what the generic decoder made of the
    same message, ``decoded``."""
    states = [(int(batch.stamps[k]), list(batch.names), batch.position[k],
               batch.velocity[k], int(batch.stance[k]),
               list(batch.effort_names) if batch.has_effort[k] else
               list(decoded.states[k].effort_name) if k < len(decoded.states) else [],
               batch.effort[k] if batch.has_effort[k] else np.zeros(0),
               int(batch.effort_stamps[k])) for k in range(len(batch.stamps))]
    return matches(states, decoded)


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
