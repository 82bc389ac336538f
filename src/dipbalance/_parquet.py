"""A minimal Parquet writer for the trial time series (standard library only).

Writes one row group of required FLOAT/DOUBLE columns, one data page per
column, BYTE_STREAM_SPLIT encoding and GZIP compression, plus key-value
metadata: the subset of the Parquet format (apache/parquet-format,
``parquet.thrift``; metadata in the Thrift compact protocol) that a trial file
needs. It exists so that a trial job does not import pyarrow and numpy, whose
imports are most of the job's start-up; everything is read back with pyarrow.
The tests check the files with pyarrow, value for value.
"""

from __future__ import annotations

import zlib
from typing import BinaryIO, Mapping, Sequence

__all__ = ["write_columns", "PHYSICAL_TYPES"]

MAGIC = b"PAR1"
#: Parquet physical type code and item size of the supported column types.
PHYSICAL_TYPES = {"float": (4, 4), "double": (5, 8)}
_BYTE_STREAM_SPLIT, _RLE, _GZIP, _DATA_PAGE, _REQUIRED = 9, 3, 2, 0, 0
# Thrift compact protocol type codes
_CT = {"i32": 5, "i64": 6, "bin": 8, "list_i32": 9, "list_bin": 9, "list_struct": 9, "struct": 12}
_ELEM = {"list_i32": 5, "list_bin": 8, "list_struct": 12}


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b, n = n & 0x7F, n >> 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _zigzag(n: int) -> int:
    return (n << 1) ^ (n >> 63)


def _struct(fields) -> bytes:
    """Compact-protocol encoding of a struct given as ``[(field id, kind, value), ...]``
    with increasing field ids; ``None`` values are left out."""
    out, last = bytearray(), 0
    for fid, kind, value in fields:
        if value is None:
            continue
        delta = fid - last
        if not 0 < delta <= 15:
            raise ValueError(f"field ids must increase by 1..15, got {last} -> {fid}")
        out.append((delta << 4) | _CT[kind])
        last = fid
        if kind in ("i32", "i64"):
            out += _varint(_zigzag(int(value)))
        elif kind == "bin":
            out += _varint(len(value)) + bytes(value)
        elif kind == "struct":
            out += _struct(value)
        else:
            size, etype = len(value), _ELEM[kind]
            out += bytes([(size << 4) | etype]) if size < 15 else bytes([0xF0 | etype]) + _varint(size)
            for e in value:
                if kind == "list_i32":
                    out += _varint(_zigzag(int(e)))
                elif kind == "list_bin":
                    out += _varint(len(e)) + bytes(e)
                else:
                    out += _struct(e)
    out.append(0)
    return bytes(out)


def _byte_stream_split(data, itemsize: int) -> bytes:
    """BYTE_STREAM_SPLIT: byte ``i`` of every value, for ``i = 0 .. itemsize-1``, one stream after another."""
    b = bytes(memoryview(data).cast("B"))
    return b"".join([b[i::itemsize] for i in range(itemsize)])


def _gzip(data: bytes) -> bytes:
    # run-length matching only: about 3x faster than the default deflate search at the same
    # ratio on byte-split floats (the exponent streams compress, the low mantissa bytes do not)
    c = zlib.compressobj(1, zlib.DEFLATED, 31, 8, zlib.Z_RLE)
    return c.compress(data) + c.flush()


def write_columns(f: BinaryIO, columns: Sequence[tuple[str, str, bytes]], num_rows: int,
                  metadata: Mapping[str, str] | None = None, created_by: str = "dipbalance") -> None:
    """Write a Parquet file to the binary stream ``f``.

    Parameters
    ----------
    columns : sequence of (name, type, data)
        ``type`` is ``"float"`` or ``"double"``; ``data`` holds ``num_rows``
        little-endian values of that type (any bytes-like object).
    num_rows : int
        Rows of every column; 0 writes the schema and no row group.
    metadata : mapping of str to str, optional
        File key-value metadata (pyarrow shows it as the schema's metadata).
    """
    schema = [[(4, "bin", b"schema"), (5, "i32", len(columns))]]
    chunks, total = [], 0
    pos = len(MAGIC)
    f.write(MAGIC)
    for name, kind, data in columns:
        if kind not in PHYSICAL_TYPES:
            raise ValueError(f"column {name!r}: type {kind!r} is not one of {sorted(PHYSICAL_TYPES)}")
        ptype, size = PHYSICAL_TYPES[kind]
        if len(memoryview(data).cast("B")) != num_rows * size:
            raise ValueError(f"column {name!r}: {len(memoryview(data).cast('B'))} bytes, "
                             f"expected {num_rows} x {size}")
        schema.append([(1, "i32", ptype), (3, "i32", _REQUIRED), (4, "bin", name.encode())])
        if num_rows == 0:
            continue
        raw = _byte_stream_split(data, size)
        page = _gzip(raw)
        header = _struct([(1, "i32", _DATA_PAGE), (2, "i32", len(raw)), (3, "i32", len(page)),
                          (5, "struct", [(1, "i32", num_rows), (2, "i32", _BYTE_STREAM_SPLIT),
                                         (3, "i32", _RLE), (4, "i32", _RLE)])])
        f.write(header)
        f.write(page)
        meta = [(1, "i32", ptype), (2, "list_i32", [_BYTE_STREAM_SPLIT]), (3, "list_bin", [name.encode()]),
                (4, "i32", _GZIP), (5, "i64", num_rows), (6, "i64", len(header) + len(raw)),
                (7, "i64", len(header) + len(page)), (9, "i64", pos)]
        chunks.append([(2, "i64", pos), (3, "struct", meta)])
        total += len(header) + len(raw)
        pos += len(header) + len(page)
    row_groups = [[(1, "list_struct", chunks), (2, "i64", total), (3, "i64", num_rows)]] if num_rows else []
    kv = [[(1, "bin", str(k).encode()), (2, "bin", str(v).encode())] for k, v in (metadata or {}).items()]
    footer = _struct([(1, "i32", 1), (2, "list_struct", schema), (3, "i64", num_rows),
                      (4, "list_struct", row_groups), (5, "list_struct", kv or None),
                      (6, "bin", created_by.encode())])
    f.write(footer)
    f.write(len(footer).to_bytes(4, "little"))
    f.write(MAGIC)
