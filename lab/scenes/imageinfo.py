"""Image headers read by hand, so that an image is sized before any decoder allocates for it.

Only the formats the importers accept are recognised by their magic bytes (PNG, JPEG, BMP,
PBM/PGM/PPM); OpenCV and Pillow pick a decoder by content, not by file name, so anything else
(TIFF, EXR, WebP, ...) is refused here rather than handed to a decoder we have not sized.
"""

from __future__ import annotations

import dataclasses
import struct

from lab import limits
from lab.scenes.scene import SceneError

_JPEG_HEADER_SCAN = 1 << 20  # the frame header must come within the first MiB
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


@dataclasses.dataclass(frozen=True)
class ImageInfo:
    """What a decoder would allocate: ``width * height * channels * sample_bytes`` bytes."""

    format: str
    width: int
    height: int
    channels: int
    sample_bytes: int

    @property
    def pixels(self) -> int:
        return self.width * self.height

    @property
    def decoded_bytes(self) -> int:
        return self.pixels * self.channels * self.sample_bytes


def _png(data: bytes, name: str) -> ImageInfo:
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise SceneError(f"image {name} is unreadable or corrupt (a truncated PNG header)")
    width, height, depth, color = struct.unpack(">IIBB", data[16:26])
    channels = {0: 1, 2: 3, 3: 4, 4: 4, 6: 4}.get(color)  # palette/grey+alpha decode to 3-4 planes
    if channels is None or depth not in (1, 2, 4, 8, 16):
        raise SceneError(
            f"image {name} is unreadable or corrupt (PNG colour type {color}, depth {depth})"
        )
    return ImageInfo("png", width, height, channels, 2 if depth == 16 else 1)


def _jpeg(data: bytes, name: str) -> ImageInfo:
    pos, end = 2, min(len(data), _JPEG_HEADER_SCAN)
    while pos + 4 <= end:
        if data[pos] != 0xFF:
            raise SceneError(f"image {name} is unreadable or corrupt (JPEG marker at byte {pos})")
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:  # markers without a length
            pos += 2
            continue
        if marker in (0xD9, 0xDA):
            break  # end of image or start of scan before any frame header
        (length,) = struct.unpack(">H", data[pos + 2:pos + 4])
        if length < 2:
            raise SceneError(
                f"image {name} is unreadable or corrupt (JPEG segment length {length})"
            )
        if marker in _SOF:
            if pos + 10 > len(data):
                break
            precision, height, width, comps = struct.unpack(">BHHB", data[pos + 4:pos + 10])
            if height == 0:
                raise SceneError(
                    f"image {name} is unreadable or corrupt (a JPEG without a declared height)"
                )
            return ImageInfo("jpeg", width, height, max(comps, 1), 2 if precision > 8 else 1)
        pos += 2 + length
    raise SceneError(f"image {name} is unreadable or corrupt (a JPEG without a frame header)")


def _bmp(data: bytes, name: str) -> ImageInfo:
    if len(data) < 26:
        raise SceneError(f"image {name} is unreadable or corrupt (a truncated BMP)")
    (dib,) = struct.unpack("<I", data[14:18])
    if dib == 12:
        width, height, _, bpp = struct.unpack("<HHHH", data[18:26])
    elif dib >= 40 and len(data) >= 30:
        width, height, _, bpp = struct.unpack("<iiHH", data[18:30])
        height = abs(height)  # negative: stored top-down
    else:
        raise SceneError(f"image {name} is unreadable or corrupt (BMP header size {dib})")
    if width <= 0:
        raise SceneError(f"image {name} is unreadable or corrupt (BMP width {width})")
    return ImageInfo("bmp", width, height, 4 if bpp == 32 else 3, 1)


def _pnm(data: bytes, name: str) -> ImageInfo:
    kind = data[1:2]
    tokens: list[int] = []
    need = 2 if kind in (b"1", b"4") else 3
    pos = 2
    head = data[:4096]  # width, height and maxval come first, with comments
    while len(tokens) < need:
        while pos < len(head) and head[pos:pos + 1] in (
            b" ", b"\t", b"\n", b"\r", b"\v", b"\f", b"#"
        ):
            if head[pos:pos + 1] == b"#":
                nl = head.find(b"\n", pos)
                pos = len(head) if nl < 0 else nl
            pos += 1
        start = pos
        while pos < len(head) and head[pos:pos + 1].isdigit():
            pos += 1
        if start == pos or pos - start > 9:
            raise SceneError(
                f"image {name} is unreadable or corrupt (a malformed P{kind.decode()} header)"
            )
        tokens.append(int(head[start:pos]))
    width, height = tokens[0], tokens[1]
    maxval = tokens[2] if need == 3 else 1
    if not 0 < maxval < 65536:
        raise SceneError(f"image {name} is unreadable or corrupt (maxval {maxval})")
    return ImageInfo(
        "pnm", width, height, 3 if kind in (b"3", b"6") else 1, 2 if maxval > 255 else 1
    )


def image_info(data: bytes, name: str) -> ImageInfo:
    """The header of an image held in `data` (only the first bytes are read).

    Raises SceneError for an unsupported format or a malformed header.
    """
    head = bytes(data[:16])
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return _png(bytes(data[:64]), name)
    if head.startswith(b"\xff\xd8\xff"):
        return _jpeg(data, name)
    if head.startswith(b"BM"):
        return _bmp(bytes(data[:64]), name)
    if len(head) >= 3 and head[:1] == b"P" and head[1:2] in b"123456" and head[2:3].isspace():
        return _pnm(data, name)
    raise SceneError(
        f"image {name} is unreadable or corrupt (not a PNG, JPEG, BMP or PGM/PPM image)"
    )


def check_image(data: bytes, name: str, max_pixels: int = limits.MAX_IMAGE_PIXELS) -> ImageInfo:
    """`image_info`, refusing images whose decoded size passes the limits."""
    info = image_info(data, name)
    if info.width <= 0 or info.height <= 0:
        raise SceneError(f"image {name} is {info.width}x{info.height} pixels (empty)")
    if max(info.width, info.height) > limits.MAX_IMAGE_SIDE or info.pixels > max_pixels:
        raise SceneError(f"image {name} is {info.width}x{info.height} pixels, more than the "
                         f"{max_pixels:,}-pixel limit")
    if info.decoded_bytes > limits.MAX_DECODED_IMAGE_BYTES:
        raise SceneError(f"image {name} would decode to {info.decoded_bytes / limits.MIB:.0f} MiB "
                         f"({info.width}x{info.height}x{info.channels}, "
                         f"{8 * info.sample_bytes} bit), "
                         f"more than {limits.MAX_DECODED_IMAGE_BYTES // limits.MIB} MiB")
    return info
