"""Counting a mesh file's faces and vertices from its bytes, before any loader allocates.

OBJ: face lines and their vertex references (a polygon of V corners is V - 2 triangles),
counted with numpy over the bytes; GLB/glTF: accessor counts from the JSON chunk, and the
sizes of embedded images; PLY: the header's element counts; STL: the binary count or the
number of ASCII facets. `SafeResolver` serves the files a mesh references (materials,
textures, buffers) from its own folder only, sized before they are returned.
"""

from __future__ import annotations

import base64
import json
import re
import struct
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from lab import limits
from lab.scenes.imageinfo import check_image
from lab.scenes.scene import SceneError

_WS = np.zeros(256, bool)
_WS[[9, 32]] = True
_END = np.zeros(256, bool)
_END[[9, 10, 13, 32]] = True
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".gif", ".tif", ".tiff",
                   ".webp", ".tga")


def _check_counts(name: str, faces: int, vertices: int) -> None:
    if faces > limits.MAX_MESH_FACES:
        raise SceneError(f"mesh {name} has {faces:,} triangles, more than "
                         f"{limits.MAX_MESH_FACES:,} (simplify it, e.g. with a decimate modifier)")
    if vertices > limits.MAX_MESH_VERTICES:
        raise SceneError(f"mesh {name} has {vertices:,} vertices, more than "
                         f"{limits.MAX_MESH_VERTICES:,}")


def _line_chunks(data: bytes, pos: int, chunk: int, name: str):
    """Views of `data[pos:]` in pieces of about `chunk` bytes that end at a newline."""
    n = len(data)
    while pos < n:
        end = min(pos + chunk, n)
        if end < n:
            nl = data.rfind(b"\n", pos, end)
            if nl < pos:
                raise SceneError(f"mesh {name} has a line longer than {chunk // limits.MIB} MiB")
            end = nl + 1
        yield np.frombuffer(data, np.uint8, end - pos, pos)
        pos = end


def _corners(a: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Whitespace-separated tokens after the first one, per line starting at `starts`."""
    begins = np.flatnonzero(_WS[a[:-1]] & ~_END[a[1:]]) + 1  # a token starts after a blank
    bounds = np.append(starts, len(a))
    return np.diff(np.searchsorted(begins, bounds))


def count_obj(data: bytes, name: str = "OBJ", chunk: int = 16 * limits.MIB) -> tuple[int, int]:
    """(triangles, vertices) of an OBJ: per ``f`` line, corners - 2; ``v`` lines.

    Bytes are scanned in newline-aligned chunks, so memory stays a few times `chunk`.
    """
    faces = verts = 0
    for a in _line_chunks(data, 0, chunk, name):
        starts = np.concatenate([[0], np.flatnonzero(a[:-1] == 10) + 1])
        first, second = a[starts], a[np.minimum(starts + 1, len(a) - 1)]
        verts += int(np.count_nonzero((first == ord("v")) & _WS[second]))
        is_face = (first == ord("f")) & _WS[second]
        if is_face.any():
            faces += int(np.maximum(_corners(a, starts)[is_face] - 2, 0).sum())
    return faces, verts


def _glb_json(data: bytes, name: str) -> tuple[dict, bytes]:
    if len(data) < 20:
        raise SceneError(f"cannot read mesh {name}: a truncated GLB")
    magic, version, _ = struct.unpack("<4sII", data[:12])
    if magic != b"glTF" or version != 2:
        raise SceneError(f"cannot read mesh {name}: not a glTF 2 binary (GLB) file")
    jlen, jtype = struct.unpack("<II", data[12:20])
    if jtype != 0x4E4F534A or 20 + jlen > len(data) or jlen > limits.MAX_META_BYTES * 16:
        raise SceneError(f"cannot read mesh {name}: a malformed GLB JSON chunk")
    binary = b""
    at = 20 + jlen + (-jlen % 4)
    if at + 8 <= len(data):
        blen, btype = struct.unpack("<II", data[at:at + 8])
        if btype == 0x004E4942:
            binary = data[at + 8:at + 8 + blen]
    return _parse_json(data[20:20 + jlen], name), binary


def _parse_json(raw: bytes | str, name: str) -> dict:
    text = raw.decode("utf-8", "replace") if isinstance(raw, (bytes, bytearray)) else raw
    depth = 0
    for m in re.finditer(r"[\[\]{}]", text[:limits.MAX_META_BYTES * 16]):
        depth += 1 if m.group() in "[{" else -1
        if depth > limits.MAX_JSON_DEPTH:
            raise SceneError(
                f"mesh {name} has glTF JSON nested deeper than {limits.MAX_JSON_DEPTH}"
            )
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        raise SceneError(f"cannot read mesh {name}: unreadable glTF JSON") from None
    if not isinstance(doc, dict):
        raise SceneError(f"cannot read mesh {name}: glTF JSON that is not an object")
    return doc


def _int(value: Any, name: str, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise SceneError(f"mesh {name}: glTF {what} is not a count")
    return value


def count_gltf(doc: dict, name: str) -> tuple[int, int]:
    """(triangles, vertices) summed over every primitive of every mesh node instance."""
    accessors = doc.get("accessors") or []
    meshes = doc.get("meshes") or []
    if not isinstance(accessors, list) or not isinstance(meshes, list):
        raise SceneError(f"mesh {name} has malformed glTF accessors or meshes")
    uses = [0] * len(meshes)
    for node in doc.get("nodes") or []:
        if (isinstance(node, dict) and isinstance(node.get("mesh"), int)
                and 0 <= node["mesh"] < len(meshes)):
            uses[node["mesh"]] += 1
    if len(doc.get("nodes") or []) > limits.MAX_MESH_FACES:
        raise SceneError(f"mesh {name} has too many glTF nodes")

    def count(i: Any) -> int:
        if (not isinstance(i, int) or not 0 <= i < len(accessors)
                or not isinstance(accessors[i], dict)):
            raise SceneError(f"mesh {name} references a missing glTF accessor")
        return _int(accessors[i].get("count", 0), name, "accessor count")

    faces = verts = 0
    for m, mesh in enumerate(meshes):
        prims = mesh.get("primitives") if isinstance(mesh, dict) else None
        for prim in prims if isinstance(prims, list) else []:
            if not isinstance(prim, dict) or not isinstance(prim.get("attributes"), dict):
                continue
            v = count(prim["attributes"].get("POSITION")) if "POSITION" in prim["attributes"] else 0
            idx = count(prim["indices"]) if "indices" in prim else v
            mode = prim.get("mode", 4)
            tris = idx // 3 if mode == 4 else max(idx - 2, 0) if mode in (5, 6) else 0
            k = max(uses[m], 1)
            faces, verts = faces + tris * k, verts + v * k
    return faces, verts


def check_gltf_images(doc: dict, binary: bytes, name: str, resolver: SafeResolver | None) -> None:
    """Size every texture image (embedded, data URI or sibling file) from its header."""
    views = doc.get("bufferViews") or []
    for i, image in enumerate(doc.get("images") or []):
        if not isinstance(image, dict):
            continue
        data = b""
        if isinstance(image.get("bufferView"), int) and 0 <= image["bufferView"] < len(views):
            view = views[image["bufferView"]]
            if isinstance(view, dict) and view.get("buffer", 0) == 0:
                off = _int(view.get("byteOffset", 0), name, "byteOffset")
                data = binary[
                    off:off + min(_int(view.get("byteLength", 0), name, "byteLength"), 1 << 20)
                ]
        elif isinstance(image.get("uri"), str):
            uri = image["uri"]
            if uri.startswith("data:"):
                payload = uri.split(",", 1)[-1][:1 << 16]
                try:
                    data = base64.b64decode(payload[:len(payload) // 4 * 4])
                except ValueError:
                    raise SceneError(
                        f"mesh {name} has a malformed data URI for image {i}"
                    ) from None
            elif resolver is not None:
                try:
                    data = resolver.get(uri)[:1 << 20]
                except FileNotFoundError:
                    data = b""  # a missing texture: the geometry still imports, uncoloured
        if data:
            check_image(data, f"{name} texture {i}", limits.MAX_TEXTURE_PIXELS)


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2,
              "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
              "double": 8, "float64": 8}


def count_ply(data: bytes, name: str, chunk: int = 16 * limits.MIB) -> tuple[int, int]:
    """(triangles, vertices) of a PLY, bounded from its header and the bytes its faces hold.

    Binary: the face bytes (after fixed-size elements) bound the corners at one index size
    each. ASCII: the tokens of the face lines are counted.
    """
    end = data.find(b"end_header", 0, 65536)
    if not data.startswith(b"ply") or end < 0:
        raise SceneError(f"cannot read mesh {name}: not a PLY file (no header)")
    body = data.find(b"\n", end) + 1 or len(data)
    elements: list[list] = []  # [name, count, fixed bytes per item, list (count, index) sizes]
    fmt = "ascii"
    for line in data[:end].decode("ascii", "replace").splitlines():
        w = line.split()
        try:
            if len(w) == 3 and w[0] == "format":
                fmt = w[1]
            elif len(w) == 3 and w[0] == "element":
                elements.append([w[1], int(w[2]) if len(w[2]) < 12 else 1 << 62, 0, None])
            elif len(w) >= 3 and w[0] == "property" and elements:
                if w[1] == "list" and len(w) == 5:
                    elements[-1][3] = (_PLY_SIZES[w[2]], _PLY_SIZES[w[3]])
                else:
                    elements[-1][2] += _PLY_SIZES[w[1]]
        except (KeyError, ValueError):
            raise SceneError(
                f"cannot read mesh {name}: a malformed PLY header line {line[:60]!r}"
            ) from None
    counts = {e[0]: e[1] for e in elements}
    faces_n, verts = counts.get("face", 0), counts.get("vertex", 0)
    if faces_n > limits.MAX_MESH_FACES or verts > limits.MAX_MESH_VERTICES:
        return faces_n, verts
    names = [e[0] for e in elements]
    if "face" not in names:
        return 0, verts
    if fmt == "ascii":
        skip, tris = sum(e[1] for e in elements[:names.index("face")]), 0
        seen = 0
        for a in _line_chunks(data, body, chunk, name):
            starts = np.concatenate([[0], np.flatnonzero(a[:-1] == 10) + 1])
            lines = np.arange(seen, seen + len(starts))
            seen += len(starts)
            sel = (lines >= skip) & (lines < skip + faces_n)
            if sel.any():
                # a face line "k i1 .. ik": tokens after the first are its k corners
                tris += int(np.maximum(_corners(a, starts)[sel] - 2, 0).sum())
        return tris, verts
    fixed = sum(e[1] * e[2] for e in elements if e[3] is None)
    face = elements[names.index("face")]
    if face[3] is None:
        return faces_n, verts
    count_size, index_size = face[3]
    face_bytes = len(data) - body - fixed - face[1] * (face[2] + count_size)
    corners = max(face_bytes, 0) // index_size
    return max(corners - 2 * faces_n, faces_n), verts


def count_stl(data: bytes) -> tuple[int, int]:
    if len(data) >= 84:
        (n,) = struct.unpack("<I", data[80:84])
        if len(data) == 84 + 50 * n:
            return n, 3 * n
    n = data.count(b"facet")
    return n, 3 * n


def check_mesh_bytes(data: bytes, suffix: str, name: str,
                     resolver: SafeResolver | None = None) -> None:
    """Refuse (SceneError) a mesh whose counts or textures pass the limits; reads no geometry."""
    if suffix == ".obj":
        faces, verts = count_obj(data, name)
    elif suffix == ".glb":
        doc, binary = _glb_json(data, name)
        faces, verts = count_gltf(doc, name)
        check_gltf_images(doc, binary, name, resolver)
    elif suffix == ".gltf":
        doc = _parse_json(data, name)
        faces, verts = count_gltf(doc, name)
        check_gltf_images(doc, b"", name, resolver)
    elif suffix == ".ply":
        faces, verts = count_ply(data, name)
    elif suffix == ".stl":
        faces, verts = count_stl(data)
    else:
        raise SceneError(f"unsupported mesh type {suffix!r}")
    _check_counts(name, faces, verts)


class SafeResolver:
    """Serves a mesh's sibling files from `root` only, each size-capped and, if an image,
    sized from its header; the first refusal is kept in `refused` (trimesh swallows errors
    raised while loading materials, so the importer checks it afterwards)."""

    def __init__(self, root: Path | None):
        self.root = root.resolve() if root is not None else None
        self.refused: str | None = None

    def _refuse(self, msg: str) -> SceneError:
        self.refused = self.refused or msg
        return SceneError(msg)

    def get(self, name: str) -> bytes:
        text = str(name).strip().replace("\\", "/")
        ref = PurePosixPath(text)
        if (self.root is None or ref.is_absolute() or ".." in ref.parts or ":" in text
                or "\x00" in text or not ref.parts):
            raise self._refuse(f"it references {text[:80]!r} outside its own folder")
        path = self.root.joinpath(*ref.parts)
        try:
            inside = path.resolve().is_relative_to(self.root)
            size = path.stat().st_size if inside and path.is_file() else -1
        except (OSError, RuntimeError, ValueError):
            inside, size = False, -1
        if not inside:
            raise self._refuse(f"it references {text[:80]!r} outside its own folder")
        if size < 0:
            raise FileNotFoundError(text)  # a missing texture: trimesh keeps the geometry
        if size > limits.MAX_FILE_BYTES:
            raise self._refuse(f"its file {text[:80]!r} is larger than "
                               f"{limits.MAX_FILE_BYTES // limits.MIB} MiB")
        data = path.read_bytes()
        if ref.suffix.lower() in _IMAGE_SUFFIXES:
            try:
                check_image(data, f"texture {ref.name}", limits.MAX_TEXTURE_PIXELS)
            except SceneError as e:
                raise self._refuse(str(e)) from None
        return data

    # the rest of trimesh's Resolver interface
    def __getitem__(self, key: str) -> bytes:
        return self.get(key)

    def __contains__(self, key: str) -> bool:
        try:
            self.get(key)
            return True
        except (SceneError, FileNotFoundError):
            return False

    def keys(self):
        return iter(())

    def namespaced(self, namespace: str) -> SafeResolver:
        sub = SafeResolver(None)
        if self.root is not None:
            ref = PurePosixPath(str(namespace).replace("\\", "/"))
            if not ref.is_absolute() and ".." not in ref.parts:
                sub.root = self.root.joinpath(*ref.parts).resolve()
        sub.refused = self.refused
        return sub

    def write(self, name: str, data: Any) -> None:
        raise self._refuse("it asked to write a file")
