"""The MCAP record layer (rig/log/records.py): every record it packs is what the mcap library
parses, and its ``read_*`` decoders give the fields back."""

from __future__ import annotations

import io
import zlib
from typing import Any

import mcap.records as lib
import pytest
from mcap.stream_reader import StreamReader

from rig.log import records as r


def _body(record: bytes) -> r.Cursor:
    opcode, length = r.PREFIX.unpack_from(record)
    assert r.PREFIX_SIZE + length == len(record), r.op_name(opcode)
    return r.Cursor(record, r.PREFIX_SIZE)


def _parse(*records: bytes) -> list[Any]:
    """The records as the mcap library's stream reader sees them (with CRC checks)."""
    stream = io.BytesIO(r.MAGIC + b"".join(records) + r.MAGIC)
    return list(StreamReader(stream, emit_chunks=True, validate_crcs=True).records)


def test_each_record_matches_the_mcap_library() -> None:
    chunk_records = r.pack_message(3, 7, 11, 12, b'{"a":1}')
    chunk = r.pack_chunk_head(11, 11, len(chunk_records), zlib.crc32(chunk_records), "", len(chunk_records))
    index_entries = r.U64.pack(11) + r.U64.pack(0)
    chunk_index = r.ChunkIndex(11, 11, 123, 456, {3: 789}, 31, "zstd", 40, 50)
    attachment_index = r.AttachmentIndex(8, 99, 5, 6, 3, "rig.yaml", "application/yaml")
    stats = r.Statistics(10, 1, 2, 3, 4, 5, 100, 200, {2: 4, 1: 6})
    records = [
        r.pack_header("rig", "hil-rig x"),
        r.pack_schema(1, "rig.CanFrame", "jsonschema", b"{}"),
        r.pack_channel(3, 1, "/can/rx", "json", {"direction": "rx"}),
        r.pack_message(3, 7, 11, 12, b"hello"),
        chunk + chunk_records,
        r.pack_message_index_head(3, len(index_entries)) + index_entries,
        r.pack_attachment(5, 6, "rig.yaml", "application/yaml", b"a: 1"),
        r.pack_metadata("run", {"id": "r-1", "who": "ci"}),
        r.pack_data_end(),
        r.pack_chunk_index(chunk_index),
        r.pack_attachment_index(attachment_index),
        r.pack_metadata_index(77, 88, "run"),
        r.pack_statistics(stats),
        r.pack_summary_offset(r.OP_SCHEMA, 1000, 64),
    ]
    footer = r.pack_footer(1000, 2000, b"SUMMARY")
    parsed = _parse(*records, footer)
    assert [type(p).__name__ for p in parsed] == [
        "Header", "Schema", "Channel", "Message", "Chunk", "MessageIndex", "Attachment",
        "Metadata", "DataEnd", "ChunkIndex", "AttachmentIndex", "MetadataIndex", "Statistics",
        "SummaryOffset", "Footer",
    ]  # fmt: skip
    header, schema, channel, message, chunk_rec, mindex, attachment, metadata = parsed[:8]
    assert (header.profile, header.library) == ("rig", "hil-rig x")
    assert (schema.id, schema.name, schema.encoding, schema.data) == (1, "rig.CanFrame", "jsonschema", b"{}")
    assert (channel.id, channel.schema_id, channel.topic, channel.message_encoding, channel.metadata) == (
        3, 1, "/can/rx", "json", {"direction": "rx"},
    )  # fmt: skip
    assert (message.channel_id, message.sequence, message.log_time, message.publish_time, message.data) == (
        3, 7, 11, 12, b"hello",
    )  # fmt: skip
    assert (chunk_rec.message_start_time, chunk_rec.uncompressed_size, chunk_rec.data) == (
        11, len(chunk_records), chunk_records,
    )  # fmt: skip
    assert (mindex.channel_id, mindex.records) == (3, [(11, 0)])
    assert (attachment.log_time, attachment.create_time, attachment.name, attachment.data) == (
        5, 6, "rig.yaml", b"a: 1",
    )  # fmt: skip
    assert (metadata.name, metadata.metadata) == ("run", {"id": "r-1", "who": "ci"})
    data_end, cindex, aindex, mdindex, statistics, offset, lib_footer = parsed[8:]
    assert data_end.data_section_crc == 0
    assert cindex == lib.ChunkIndex(
        message_start_time=11, message_end_time=11, chunk_start_offset=123, chunk_length=456,
        message_index_offsets={3: 789}, message_index_length=31, compression="zstd",
        compressed_size=40, uncompressed_size=50,
    )  # fmt: skip
    assert aindex == lib.AttachmentIndex(8, 99, 5, 6, 3, "rig.yaml", "application/yaml")
    assert (mdindex.offset, mdindex.length, mdindex.name) == (77, 88, "run")
    assert statistics.channel_message_counts == {1: 6, 2: 4}
    assert (statistics.message_count, statistics.chunk_count, statistics.message_end_time) == (10, 5, 200)
    assert (offset.group_opcode, offset.group_start, offset.group_length) == (r.OP_SCHEMA, 1000, 64)
    assert (lib_footer.summary_start, lib_footer.summary_offset_start) == (1000, 2000)
    assert lib_footer.summary_crc == zlib.crc32(footer[:-4], zlib.crc32(b"SUMMARY"))


def test_read_functions_invert_the_pack_functions() -> None:
    assert r.read_header(_body(r.pack_header("p", "l"))) == r.Header("p", "l")
    assert r.read_schema(_body(r.pack_schema(2, "n", "e", b"\x00\x01"))) == r.Schema(2, "n", "e", b"\x00\x01")
    assert r.read_channel(_body(r.pack_channel(4, 2, "/t", "json", {"k": "v"}))) == r.Channel(
        4, 2, "/t", "json", {"k": "v"}
    )
    cur = _body(r.pack_chunk_head(1, 2, 3, 4, "lz4", 0))
    assert r.read_chunk_head(cur) == r.ChunkHead(1, 2, 3, 4, "lz4", 0)
    index = r.ChunkIndex(1, 2, 3, 4, {1: 10, 2: 20}, 5, "", 6, 7)
    assert r.read_chunk_index(_body(r.pack_chunk_index(index))) == index
    rec = r.pack_attachment(5, 6, "a.dbc", "text/x-dbc", b"BU_: X")
    assert r.read_attachment(_body(rec)) == r.Attachment(
        5, 6, "a.dbc", "text/x-dbc", b"BU_: X", int.from_bytes(rec[-4:], "little"), True
    )
    assert r.read_attachment_head(_body(rec), 100, len(rec)) == r.AttachmentIndex(
        100, len(rec), 5, 6, 6, "a.dbc", "text/x-dbc"
    )
    damaged = rec[:-6] + b"?" + rec[-5:]  # one data byte changed: the CRC no longer fits
    assert r.read_attachment(_body(damaged)).crc_ok is False
    aindex = r.AttachmentIndex(1, 2, 3, 4, 5, "n", "m")
    assert r.read_attachment_index(_body(r.pack_attachment_index(aindex))) == aindex
    assert r.read_metadata(_body(r.pack_metadata("m", {"a": "b"}))) == r.Metadata("m", {"a": "b"})
    assert r.read_metadata_index(_body(r.pack_metadata_index(1, 2, "m"))) == r.MetadataIndex(1, 2, "m")
    stats = r.Statistics(1, 2, 3, 4, 5, 6, 7, 8, {1: 9})
    assert r.read_statistics(_body(r.pack_statistics(stats))) == stats
    footer = r.pack_footer(10, 20, b"xyz")
    assert r.read_footer(footer) == r.Footer(10, 20, r.summary_crc(b"xyz", footer))
    assert r.read_footer(r.pack_data_end() + bytes(20)) is None


def test_short_bodies_raise_short() -> None:
    rec = r.pack_channel(4, 2, "/topic", "json", {"k": "v"})
    for cut in range(r.PREFIX_SIZE, len(rec)):
        with pytest.raises(r.Short):
            r.read_channel(r.Cursor(rec[:cut], r.PREFIX_SIZE))
    assert r.op_name(r.OP_CHUNK_INDEX) == "ChunkIndex" and r.op_name(0x42) == "opcode 0x42"
