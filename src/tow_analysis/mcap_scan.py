"""Record-level scan of an MCAP file: a small, tolerant reader of the MCAP format.

An MCAP file is the magic ``\\x89MCAP0\\r\\n``, then records ``opcode u8 | length u64 | body``;
messages sit in chunk records (zstd, lz4 or uncompressed, with a CRC of the uncompressed bytes).
:class:`McapScan` reads the file front to back, keeping per topic the message count and receive
times (:class:`tow_analysis.recording_model.TopicStats`) and hands the messages of the wanted
topics, one at a time, to a sink: by default one that keeps the CDR payloads
(:class:`tow_analysis.recording_model.RawMessages`, ``tow bag repair``), for the report one that
decodes them into columns and drops the bytes (``sink_for``). It is tolerant where a library
reader stops: a file cut short by a crash (no summary or footer) is read up to the cut, a chunk
that does not decompress or fails its CRC is skipped and the intact chunks after it are still
read, and trailing garbage loses only itself. Each such problem is listed in
:attr:`McapScan.problems` naming the file; :class:`tow_analysis.errors.RecordingError` is raised
only for a file that cannot be opened or is not MCAP at all.

Kept instead of ``mcap.stream_reader.StreamReader`` because it is 3.5 to 5 times faster on the
one-hour bag at 100 Hz (2.7 s against 9.3 s with CRC checks and 13.6 s without;
``benchmarks/bench_mcap_scan.py``, figures in docs/analysis.md): the chunk loop slices message
records out of the decompressed bytes instead of building a record object for each through
several small reads.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from tow_analysis.bag_conventions import normalise_type
from tow_analysis.errors import RecordingError
from tow_analysis.recording_model import MessageSink, RawMessages, TopicStats

#: Makes the sink of a topic (topic, message type -> sink, or None to keep nothing).
SinkFactory = Callable[[str, str], MessageSink | None]

#: The 8 bytes an MCAP file starts (and ends) with.
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _u16(b: bytes | memoryview, o: int) -> int:
    """Little-endian uint16 at byte ``o``."""
    return int.from_bytes(b[o : o + 2], "little")


def _u32(b: bytes | memoryview, o: int) -> int:
    """Little-endian uint32 at byte ``o``."""
    return int.from_bytes(b[o : o + 4], "little")


def _u64(b: bytes | memoryview, o: int) -> int:
    """Little-endian uint64 at byte ``o``."""
    return int.from_bytes(b[o : o + 8], "little")


def _string(b: bytes | memoryview, o: int) -> tuple[str, int]:
    """(MCAP string at byte ``o``: uint32 length then UTF-8, offset after it)."""
    n = _u32(b, o)
    if o + 4 + n > len(b):
        raise ValueError("string runs past the end of its record")
    return bytes(b[o + 4 : o + 4 + n]).decode("utf8", errors="replace"), o + 4 + n


def _string_map(b: bytes | memoryview, o: int) -> tuple[dict[str, str], int]:
    """(MCAP map<string, string> at byte ``o``: uint32 byte length then pairs, offset after it)."""
    n = _u32(b, o)
    end = o + 4 + n
    o += 4
    out: dict[str, str] = {}
    while o < end:
        k, o = _string(b, o)
        v, o = _string(b, o)
        out[k] = v
    return out, end


def _decompress(data: bytes | memoryview, compression: str) -> bytes:
    """The uncompressed bytes of a chunk (``compression`` "", "zstd" or "lz4")."""
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return zstd.decompress(bytes(data))
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(bytes(data))
    raise ValueError(f"unsupported chunk compression {compression!r}")


class McapScan:
    """Tolerant sequential reader of one MCAP file (see the module docstring).

    ``wanted``: the topics whose messages to hand on (None = all, empty = count only), each to the
    sink ``sink_for(topic, type)`` makes for it (the first CDR channel's type; None keeps
    nothing), by default a :class:`RawMessages` that keeps them.
    After :meth:`run`: :attr:`stats` per topic, :attr:`raw` (the sinks: receive times ns, CDR bytes
    unless ``sink_for`` says otherwise),
    :attr:`schemas`, :attr:`channels` (and :attr:`channel_metadata` per topic, e.g. rosbag2's
    ``offered_qos_profiles`` and ``topic_type_hash``), :attr:`metadata` records,
    :attr:`problems` (each naming the file; those that lost data also in :attr:`damage`),
    :attr:`complete` (the file was closed: data end or footer seen).
    """

    def __init__(self, path: Path, wanted: set[str] | None,
                 sink_for: SinkFactory | None = None) -> None:
        self.path = path
        self.wanted = wanted  # topics whose payload to keep (None = all)
        self.sink_for = sink_for
        self.schemas: dict[int, tuple[str, str, str]] = {}  # id -> name, encoding, text
        self.channels: dict[int, tuple[str, int, str]] = {}  # id -> topic, schema, encoding
        self.channel_metadata: dict[str, dict[str, str]] = {}  # topic -> first channel's metadata
        self.raw: dict[str, Any] = {}  # topic -> its sink (RawMessages without sink_for)
        self.by_channel: dict[int, MessageSink | None] = {}
        self.stats: dict[str, TopicStats] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.problems: list[str] = []
        self.damage: list[str] = []  # the problems that lost or spoilt data
        self.complete = False
        self.n_messages = 0

    def topic_types(self) -> dict[str, tuple[str, str]]:
        """Topic -> (message type, schema text) of every channel seen (first channel wins)."""
        out: dict[str, tuple[str, str]] = {}
        for topic, sid, _enc in self.channels.values():
            name, _e, text = self.schemas.get(sid, ("", "", ""))
            out.setdefault(topic, (normalise_type(name), text))
        return out

    def problem(self, text: str, *, damage: bool = True) -> None:
        """Note a problem (the file's path is put in front); ``damage``: data were lost or spoilt
        (also listed in :attr:`damage`)."""
        self.problems.append(f"{self.path}: {text}")
        if damage:
            self.damage.append(self.problems[-1])

    def run(self) -> None:
        """Scan the whole file; raises :class:`RecordingError` if it is not MCAP at all. The file
        is read record by record (a chunk at a time), so memory is that of the largest record,
        not of the file."""
        try:
            with self.path.open("rb") as f:
                self._scan(f, os.fstat(f.fileno()).st_size)
        except OSError as exc:
            raise RecordingError(f"cannot read: {exc.strerror or exc}", source=str(self.path)) from exc

    def _scan(self, f: BinaryIO, end: int) -> None:
        """The record loop of :meth:`run` over the open file ``f`` of ``end`` bytes."""
        magic = f.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            what = "empty file" if not magic else "does not start with the MCAP magic"
            raise RecordingError(f"not an MCAP file ({what})", source=str(self.path))
        pos = 8
        while True:
            if pos == end:
                self.problem(
                    f"truncated: file ends at byte {end} without summary/footer "
                    f"(recording was not closed); read {self.n_messages} messages"
                )
                return
            if pos + 9 > end:
                self.problem(f"truncated inside a record header at byte {pos}; "
                             f"read {self.n_messages} messages")
                return
            head = f.read(9)
            op = head[0]
            length = _u64(head, 1)
            body_start = pos + 9
            if body_start + length > end:
                self.problem(
                    f"truncated: record (opcode 0x{op:02x}) at byte {pos} needs {length} bytes, "
                    f"only {end - body_start} left; read {self.n_messages} messages"
                )
                return
            body = memoryview(f.read(length))
            if len(body) != length:  # the file shrank while it was read
                self.problem(f"truncated: record (opcode 0x{op:02x}) at byte {pos} ends early; "
                             f"read {self.n_messages} messages")
                return
            try:
                stop = self._record(op, body, pos)
            except (ValueError, IndexError, struct.error, UnicodeDecodeError) as exc:
                self.problem(f"corrupt record (opcode 0x{op:02x}) at byte {pos}: {exc}")
                stop = op in (0x01,)  # nothing sensible follows a broken header
            if stop:
                return
            pos = body_start + length

    def _record(self, op: int, body: memoryview, pos: int) -> bool:
        """Handle one record (opcode ``op``, file offset ``pos``); True when the data section ends."""
        if op == 0x02:  # footer
            self.complete = True
            return True
        if op == 0x0F:  # data end: the summary only repeats what we have seen
            self.complete = True
            return True
        if op == 0x03:
            self._schema(body)
        elif op == 0x04:
            self._channel(body)
        elif op == 0x05:
            self._message(body)
        elif op == 0x06:
            self._chunk(body, pos)
        elif op == 0x0C:
            name, o = _string(body, 0)
            self.metadata[name], _ = _string_map(body, o)
        return False

    def _schema(self, b: memoryview) -> None:
        """Schema record: id, name, encoding, definition text."""
        sid = _u16(b, 0)
        name, o = _string(b, 2)
        enc, o = _string(b, o)
        n = _u32(b, o)
        text = bytes(b[o + 4 : o + 4 + n]).decode("utf8", errors="replace")
        self.schemas[sid] = (name, enc, text)

    def _channel(self, b: memoryview) -> None:
        """Channel record: id, schema id, topic, message encoding (only CDR is kept), metadata."""
        cid = _u16(b, 0)
        sid = _u16(b, 2)
        topic, o = _string(b, 4)
        enc, o = _string(b, o)
        if cid in self.channels:
            return
        self.channels[cid] = (topic, sid, enc)
        try:
            meta, _ = _string_map(b, o)
        except (ValueError, IndexError, struct.error):
            meta = {}
            self.problem(f"topic {topic}: unreadable channel metadata")
        self.channel_metadata.setdefault(topic, meta)
        msgtype = normalise_type(self.schemas.get(sid, ("", "", ""))[0]) or "(no schema)"
        if topic not in self.stats:
            self.stats[topic] = TopicStats(topic, msgtype, serialization_format=enc)
        if enc and enc != "cdr":
            self.problem(f"topic {topic}: message encoding {enc!r} is not CDR; only counted",
                         damage=False)
        keep = (self.wanted is None or topic in self.wanted) and enc in ("cdr", "")
        if keep and topic not in self.raw:
            sink = RawMessages(topic, msgtype) if self.sink_for is None else \
                self.sink_for(topic, msgtype)
            if sink is not None:
                self.raw[topic] = sink
        self.by_channel[cid] = self.raw.get(topic) if keep else None

    def _message(self, b: memoryview) -> None:
        """Message record outside a chunk: count it, keep its payload if wanted."""
        cid = _u16(b, 0)
        log = _u64(b, 6)
        chan = self.channels.get(cid)
        if chan is None:
            self.problem(f"message on unknown channel id {cid}; skipped")
            return
        st = self.stats[chan[0]]
        st.count += 1
        if st.first_ns is None or log < st.first_ns:
            st.first_ns = log
        if st.last_ns is None or log > st.last_ns:
            st.last_ns = log
        self.n_messages += 1
        sink = self.by_channel.get(cid)
        if sink is not None:
            sink.add(log, bytes(b[22:]))

    def _chunk(self, b: memoryview, pos: int) -> None:
        """Chunk record: decompress, check the CRC, then read its records (messages inline)."""
        usize = _u64(b, 16)
        crc = _u32(b, 24)
        comp, o = _string(b, 28)
        n = _u64(b, o)
        if o + 8 + n > len(b):
            raise ValueError("chunk data runs past its record")
        try:
            data = _decompress(b[o + 8 : o + 8 + n], comp)
        except Exception as exc:  # corrupt compressed data: skip this chunk, keep going
            self.problem(f"chunk at byte {pos} cannot be decompressed ({exc}); skipped")
            return
        if len(data) != usize:
            self.problem(f"chunk at byte {pos} has {len(data)} bytes, header says {usize}; "
                         "skipped")
            return
        if crc and zlib.crc32(data) != crc:
            self.problem(f"chunk at byte {pos} fails its CRC check; skipped")
            return
        mv = memoryview(data)
        p, end = 0, len(data)
        # fast path for the common case: message records, everything else via _record
        channels, by_channel, stats = self.channels, self.by_channel, self.stats
        while p + 9 <= end:
            op = data[p]
            length = int.from_bytes(data[p + 1 : p + 9], "little")
            q = p + 9
            if q + length > end:
                self.problem(f"chunk at byte {pos}: record at offset {p} runs past the chunk")
                return
            if op == 0x05:
                cid = data[q] | (data[q + 1] << 8)
                log = int.from_bytes(data[q + 6 : q + 14], "little")
                chan = channels.get(cid)
                if chan is None:
                    self.problem(f"message on unknown channel id {cid}; skipped")
                else:
                    st = stats[chan[0]]
                    st.count += 1
                    if st.first_ns is None or log < st.first_ns:
                        st.first_ns = log
                    if st.last_ns is None or log > st.last_ns:
                        st.last_ns = log
                    self.n_messages += 1
                    sink = by_channel.get(cid)
                    if sink is not None:
                        sink.add(log, data[q + 22 : q + length])
            else:
                try:
                    self._record(op, mv[q : q + length], pos)
                except (ValueError, IndexError, UnicodeDecodeError) as exc:
                    self.problem(f"chunk at byte {pos}: corrupt record at offset {p}: {exc}")
                    return
            p = q + length


def scan_mcap(path: Path, wanted: set[str] | None,
              sink_for: SinkFactory | None = None) -> McapScan:
    """Scan one MCAP file (see :class:`McapScan`); raises :class:`RecordingError` if it cannot be
    opened or is not MCAP."""
    scan = McapScan(path, wanted, sink_for)
    scan.run()
    return scan
