"""Helpers for tests that damage one MCAP record of each kind (no recording of their own)."""

from __future__ import annotations

import struct

# MCAP record kinds by opcode (MCAP spec)
MCAP_RECORD_KINDS = {0x01: "Header", 0x0C: "Metadata", 0x06: "Chunk", 0x07: "MessageIndex",
                     0x0F: "DataEnd", 0x03: "Schema", 0x04: "Channel", 0x0B: "Statistics",
                     0x08: "ChunkIndex", 0x0D: "MetadataIndex", 0x0E: "SummaryOffset",
                     0x02: "Footer"}


def mcap_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, offset, content length) of every top-level record between the two magics."""
    out, pos = [], 8
    while pos < len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((op, pos, length))
        pos += 9 + length
    return out
