"""Chunk compression of MCAP files: which compressions this reader decodes, and decoding them.

Damaged compressed data raises :class:`DecompressError` (the callers record it as a corrupt
chunk); the zstd and lz4 libraries' own error types are caught here and nowhere else.
"""

from __future__ import annotations

#: chunk compressions this reader decodes ("" is none)
COMPRESSIONS: tuple[str, ...] = ("", "lz4", "zstd")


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
        The chunk's records.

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
    if compression == "zstd":
        import zstandard

        try:
            if partial:
                return zstandard.ZstdDecompressor().decompressobj().decompress(bytes(data))
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=max(size, 1))
        except zstandard.ZstdError as exc:
            raise DecompressError(str(exc)) from None
    if compression == "lz4":
        import lz4.frame

        try:
            if partial:
                return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data))
            return lz4.frame.decompress(bytes(data))
        except RuntimeError as exc:  # lz4.frame's only error type for bad frames
            raise DecompressError(str(exc)) from None
    raise ValueError(unsupported_compression(compression))
