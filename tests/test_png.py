"""The fast PNG decoder (libdeflate or zlib-ng, compiled unfiltering) against libpng,
on files written here with every filter type, and its refusals (None: libpng
decides); the encoder, read back by libpng and OpenCV."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest

from drivable import kernels
from drivable.dataset import read_depth, read_label, read_rgb, write_png
from drivable import png as pngfile
from drivable.png import PNG_SIGNATURE, _chunks, decode_png, encode_png

imagecodecs = pytest.importorskip("imagecodecs")
pytest.importorskip("numba", reason="the decoder's unfiltering is compiled (pip install 'drivable[fast]')")
pytestmark = pytest.mark.skipif(not kernels.numba_enabled(), reason="DRIVABLE_NUMBA=0: libpng decodes (the dataset tests read through it)")

COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}  # samples per pixel -> PNG colour type


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _paeth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    pa, pb, pc = np.abs(b - c), np.abs(a - c), np.abs(a + b - 2 * c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def _filtered(rows: np.ndarray, bpp: int, kinds: list[int]) -> bytes:
    """PNG's forward filters (ISO/IEC 15948, 9.2), row by row, on the bytes themselves."""
    x = rows.astype(np.int32)
    left = np.zeros_like(x)
    left[:, bpp:] = x[:, :-bpp]
    up = np.zeros_like(x)
    up[1:] = x[:-1]
    up_left = np.zeros_like(x)
    up_left[:, bpp:] = up[:, :-bpp]
    predictors = [np.zeros_like(x), left, up, (left + up) >> 1, _paeth(left, up, up_left)]
    out = [np.r_[k, (x[y] - predictors[k][y]) & 255].astype(np.uint8) for y, k in enumerate(kinds)]
    return np.concatenate(out).tobytes()


def encode(image: np.ndarray, kinds: list[int], *, chunk: int = 1000, extra: list[bytes] = (), interlace: int = 0,
           bits: int | None = None) -> bytes:
    """A PNG of ``image`` with row ``y`` filtered by ``kinds[y]``, its stream split
    over IDAT chunks of ``chunk`` bytes, ``extra`` chunks before them."""
    h, w = image.shape[:2]
    samples = 1 if image.ndim == 2 else image.shape[2]
    be = image.astype(">u2") if image.dtype == np.uint16 else image
    bpp = samples * be.itemsize
    stream = zlib.compress(_filtered(be.view(np.uint8).reshape(h, w * bpp), bpp, kinds), 6)
    header = struct.pack(">IIBBBBB", w, h, bits or 8 * be.itemsize, COLOUR_TYPE[samples], 0, 0, interlace)
    idat = [_chunk(b"IDAT", stream[i:i + chunk]) for i in range(0, len(stream), chunk)]
    return PNG_SIGNATURE + _chunk(b"IHDR", header) + b"".join(extra) + b"".join(idat) + _chunk(b"IEND", b"")


def _image(samples: int, dtype, seed: int, shape=(23, 37)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    top = np.iinfo(dtype).max
    smooth = np.linspace(0, top // 2, shape[1])[None, :] + np.linspace(0, top // 3, shape[0])[:, None]
    noisy = smooth[..., None] + rng.integers(0, top // 8, shape + (samples,))
    image = np.clip(noisy, 0, top).astype(dtype)
    image[rng.random(shape) < 0.1] = 0  # (dropouts, as depth has)
    return image[..., 0] if samples == 1 else image


INFLATERS = {name: f for name in ("deflate", "zlibng") if (f := pngfile._available(name)) is not None}


@pytest.fixture(params=sorted(INFLATERS))
def inflater(request, monkeypatch):
    """Each inflater this imagecodecs has (libdeflate, zlib-ng), in turn."""
    monkeypatch.setattr(pngfile, "_inflate", INFLATERS[request.param])
    return request.param


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("samples", [1, 2, 3, 4])
def test_every_filter_type_decodes_as_libpng_does(samples, dtype, inflater):
    image = _image(samples, dtype, seed=samples)
    kinds = [y % 5 for y in range(image.shape[0])]  # (each filter type, after each other one)
    data = encode(image, kinds)
    decoded = decode_png(data)
    assert decoded is not None and decoded.dtype == image.dtype and decoded.shape == image.shape
    np.testing.assert_array_equal(decoded, image)
    np.testing.assert_array_equal(decoded, imagecodecs.png_decode(data))


@pytest.mark.parametrize("kind", range(5))
def test_a_whole_image_of_one_filter_type_and_libpngs_own_files(kind):
    image = _image(3, np.uint8, seed=7, shape=(40, 64))
    np.testing.assert_array_equal(decode_png(encode(image, [kind] * 40, chunk=97)), image)
    depth = _image(1, np.uint16, seed=kind, shape=(30, 50))
    for data in (imagecodecs.png_encode(depth, level=kind), imagecodecs.png_encode(image, level=kind)):
        np.testing.assert_array_equal(decode_png(data), imagecodecs.png_decode(data))


def test_the_real_frames_read_as_libpng_reads_them(gmrpd_dir):
    for folder, read in (("rgb", read_rgb), ("depth_u16", read_depth), ("label", read_label)):
        path = sorted((gmrpd_dir / folder).glob("*.png"))[0]
        data = path.read_bytes()
        assert decode_png(data) is not None
        np.testing.assert_array_equal(read(path), imagecodecs.png_decode(data))


def _refusals() -> dict[str, bytes]:
    image = _image(3, np.uint8, seed=3)
    kinds = [4] * image.shape[0]
    good = encode(image, kinds)
    header, stream_end = good[8:33], good.rindex(b"IEND") - 4
    rows = bytearray(_filtered(image.reshape(image.shape[0], -1), 3, kinds))
    rows[0] = 9
    damaged = bytearray(good)
    damaged[100] ^= 0xFF  # (inside the first IDAT's stream: inflate or its checksum fails)
    return {
        "interlaced": encode(image, kinds, interlace=1),
        "transparency chunk": encode(image, kinds, extra=[_chunk(b"tRNS", b"\x00\x01\x00\x02\x00\x03")]),
        "unknown critical chunk": encode(image, kinds, extra=[_chunk(b"ABCD", b"x")]),
        "4-bit samples": encode(image[..., 0], kinds, bits=4),
        "truncated": good[: len(good) // 2],
        "no IEND": good[:stream_end],
        "damaged stream": bytes(damaged),
        "damaged header": good[:20] + b"\x07" + good[21:],
        "filter type 9": PNG_SIGNATURE + header + _chunk(b"IDAT", zlib.compress(bytes(rows))) + _chunk(b"IEND", b""),
        "not a PNG": b"GIF89a" + good[6:],
    }


def test_the_refusals_are_what_they_say():
    cases = _refusals()
    assert _chunks(memoryview(cases["damaged stream"])) is not None  # (the chunks are whole: the stream fails)
    assert _chunks(memoryview(cases["filter type 9"])) is not None
    for case in ("damaged stream", "filter type 9", "truncated", "damaged header"):
        with pytest.raises(Exception):
            imagecodecs.png_decode(cases[case])  # (and libpng refuses them too)


@pytest.mark.parametrize("case", list(_refusals()))
def test_what_it_does_not_read_is_left_to_libpng(case, inflater):
    assert decode_png(_refusals()[case]) is None


def test_without_numba_libpng_decodes(monkeypatch):
    data = encode(_image(1, np.uint16, seed=1), [4] * 23)
    with kernels.numba_switched(False):
        assert decode_png(data) is None
    assert decode_png(data) is not None
    monkeypatch.setitem(kernels._NOT_COMPILED, "_png_unfilter2_loop", "NumbaError: (a test)")
    assert decode_png(data) is None  # (a loop numba could not compile: its slow twin is not used for reading)


def test_a_damaged_png_is_still_named(tmp_path):
    data = encode(_image(1, np.uint16, seed=2), [2] * 23)
    path = tmp_path / "broken.png"
    path.write_bytes(data[: len(data) - 30])
    with pytest.raises(Exception, match="broken.png"):
        read_depth(path)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("samples", [1, 2, 3, 4])
def test_what_it_encodes_libpng_and_opencv_read_back(samples, dtype):
    image = _image(samples, dtype, seed=10 + samples, shape=(31, 45))
    data = encode_png(image)
    assert data is not None
    np.testing.assert_array_equal(imagecodecs.png_decode(data), image)
    np.testing.assert_array_equal(decode_png(data), image)
    back = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)  # (BGR order; grey and alpha as BGRA)
    expected = image if samples == 1 else image[..., {2: [0, 0, 0, 1], 3: [2, 1, 0], 4: [2, 1, 0, 3]}[samples]]
    np.testing.assert_array_equal(back, expected)


def test_write_png_keeps_its_colour_orders_and_falls_back_to_opencv(tmp_path, monkeypatch):
    rgb = _image(3, np.uint8, seed=4)
    write_png(tmp_path / "rgb.png", rgb, rgb=True)
    write_png(tmp_path / "bgr.png", rgb[..., ::-1])  # (a colour image without rgb=True is OpenCV's BGR)
    for name in ("rgb.png", "bgr.png"):
        np.testing.assert_array_equal(read_rgb(tmp_path / name), rgb)
    fast = (tmp_path / "rgb.png").read_bytes()
    monkeypatch.setattr(pngfile, "_deflate", None)
    monkeypatch.setattr(pngfile, "_zlibng_deflate", None)
    assert encode_png(rgb) is None
    write_png(tmp_path / "opencv.png", rgb, rgb=True)
    assert (tmp_path / "opencv.png").read_bytes() != fast
    np.testing.assert_array_equal(read_rgb(tmp_path / "opencv.png"), rgb)


def test_bad_images_are_refused_by_the_encoder():
    for bad in (np.zeros((4, 4), np.float32), np.zeros((4, 4, 5), np.uint8), np.zeros((0, 4), np.uint8), np.zeros(4, np.uint8)):
        with pytest.raises(ValueError, match="encode_png"):
            encode_png(bad)


def test_images_opencv_decodes_come_back_in_rgb_order(tmp_path):
    rgb = _image(3, np.uint8, seed=5)
    cv2.imwrite(str(tmp_path / "colour.bmp"), rgb[..., ::-1])  # (not a PNG: OpenCV reads it, as BGR)
    np.testing.assert_array_equal(read_rgb(tmp_path / "colour.bmp"), rgb)
    rgba = _image(4, np.uint8, seed=6)
    data = np.frombuffer(cv2.imencode(".tiff", rgba[..., [2, 1, 0, 3]])[1], np.uint8)
    np.testing.assert_array_equal(pngfile.decode_image_bytes(data), rgba)
