"""PNG files, read and written faster than libpng does: the decoder with
libdeflate's inflate (or zlib-ng's; both through imagecodecs) and the compiled
unfiltering of :func:`drivable.kernels.png_unfilter`; the encoder with the sub
filter and libdeflate's or zlib-ng's fast levels.

Reading a frame's colour and depth PNGs costs more than labelling them, and
most of a PNG decode is the inflate: libdeflate inflates the same stream in
about half of zlib's time (libpng's, in imagecodecs' ``png_decode`` and in
OpenCV), zlib-ng in about two thirds of it.  :func:`decode_png` reads what
RGB-D recordings hold: 8 or 16 bits per sample, grey, grey and alpha, RGB or
RGBA, not interlaced, no transparency chunk.  For any other PNG, a damaged
one, or where numba (or its compiled unfiltering) or both inflaters are
missing, it returns None, and libpng or OpenCV decides
(:func:`decode_image_bytes`, which the dataset readers and the bag readers
call, falls back in that order).  The pixels are libpng's (the tests compare
them, filter type by filter type).

:func:`encode_png` writes the same kinds of images in about half of OpenCV's
time, into files a tenth smaller than OpenCV's default ones (a GMRPD frame's
colour and depth): every row filtered by its left neighbour (PNG's sub
filter, one numpy subtraction), compressed as ``ENCODE_LEVELS`` says.
"""

from __future__ import annotations

import struct
import sys
import zlib

import cv2
import numpy as np

from .kernels import png_unfilter, png_unfilter_compiled

try:
    import imagecodecs as _codecs
except ImportError:  # pragma: no cover - OpenCV decodes everything alone
    _codecs = None


def _available(codec: str):
    """imagecodecs' ``<codec>_decode`` where this build has the codec, else None."""
    return getattr(_codecs, f"{codec}_decode", None) if getattr(getattr(_codecs, codec.upper(), None), "available", False) else None


_inflate = _available("deflate") or _available("zlibng")
"""libdeflate (the whole stream at once, into a buffer of the known size), or zlib-ng."""
_deflate = _codecs.deflate_encode if _available("deflate") is not None else None
_zlibng_deflate = _codecs.zlibng_encode if _available("zlibng") is not None else None

__all__ = ["decode_png", "decode_image_bytes", "encode_png", "PNG_SIGNATURE"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}
"""Samples per pixel of the colour types read here: grey, RGB, grey + alpha, RGBA."""
_COLOUR_TYPE = {n: kind for kind, n in _CHANNELS.items()}
_KNOWN_CRITICAL = (b"IHDR", b"PLTE", b"IDAT", b"IEND")
MAX_BYTES = 1 << 31
"""The largest inflated image read here (2 GiB); larger ones are left to libpng."""


def _chunks(data: memoryview) -> tuple[tuple[int, ...], list[memoryview]] | None:
    """IHDR's seven fields and the IDAT chunks' bodies, or None where the file is
    not one this module reads (no IEND, a damaged IHDR, a transparency chunk, an
    unknown critical chunk): libpng then reports or reads it."""
    if bytes(data[:8]) != PNG_SIGNATURE:
        return None
    header: tuple[int, ...] | None = None
    idat: list[memoryview] = []
    pos = 8
    while pos + 12 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 12 + length
        if end > len(data) or (header is None) != (kind == b"IHDR"):
            return None
        if kind == b"IHDR":
            crc = struct.unpack_from(">I", data, end - 4)[0]
            if length != 13 or zlib.crc32(data[pos + 4:end - 4]) != crc:
                return None
            header = struct.unpack_from(">IIBBBBB", data, pos + 8)
        elif kind == b"IDAT":
            idat.append(data[pos + 8:end - 4])
        elif kind == b"IEND":
            return header, idat
        elif kind == b"tRNS" or (kind[0] < 97 and kind not in _KNOWN_CRITICAL):  # (an upper-case first letter: critical)
            return None
        pos = end
    return None


def decode_png(data: bytes | np.ndarray) -> np.ndarray | None:
    """The image of a PNG file's bytes, as libpng decodes it: (H, W) or (H, W, C)
    uint8 or native-order uint16, channels in the file's order (RGB, RGBA); None
    where this decoder does not read the file (see the module's note).

    Examples
    --------
    >>> import imagecodecs
    >>> depth = (np.arange(12, dtype=np.uint16) * 700).reshape(3, 4)
    >>> image = decode_png(imagecodecs.png_encode(depth))
    >>> image is None or bool((image == depth).all())
    True
    """
    if _inflate is None or not png_unfilter_compiled():
        return None
    found = _chunks(memoryview(np.ascontiguousarray(data) if isinstance(data, np.ndarray) else data).cast("B"))
    if found is None:
        return None
    (width, height, bits, colour, compression, filtering, interlace), idat = found
    if bits not in (8, 16) or colour not in _CHANNELS or compression or filtering or interlace or not width or not height:
        return None
    channels = _CHANNELS[colour]
    bpp = channels * bits // 8
    size = height * (1 + width * bpp)
    if size > MAX_BYTES:
        return None
    raw = np.empty(size, np.uint8)
    try:
        inflated = _inflate(b"".join(idat), out=raw)
    except Exception:  # (a damaged or short stream: libpng's verdict names it)
        return None
    if len(inflated) != size:
        return None
    image, bad_row = png_unfilter(raw.reshape(height, -1), bpp)
    if bad_row >= 0:
        return None
    if bits == 16:
        image = image.view(">u2")
        if sys.byteorder == "little":
            image = image.byteswap(inplace=True).view(np.uint16)
    return image.reshape((height, width) if channels == 1 else (height, width, channels))


def decode_image_bytes(data: np.ndarray) -> np.ndarray | None:
    """The image of a file's bytes (uint8), colour channels in RGB(A) order: a PNG
    by :func:`decode_png` or else libpng (imagecodecs' ``png_decode``), anything
    else and a damaged PNG by OpenCV (its BGR(A) turned round); None where OpenCV
    cannot read it either."""
    if data[:8].tobytes() == PNG_SIGNATURE:
        image = decode_png(data)
        if image is not None:
            return image
        if _codecs is not None:
            try:
                return _codecs.png_decode(data)
            except Exception:  # a damaged PNG: OpenCV's verdict (None) follows
                pass
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if image is not None and image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA if image.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    return image


ENCODE_LEVELS = {"libdeflate": 1, "zlib-ng": 2}
"""The compression level of each deflater in :func:`encode_png`: libdeflate's 1
for colour and 16-bit images (GMRPD frames a tenth smaller than OpenCV's default
PNGs in half the time; each level above costs more time than it saves bytes),
zlib-ng's 2 for one byte per pixel (labels, masks, normalised depth: long runs,
which zlib-ng's matcher takes in a tenth (labels) to nine tenths (8-bit depth)
of libdeflate's time, into files as small)."""


def _compressed(filtered: np.ndarray, bpp: int) -> bytes | None:
    """The zlib stream of the filtered rows, by the deflater that suits them; None without either."""
    if _zlibng_deflate is not None and (bpp == 1 or _deflate is None):
        return _zlibng_deflate(filtered, level=ENCODE_LEVELS["zlib-ng"])
    return None if _deflate is None else _deflate(filtered, level=ENCODE_LEVELS["libdeflate"])


def _chunk(kind: bytes, body: bytes | np.ndarray) -> bytes:
    return b"".join((struct.pack(">I4s", len(body), kind), body, struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))))


def encode_png(image: np.ndarray) -> bytes | None:
    """A PNG file's bytes for an (H, W) or (H, W, C) uint8 or uint16 image, C of
    1 to 4 (grey, grey and alpha, RGB, RGBA, in that order); None where
    imagecodecs has neither libdeflate nor zlib-ng (OpenCV then encodes:
    :func:`drivable.dataset.write_png`).

    Examples
    --------
    >>> import imagecodecs
    >>> depth = (np.arange(12, dtype=np.uint16) * 700).reshape(3, 4)
    >>> data = encode_png(depth)
    >>> data is None or bool((imagecodecs.png_decode(data) == depth).all())
    True
    """
    channels = 1 if image.ndim == 2 else image.shape[2] if image.ndim == 3 else 0
    if image.dtype not in (np.uint8, np.uint16) or channels not in _COLOUR_TYPE or 0 in image.shape[:2]:
        raise ValueError(f"encode_png: an (H, W) or (H, W, 1-4) uint8 or uint16 image, got {image.dtype} {image.shape}")
    h, w = image.shape[:2]
    rows = np.ascontiguousarray(image, ">u2" if image.dtype == np.uint16 else np.uint8).view(np.uint8).reshape(h, -1)
    bpp = channels * image.itemsize
    filtered = np.empty((h, rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = 1  # (sub: each byte less the one a pixel to its left, modulo 256)
    filtered[:, 1:1 + bpp] = rows[:, :bpp]
    np.subtract(rows[:, bpp:], rows[:, :-bpp], out=filtered[:, 1 + bpp:])
    stream = _compressed(filtered, bpp)
    if stream is None:
        return None
    header = struct.pack(">IIBBBBB", w, h, 8 * image.itemsize, _COLOUR_TYPE[channels], 0, 0, 0)
    return b"".join((PNG_SIGNATURE, _chunk(b"IHDR", header), _chunk(b"IDAT", stream), _chunk(b"IEND", b"")))
