"""Chunk compression of MCAP files: which compressions this reader decodes, and decoding them.

Damaged compressed data raises :class:`DecompressError` (the callers record it as a corrupt
chunk); the zstd and lz4 libraries' own error types are caught here and nowhere else.
"""

from __future__ import annotations

#: chunk compressions this reader decodes ("" is none)
COMPRESSIONS: tuple[str, ...] = ("", "lz4", "zstd")

#: the least bytes decompressed in one piece [byte] (pieces grow with the compressed size)
_PIECE = 1 << 20


class DecompressError(ValueError):
    """Compressed chunk data that does not decode (damaged data, not a bug)."""


def unsupported_compression(compression: str) -> str | None:
    """Whether this reader decodes a chunk compression.

    Parameters
    ----------
    compression : a chunk's compression field.

    Returns
    -------
    str or None
        None if it is one of :data:`COMPRESSIONS`, else "unsupported compression 'x'
        (supported: none, lz4, zstd)".
    """
    if compression in COMPRESSIONS:
        return None
    return f"unsupported compression {compression!r} (supported: none, lz4, zstd)"


def decompress(compression: str, data: bytes | memoryview, size: int, partial: bool = False) -> bytes:
    """Decompress a chunk's records.

    Parameters
    ----------
    compression : the chunk's compression: ``""`` (none), ``"lz4"`` or ``"zstd"``.
    data : the compressed records.
    size : the uncompressed size the chunk header gives [bytes].
    partial : the data is cut short (end of a truncated file): return what decodes.

    Returns
    -------
    bytes
        The chunk's records. Never more than ``size + 1`` bytes are decompressed (a longer
        result means ``size`` is wrong, which the caller reports), and memory is allocated
        as the data decodes, not from the claimed size.

    Raises
    ------
    DecompressError
        The data does not decode (damaged).
    ValueError
        ``compression`` is not one of :data:`COMPRESSIONS` (callers check
        :func:`unsupported_compression` first and say which file and chunk).
    """
    if compression == "":
        return bytes(data)
    try:
        if compression == "zstd":
            return _zstd(data, size, partial)
        if compression == "lz4":
            return _lz4(data, size, partial)
    except MemoryError:
        # a damaged frame header can claim any size: say so instead of "()"
        raise DecompressError(f"its data claims more memory than is available (chunk header: {size} bytes "
                              f"uncompressed)") from None
    raise ValueError(unsupported_compression(compression))


def _pieces(size: int, compressed: int) -> int:
    # never allocate from a claimed size at once: a damaged header may claim exabytes
    return min(size + 1, max(_PIECE, 64 * compressed))


def _zstd(data: bytes | memoryview, size: int, partial: bool) -> bytes:
    import zstandard

    parts: list[bytes] = []
    total = 0
    try:
        # read at most size + 1 bytes: one more than claimed is enough to say the size is wrong,
        # and the memory used stays within what the chunk header claims (or _PIECE)
        reader = zstandard.ZstdDecompressor().stream_reader(bytes(data) if partial else data, read_across_frames=True)
        while total <= size:
            part = reader.read(_pieces(size - total, len(data)))
            if not part:
                break
            parts.append(part)
            total += len(part)
    except zstandard.ZstdError as exc:
        if not partial:
            raise DecompressError(str(exc) or type(exc).__name__) from None
    return parts[0] if len(parts) == 1 else b"".join(parts)


def _lz4(data: bytes | memoryview, size: int, partial: bool) -> bytes:
    import lz4.frame

    parts: list[bytes] = []
    total = 0
    decoder = lz4.frame.LZ4FrameDecompressor()
    try:
        part = decoder.decompress(bytes(data), max_length=_pieces(size, len(data)))
        while True:
            parts.append(part)
            total += len(part)
            if decoder.eof or total > size or not part:
                break
            part = decoder.decompress(b"", max_length=_pieces(size - total, len(data)))
    except RuntimeError as exc:  # lz4.frame's only error type for bad frames
        if not partial:
            raise DecompressError(str(exc) or type(exc).__name__) from None
    if not decoder.eof and not partial and total <= size:
        raise DecompressError("the lz4 frame ends early")
    return parts[0] if len(parts) == 1 else b"".join(parts)


#: the first bytes of a zstd frame (RFC 8878), e.g. of a file-compressed bag split (``.mcap.zstd``)
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


def decompress_zstd_file(data: bytes | memoryview) -> bytes:
    """The content of a zstd-compressed file (one or more frames, sizes not required in the
    frame headers), such as a split of a bag recorded with ``--compression-mode file``.

    Parameters
    ----------
    data : the compressed file's bytes.

    Returns
    -------
    bytes

    Raises
    ------
    DecompressError
        The data is not zstd or is damaged.
    """
    import zstandard

    parts: list[bytes] = []
    rest = bytes(data)
    try:
        while rest:
            frame = zstandard.ZstdDecompressor().decompressobj()
            parts.append(frame.decompress(rest))
            if not frame.eof:
                raise DecompressError("the zstd data ends inside a frame (the file is cut short)")
            rest = frame.unused_data
    except zstandard.ZstdError as exc:
        raise DecompressError(str(exc) or type(exc).__name__) from None
    return b"".join(parts)
