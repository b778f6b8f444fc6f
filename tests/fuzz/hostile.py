"""Builders of hostile inputs: every named case on the scene and checkpoint paths, and
the valid seeds the mutation fuzzer starts from. Pure functions of their arguments (bytes
out); nothing here imports the code under test except to build valid seeds.

Large declared sizes are cheap to build: a deflate stream of zeros is made of one
full-flushed 1 MiB block repeated (1 KiB each), and `raw_zip` writes the zip structure by
hand so that headers may say anything.
"""

from __future__ import annotations

import io
import struct
import zipfile
import zlib

import numpy as np

MIB = 1 << 20
_ZERO_BLOCK: bytes | None = None


def _zero_block() -> bytes:
    global _ZERO_BLOCK
    if _ZERO_BLOCK is None:
        co = zlib.compressobj(9, zlib.DEFLATED, -15)
        _ZERO_BLOCK = co.compress(bytes(MIB)) + co.flush(zlib.Z_FULL_FLUSH)
    return _ZERO_BLOCK


def deflate_zeros(prefix: bytes, n_zeros: int) -> bytes:
    """Raw deflate of ``prefix + bytes(n_zeros)``, in O(n / 1000) time and memory."""
    co = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = co.compress(prefix) + co.flush(zlib.Z_FULL_FLUSH)
    full, rest = divmod(n_zeros, MIB)
    tail = zlib.compressobj(9, zlib.DEFLATED, -15)
    return head + _zero_block() * full + tail.compress(bytes(rest)) + tail.flush()


def raw_zip(entries: list[dict]) -> bytes:
    """A zip written field by field. Each entry: name, data (already compressed), and
    optionally method (8), crc, size (declared uncompressed size), flags, attr (external
    attributes), system (creator OS, 3 = unix). Sizes of 4 GiB and more use zip64 extras."""
    out, central = io.BytesIO(), io.BytesIO()
    for e in entries:
        name = e["name"].encode("utf-8")
        data, method = e["data"], e.get("method", 8)
        size, csize = e.get("size", len(data)), len(data)
        crc, flags = e.get("crc", 0), e.get("flags", 0)
        big = size >= 0xFFFFFFFF or csize >= 0xFFFFFFFF
        extra = struct.pack("<HHQQ", 1, 16, size, csize) if big else b""
        s32, c32 = (0xFFFFFFFF, 0xFFFFFFFF) if big else (size, csize)
        offset = out.tell()
        version = 45 if big else 20
        out.write(struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", version, flags, method, 0, 0x21,
                              crc, c32, s32, len(name), len(extra)) + name + extra + data)
        central.write(struct.pack("<4sBBHHHHHIIIHHHHHII", b"PK\x01\x02", version,
                                  e.get("system", 3), version, flags, method, 0, 0x21, crc, c32,
                                  s32, len(name), len(extra), 0, 0, 0,
                                  e.get("attr", 0o100644 << 16), offset)
                      + name + extra)
    cd = central.getvalue()
    n = len(entries)
    out.write(cd + struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, n, n, len(cd), out.tell(), 0))
    return out.getvalue()


def npy_header(shape: tuple[int, ...], dtype: str) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": np.dtype(dtype).str, "fortran_order": False,
                                               "shape": tuple(shape)})
    return buf.getvalue()


def zip_of(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def npz_of(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for key, arr in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(arr), allow_pickle=False)
            zf.writestr(f"{key}.npy", member.getvalue())
    return buf.getvalue()


# -- valid seeds ----------------------------------------------------------------------------
def plan_image(px_per_m: int = 20) -> np.ndarray:
    """A white page with a 6 m x 4 m flat (two rooms, a 1 m door) drawn in black."""
    import cv2

    s = px_per_m
    img = np.full((6 * s, 8 * s), 255, np.uint8)
    t = max(1, int(round(0.15 * s)))
    cv2.rectangle(img, (1 * s, 1 * s), (7 * s, 5 * s), 0, thickness=t)
    cv2.line(img, (4 * s, 1 * s), (4 * s, 5 * s), 0, thickness=t)
    cv2.line(img, (4 * s, int(2.5 * s)), (4 * s, int(3.5 * s)), 255, thickness=t + 2)
    return img


def encode(img: np.ndarray, ext: str = ".png") -> bytes:
    import cv2

    ok, buf = cv2.imencode(ext, img)
    assert ok
    return buf.tobytes()


def ros_yaml(image: str = "map.pgm", mode: str = "trinary",
             origin: str = "[0.0, 0.0, 0.0]") -> bytes:
    return (f"image: {image}\nresolution: 0.05\norigin: {origin}\nnegate: 0\n"
            f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n").encode()


def ros_zip(yaml_text: bytes | None = None, image_name: str = "map.pgm") -> bytes:
    """A zipped ROS map: the floor plan as a PGM beside its yaml."""
    return zip_of({"map.yaml": yaml_text or ros_yaml(image_name),
                   image_name: encode(plan_image(), ".pgm")})


def room_obj(width: float = 6.0, depth: float = 5.0, z_top: float = 2.5,
             far_z: float | None = None) -> bytes:
    """A room of 6 boxes (floor, 4 walls, a table) as OBJ text: 48 vertices."""
    boxes = [((0, 0, -0.1), (width, depth, 0.0)), ((0, 0, 0), (width, 0.2, z_top)),
             ((0, depth - 0.2, 0), (width, depth, z_top)), ((0, 0, 0), (0.2, depth, z_top)),
             ((width - 0.2, 0, 0), (width, depth, z_top)),
             ((width / 2 - 0.5, depth / 2 - 0.4, 0), (width / 2 + 0.5, depth / 2 + 0.4, 0.75))]
    lines, base = [], 0
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    for (x0, y0, z0), (x1, y1, z1) in boxes:
        for x in (x0, x1):
            for y in (y0, y1):
                for z in (z0, z1):
                    lines.append(f"v {x} {y} {z}")
        lines += [f"f {base + a + 1} {base + b + 1} {base + c + 1} {base + d + 1}"
                  for a, b, c, d in quads]
        base += 8
    if far_z is not None:  # one wall corner pulled far up: a vertex at z = far_z
        lines[9] = f"v 0 0 {far_z}"
    return ("\n".join(lines) + "\n").encode()


def textured_glb(size: int = 64) -> bytes:
    """A 6 m x 5 m room (inward box) with a `size` x `size` base-colour texture."""
    import trimesh
    from PIL import Image

    m = trimesh.creation.box((6.0, 5.0, 2.5))
    m.apply_translation([3.0, 2.5, 1.25])
    m.invert()
    uv = m.vertices[:, :2] / [6.0, 5.0]
    rng = np.random.default_rng(0)
    img = Image.fromarray(rng.integers(0, 255, (size, size, 3)).astype(np.uint8))
    m.visual = trimesh.visual.TextureVisuals(
        uv=uv, material=trimesh.visual.material.PBRMaterial(baseColorTexture=img))
    table = trimesh.creation.box((1.0, 0.8, 0.75))
    table.apply_translation([3.0, 2.5, 0.375])
    table.visual.face_colors = [120, 80, 40, 255]
    return trimesh.Scene([m, table]).export(file_type="glb")


def room_mesh_as(file_type: str) -> bytes:
    """`room_obj` converted by trimesh to PLY, STL or glTF (buffers embedded as data URIs)."""
    import trimesh

    mesh = trimesh.load(io.BytesIO(room_obj()), file_type="obj", force="mesh")
    if file_type == "gltf":
        from trimesh.exchange.gltf import export_gltf

        files = export_gltf(trimesh.Scene(mesh), embed_buffers=True)
        return files["model.gltf"]
    out = mesh.export(file_type=file_type)
    return out.encode() if isinstance(out, str) else out


def scene_npz() -> bytes:
    from lab.scenes import load_scene
    from lab.scenes.storage import scene_to_bytes

    return scene_to_bytes(load_scene("studio"))


# -- the named hostile cases --------------------------------------------------------------
def yaml_laughs(key: str = "mode", depth: int = 9) -> bytes:
    """A map yaml under 1 KB whose `key` expands to 10**depth strings through aliases."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, depth):
        lines.append(f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]")
    body = ros_yaml().decode().replace(f"{key}: ", f"{key}_unused: ")
    return (body + "\n".join(lines) + f"\n{key}: *a{depth - 1}\n").encode()


def yaml_deep_list(depth: int = 3000) -> bytes:
    return ros_yaml().replace(b"mode: trinary", b"mode: " + b"[" * depth + b"]" * depth)


def yaml_big_int(digits: int = 5000) -> bytes:
    return ros_yaml().replace(b"negate: 0", b"negate: " + b"9" * digits)


def png_header(width: int, height: int, depth: int = 16, color: int = 6,
               idat: bytes = b"") -> bytes:
    """A PNG whose IHDR declares `width` x `height` (RGBA16 by default)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    ihdr = struct.pack(">IIBBBBB", width, height, depth, color, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def png_bomb() -> bytes:
    """About 4.5 MB: a 24000 x 24000 RGBA16 PNG whose image data (4.6 GB of zero rows,
    filter byte included) is really there, deflated."""
    raw = deflate_zeros(b"", 24000 * (1 + 24000 * 8))
    return png_header(24000, 24000, idat=b"\x78\xda" + raw + b"\x00\x00\x00\x01")


def npz_big_grid(side: int = 20000) -> bytes:
    """About 0.5 MB: a saved scene whose grid is `side`^2 cells at 2.5 mm, deflated."""
    small = {"origin": np.zeros(2), "resolution": np.asarray(0.0025),
             "wall_height": np.asarray(2.5),
             "start_poses": np.asarray([[1.0, 1.0, 0.0]], np.float32),
             "meta": np.asarray('{"format": 1, "name": "big", "source": "x"}')}
    entries = []
    for key, shape, dtype in (("grid", (side, side), "|u1"), ("heights", (side, side), "<f2"),
                              ("colors", (side, side, 3), "|u1")):
        head = npy_header(shape, dtype)
        n = int(np.prod(shape)) * np.dtype(dtype).itemsize
        entries.append({"name": f"{key}.npy", "data": deflate_zeros(head, n),
                        "size": len(head) + n})
    for key, arr in small.items():
        member = io.BytesIO()
        np.lib.format.write_array(member, arr)
        raw = member.getvalue()
        entries.append({"name": f"{key}.npy", "data": raw, "method": 0, "size": len(raw),
                        "crc": zlib.crc32(raw)})
    return raw_zip(entries)


def zip_liar(declared: int = 1000, actual: int = 1 << 30) -> bytes:
    """A scene zip whose plan.png entry declares `declared` bytes and inflates to `actual`."""
    return raw_zip([{"name": "plan.png", "data": deflate_zeros(b"", actual), "size": declared}])


def zip_entry(name: str = "plan.png", data: bytes = b"", **fields) -> bytes:
    """A one-entry zip with arbitrary header fields (method, flags, attr, ...)."""
    raw = data or encode(plan_image())
    return raw_zip([{"name": name, "data": raw, "method": 0, "size": len(raw),
                     "crc": zlib.crc32(raw), **fields}])


def zip_symlink(target: str = "/etc/passwd") -> bytes:
    return zip_entry("plan.png", target.encode(), attr=(0o120777 << 16))


def obj_faces(n_faces: int) -> bytes:
    """An OBJ of `n_faces` triangles over 3 vertices (degenerate, but counted)."""
    return b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * n_faces


def obj_polygon(corners: int) -> bytes:
    """One OBJ face line with `corners` corners (corners - 2 triangles)."""
    return b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf" + b" 1 2 3" * (corners // 3) + b"\n"
