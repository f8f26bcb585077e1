"""What a sound file's header declares about its sample data, read without libsndfile.

libsndfile shortens a data chunk that runs past the end of the file to the bytes present, so a
WAV, RF64, W64, AIFF, SVX, AU, CAF, NIST or AVR file cut in half reads as a valid file of half
the length, and an Ogg stream cut anywhere reads up to its last whole page. These parsers read
the sizes the header declares (and walk the Ogg pages), so that
:func:`sslviz.sources.wav.open_wav` can tell a cut file from a short one. FLAC declares its
length in STREAMINFO, which libsndfile keeps: a cut FLAC is caught by counting the decoded
frames (:func:`sslviz.sources.wav.read_blocks`). For MAT4, VOC and WVE, libsndfile's own log
says so (:func:`log_says_truncated`). IRCAM, PAF, PVF and MPC2K headers declare no length, so
a cut there cannot be told from a short file; MAT5 and XI are not parsed.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from typing import BinaryIO

# Sony Wave64 GUIDs (the first four bytes of each spell the RIFF chunk id).
W64_RIFF = bytes.fromhex("726966662e91cf11a5d628db04c10000")
W64_DATA = bytes.fromhex("64617461f3acd3118cd100c04f8edb8a")
UNKNOWN32 = 0xFFFFFFFF  # a 32-bit size left open by a streaming writer (or deferred to ds64)


@dataclass(frozen=True)
class DataRegion:
    """The sample data: from byte ``offset``, ``declared`` bytes long by the header (None: left
    unknown, the data runs to the end of the file), ``present`` bytes there up to the end."""

    container: str  # RIFF, RIFX, RF64, W64, AIFF, SVX, AU, CAF, NIST, AVR
    offset: int
    declared: int | None
    present: int
    endian: str = "LITTLE"  # of plain samples (as libsndfile's RAW format names it)

    @property
    def truncated(self) -> bool:
        return self.declared is not None and self.present < self.declared


def data_region(f: BinaryIO, file_size: int) -> DataRegion | None:
    """The data region of a file in one of the containers above, or None (another container,
    or a header too damaged to find it: libsndfile then has refused the file already)."""
    head = f.read(16)
    parse = None
    if head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] == b"WAVE":
        parse = _riff
    elif head == W64_RIFF:
        parse = _w64
    elif head[:4] == b"FORM" and head[8:12] in (b"AIFF", b"AIFC", b"8SVX", b"16SV"):
        parse = _iff
    elif head[:4] in (b".snd", b"dns."):
        parse = _au
    elif head[:8] == b"NIST_1A\n":
        parse = _nist
    elif head[:4] == b"caff":
        parse = _caf
    elif head[:4] == b"2BIT":
        parse = _avr
    if parse is None:
        return None
    found = parse(f, head, file_size)
    if found is None:
        return None
    container, offset, declared = found
    endian = "BIG" if head[:4] in (b"RIFX", b".snd") else "LITTLE"  # AIFF: by its compression
    return DataRegion(container, offset, declared, max(file_size - offset, 0), endian)


def _riff(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    container = head[:4].decode()
    endian = ">" if container == "RIFX" else "<"
    ds64_data: int | None = None
    f.seek(12)
    while True:
        chunk = f.read(8)
        if len(chunk) < 8:
            return None
        chunk_id, size = chunk[:4], struct.unpack(endian + "I", chunk[4:])[0]
        if chunk_id == b"ds64" and size >= 16:
            ds64_data = struct.unpack("<Q", f.read(16)[8:])[0]  # riff size, then data size
            f.seek(size - 16, 1)
            continue
        if chunk_id == b"data":
            if size == UNKNOWN32:
                size = ds64_data  # RF64: the size is in ds64; plain RIFF: left open
            offset = f.tell()
            if size == 0 and _chunks_to_the_end(f, endian, offset, file_size):
                return container, file_size, 0  # truly empty, with metadata after it
            return container, offset, size
        f.seek(size + (size & 1), 1)


def _chunks_to_the_end(f: BinaryIO, endian: str, pos: int, file_size: int) -> bool:
    """Whether the bytes from ``pos`` are RIFF chunks (ASCII ids) that end with the file."""
    while pos < file_size:
        f.seek(pos)
        chunk = f.read(8)
        if len(chunk) < 8 or not all(32 <= c < 127 for c in chunk[:4]):
            return False
        size = struct.unpack(endian + "I", chunk[4:])[0]
        pos += 8 + size + (size & 1)
    return pos in (file_size, file_size + 1)  # the last pad byte may be missing


def _w64(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    pos = 40  # riff GUID, 64-bit size, wave GUID
    while True:
        f.seek(pos)
        chunk = f.read(24)
        if len(chunk) < 24:
            return None
        size = struct.unpack("<Q", chunk[16:])[0]  # this chunk's header included
        if chunk[:16] == W64_DATA:
            return "W64", pos + 24, max(size - 24, 0)
        if size < 24:
            return None
        pos += (size + 7) & ~7


def _iff(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    f.seek(12)
    while True:
        chunk = f.read(8)
        if len(chunk) < 8:
            return None
        chunk_id, size = chunk[:4], struct.unpack(">I", chunk[4:])[0]
        if chunk_id == b"BODY":  # Amiga 8SVX / 16SV
            return "SVX", f.tell(), size
        if chunk_id == b"SSND":
            fields = f.read(8)
            if len(fields) < 8:
                return None
            skip = struct.unpack(">I", fields[:4])[0]  # offset of the first sample frame
            return "AIFF", f.tell() + skip, max(size - 8 - skip, 0)
        f.seek(size + (size & 1), 1)


def _au(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    endian = ">" if head[:4] == b".snd" else "<"
    offset, size = struct.unpack(endian + "II", head[4:12])
    return "AU", offset, None if size == UNKNOWN32 else size


def _nist(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    f.seek(0)
    lines = f.read(1024).split(b"\n")
    try:
        header_bytes = int(lines[1])
        fields = {p[0]: p[2] for p in (line.split() for line in lines[2:]) if len(p) == 3}
        declared = int(fields[b"sample_count"]) * int(fields[b"channel_count"])
        declared *= int(fields[b"sample_n_bytes"])
    except (IndexError, KeyError, ValueError):
        return None
    return "NIST", header_bytes, declared


def _caf(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    pos = 8  # 'caff', version, flags
    while True:
        f.seek(pos)
        chunk = f.read(12)
        if len(chunk) < 12:
            return None
        size = struct.unpack(">q", chunk[4:])[0]
        if chunk[:4] == b"data":  # an edit count, then the samples; -1: to the end of file
            return "CAF", pos + 16, None if size == -1 else max(size - 4, 0)
        if size < 0:
            return None
        pos += 12 + size


def _avr(f: BinaryIO, head: bytes, file_size: int) -> tuple[str, int, int | None] | None:
    f.seek(12)
    fields = f.read(18)  # mono/stereo, bits, signed, loop, midi, rate, frames
    if len(fields) < 18:
        return None
    stereo, bits = struct.unpack(">hh", fields[:4])
    frames = struct.unpack(">I", fields[14:18])[0]
    return "AVR", 128, frames * (2 if stereo else 1) * max(bits // 8, 1)


def ogg_cut_at(f: BinaryIO, file_size: int) -> int | None:
    """The byte at which an Ogg file stops while a logical stream is still open (no
    end-of-stream page: a cut or corrupt file), or None if every stream ends properly."""
    open_streams: set[int] = set()
    pos = 0
    while pos < file_size:
        f.seek(pos)
        page = f.read(27)
        if len(page) < 27 or page[:4] != b"OggS":
            break
        lacing = f.read(page[26])
        end = pos + 27 + len(lacing) + sum(lacing)
        if len(lacing) < page[26] or end > file_size:
            break
        flags, serial = page[5], struct.unpack("<I", page[14:18])[0]
        if flags & 0x02:  # beginning of stream
            open_streams.add(serial)
        if flags & 0x04:  # end of stream
            open_streams.discard(serial)
        pos = end
    return pos if open_streams or pos == 0 else None


def log_says_truncated(log: str) -> str | None:
    """The line of libsndfile's header log (``sf.info(...).extra_info``) that says the file is
    cut, for the readers that check it themselves (MAT4, VOC, WVE), or None."""
    for line in log.splitlines():
        shorter = re.search(r"length (\d+) should be (\d+)", line)
        if "truncated" in line.lower() or (shorter and int(shorter[2]) < int(shorter[1])):
            return " ".join(line.strip(" *").split())
    return None
