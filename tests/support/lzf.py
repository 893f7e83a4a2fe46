"""An LZF compressor (the format of PCL's binary_compressed PCD files), to make test files:
greedy matches of 3 or more bytes found through a table of the last position of each 3-byte
string, literals in runs of up to 32."""

from __future__ import annotations

_MAX_OFFSET = 1 << 13
_MAX_MATCH = 264  # 7 + 255 + 2


def compress(data: bytes) -> bytes:
    out = bytearray()
    literals = bytearray()
    last: dict[bytes, int] = {}

    def flush() -> None:
        for start in range(0, len(literals), 32):
            run = literals[start : start + 32]
            out.append(len(run) - 1)
            out.extend(run)
        literals.clear()

    i = 0
    while i < len(data):
        key = data[i : i + 3]
        candidate = last.get(key) if len(key) == 3 else None
        last[key] = i
        if candidate is not None and 0 < i - candidate <= _MAX_OFFSET:
            length = 3
            while (
                i + length < len(data)
                and length < _MAX_MATCH
                and data[candidate + length] == data[i + length]
            ):
                length += 1
            flush()
            offset = i - candidate - 1
            stored = length - 2
            if stored < 7:
                out.append((stored << 5) | (offset >> 8))
            else:
                out.append((7 << 5) | (offset >> 8))
                out.append(stored - 7)
            out.append(offset & 0xFF)
            i += length
        else:
            literals.append(data[i])
            i += 1
    flush()
    return bytes(out)
