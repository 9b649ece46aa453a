"""Exporting a tracked sequence for other tools: animated glTF binary, PLYs, NPZ.

A tracked sequence is ``vertices (F, V, 3)`` (world positions of the scan's
vertices, metres) with fixed ``faces (T, 3)``: one connectivity for the whole
sequence. :func:`write_glb` stores it as a single glTF 2.0 mesh whose base
positions are frame 0 and which has one morph target per later frame (its
displacements from frame 0), plus an animation of the mesh's morph-target
weights that switches (with linear blending between keyframes) from one frame's
target to the next at the sequence's frame rate. Blender imports the targets as
shape keys with a shape-key action; three.js plays it with an AnimationMixer.

The file is written with numpy and struct (trimesh cannot write morph targets).
:func:`check_glb` is a structural validator of the layout the glTF 2.0 spec
asks for (chunk headers and 4-byte alignment, accessors inside their buffer
views, min/max of POSITION accessors, morph targets and animation samplers
consistent); the tests run it on every file written, and ``write_glb`` runs it
on its own output before the file is moved into place.

    write_glb("walk.glb", vertices, faces, fps=25, up=mean_up(cameras))
    info = check_glb("walk.glb")     # {"vertices": V, "targets": F - 1, "keyframes": F, ...}
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path, write_npz
from meshtrack.data.mesh import vertex_normals, write_ply
from meshtrack.errors import MeshtrackError

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
FLOAT, UINT16, UINT32 = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
_COMPONENT_SIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class GlbError(MeshtrackError):
    """A .glb file that breaks the glTF 2.0 layout (names the file and the rule)."""


def _pad4(n: int) -> int:
    return (4 - n % 4) % 4


def _up_rotation(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest rotation taking the unit vector ``up`` to +Y: quaternion (x, y, z, w) and (3, 3)."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(u, y))
    axis = np.cross(u, y)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        q = np.array([0.0, 0.0, 0.0, 1.0]) if c > 0 else np.array([1.0, 0.0, 0.0, 0.0])
    else:
        half = np.arctan2(s, c) / 2.0
        q = np.concatenate([axis / s * np.sin(half), [np.cos(half)]])
    x, yq, z, w = q
    R = np.array(
        [
            [1 - 2 * (yq * yq + z * z), 2 * (x * yq - z * w), 2 * (x * z + yq * w)],
            [2 * (x * yq + z * w), 1 - 2 * (x * x + z * z), 2 * (yq * z - x * w)],
            [2 * (x * z - yq * w), 2 * (yq * z + x * w), 1 - 2 * (x * x + yq * yq)],
        ]
    )
    return q, R


def y_up_placement(up: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(4, 4) matrix M with ``[p', 1] = M @ [p, 1]`` putting ``up`` along +Y and ``points`` on the ground.

    The rotation is the smallest one taking the unit vector ``up`` (3,) to +Y;
    the translation then centres ``points (N, 3)`` horizontally at the origin
    and puts their lowest point at y = 0 (the subject stands on the ground
    plane of a viewer, at its origin).
    """
    _, R = _up_rotation(up)
    p = np.asarray(points, dtype=np.float64) @ R.T
    lo, hi = p.min(axis=0), p.max(axis=0)
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = [-(lo[0] + hi[0]) / 2.0, -lo[1], -(lo[2] + hi[2]) / 2.0]
    return M


def up_to_y_transform(up: np.ndarray, points: np.ndarray) -> tuple[list, list]:
    """Node rotation (quaternion x, y, z, w) and translation of :func:`y_up_placement` (glTF is Y-up)."""
    q, _ = _up_rotation(up)
    t = y_up_placement(up, points)[:3, 3]
    return [float(v) for v in q], [float(v) for v in t]


def _check_sequence(path, vertices: np.ndarray, faces: np.ndarray, fps: float) -> None:
    """MeshtrackError unless vertices is (F, V, 3) finite, faces (T, 3) inside 0..V-1 and fps > 0."""
    if vertices.ndim != 3 or vertices.shape[2] != 3 or len(vertices) == 0:
        raise MeshtrackError(f"{path}: vertices must be (F, V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise MeshtrackError(f"{path}: faces must be (T, 3), got {faces.shape}")
    if not np.isfinite(vertices).all():
        raise MeshtrackError(f"{path}: the motion holds NaN or infinite positions")
    if fps <= 0:
        raise MeshtrackError(f"{path}: fps must be positive, got {fps}")
    V = vertices.shape[1]
    if faces.min() < 0 or faces.max() >= V:
        raise MeshtrackError(f"{path}: faces index vertices outside 0..{V - 1}")


class _GlbBuffer:
    """The BIN chunk being planned: its blobs in file order, their bufferViews and accessors.

    Each blob is a callable producing its bytes when the file is written (a
    long sequence's morph targets are not all held in memory at once).
    """

    def __init__(self):
        self.blobs: list = []  # (callable returning bytes, length, padding)
        self.buffer_views: list[dict] = []
        self.accessors: list[dict] = []
        self.offset = 0

    def add_view(self, nbytes: int, produce, target: int | None) -> int:
        view = {"buffer": 0, "byteOffset": self.offset, "byteLength": nbytes}
        if target is not None:
            view["target"] = target
        self.buffer_views.append(view)
        pad = _pad4(nbytes)
        self.blobs.append((produce, nbytes, pad))
        self.offset += nbytes + pad
        return len(self.buffer_views) - 1

    def add_accessor(self, view: int, count: int, ctype: int, atype: str, minmax=None) -> int:
        acc = {"bufferView": view, "componentType": ctype, "count": int(count), "type": atype}
        if minmax is not None:
            acc["min"] = [float(v) for v in minmax[0]]
            acc["max"] = [float(v) for v in minmax[1]]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def write(self, fh) -> None:
        """Write every blob and its padding (the BIN chunk's payload)."""
        for produce, nbytes, pad in self.blobs:
            data = produce()
            if len(data) != nbytes:
                raise AssertionError("glb blob length changed between planning and writing")
            fh.write(data)
            fh.write(b"\0" * pad)


def _add_base_mesh(buf: _GlbBuffer, base: np.ndarray, base_n: np.ndarray | None, faces: np.ndarray) -> tuple[dict, int]:
    """Add frame 0's indices, positions (and normals) to ``buf``: the attributes and the index accessor."""
    V = len(base)
    itype = UINT16 if V < 65535 else UINT32
    idx = np.ascontiguousarray(faces.reshape(-1), dtype=np.uint16 if itype == UINT16 else np.uint32)
    iv = buf.add_view(idx.nbytes, lambda: idx.tobytes(), ELEMENT_ARRAY_BUFFER)
    i_acc = buf.add_accessor(iv, idx.size, itype, "SCALAR")
    pv = buf.add_view(base.nbytes, lambda: base.tobytes(), ARRAY_BUFFER)
    p_acc = buf.add_accessor(pv, V, FLOAT, "VEC3", (base.min(axis=0), base.max(axis=0)))
    attributes = {"POSITION": p_acc}
    if base_n is not None:
        nv = buf.add_view(base_n.nbytes, lambda: base_n.tobytes(), ARRAY_BUFFER)
        attributes["NORMAL"] = buf.add_accessor(nv, V, FLOAT, "VEC3")
    return attributes, i_acc


def _add_morph_targets(
    buf: _GlbBuffer, vertices: np.ndarray, faces: np.ndarray, base: np.ndarray, base_n: np.ndarray | None
) -> list[dict]:
    """One morph target per frame after the first: its displacements from frame 0 (and normal deltas)."""
    V = len(base)
    targets = []
    for f in range(1, len(vertices)):
        d = np.asarray(vertices[f], dtype=np.float32) - base
        tv = buf.add_view(
            d.nbytes, lambda f=f: (np.asarray(vertices[f], dtype=np.float32) - base).tobytes(), ARRAY_BUFFER
        )
        target = {"POSITION": buf.add_accessor(tv, V, FLOAT, "VEC3", (d.min(axis=0), d.max(axis=0)))}
        if base_n is not None:

            def produce_n(f=f):
                n = vertex_normals(np.asarray(vertices[f], dtype=np.float64), faces).astype(np.float32)
                return (n - base_n).tobytes()

            target["NORMAL"] = buf.add_accessor(buf.add_view(base_n.nbytes, produce_n, ARRAY_BUFFER), V, FLOAT, "VEC3")
        targets.append(target)
    return targets


def _add_weight_animation(buf: _GlbBuffer, n_frames: int, fps: float, name: str) -> dict:
    """The animation switching the morph-target weights from one frame's target to the next at ``fps``."""
    F = n_frames
    times = (np.arange(F, dtype=np.float64) / float(fps)).astype(np.float32)
    weights = np.zeros((F, F - 1), dtype=np.float32)
    weights[np.arange(1, F), np.arange(F - 1)] = 1.0
    tv = buf.add_view(times.nbytes, lambda: times.tobytes(), None)
    t_acc = buf.add_accessor(tv, F, FLOAT, "SCALAR", ([times.min()], [times.max()]))
    wv = buf.add_view(weights.nbytes, lambda: weights.tobytes(), None)
    w_acc = buf.add_accessor(wv, weights.size, FLOAT, "SCALAR")
    return {
        "name": f"{name}_motion",
        "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "LINEAR"}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
    }


def _gltf_document(buf: _GlbBuffer, mesh: dict, node: dict, animations: list, name: str, color) -> dict:
    """The glTF JSON of one scene with one node holding ``mesh`` and one matte material."""
    gltf = {
        "asset": {"version": "2.0", "generator": "meshtrack export.write_glb"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0]}],
        "nodes": [node],
        "meshes": [mesh],
        "materials": [
            {
                "name": "scan",
                "doubleSided": True,
                "pbrMetallicRoughness": {
                    "baseColorFactor": [*map(float, color), 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.8,
                },
            }
        ],
        "accessors": buf.accessors,
        "bufferViews": buf.buffer_views,
        "buffers": [{"byteLength": buf.offset}],
    }
    if animations:
        gltf["animations"] = animations
    return gltf


def _write_glb_file(path, gltf: dict, buf: _GlbBuffer) -> dict:
    """Write header, JSON and BIN chunks atomically; check the file before it is moved into place."""
    js = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
    js += b" " * _pad4(len(js))
    total = 12 + 8 + len(js) + 8 + buf.offset
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(struct.pack("<III", GLB_MAGIC, 2, total))
            fh.write(struct.pack("<II", len(js), CHUNK_JSON))
            fh.write(js)
            fh.write(struct.pack("<II", buf.offset, CHUNK_BIN))
            buf.write(fh)
        return check_glb(tmp, name=str(path))


def write_glb(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    fps: float,
    up: np.ndarray | None = None,
    normals: bool = True,
    name: str = "tracked",
    color=(0.75, 0.75, 0.78),
    ground: np.ndarray | None = None,
) -> dict:
    """Write a tracked sequence as an animated glTF binary (.glb), atomically.

    vertices (F, V, 3): world positions per frame (metres; stored as float32,
        in world coordinates: the node's transform does the Y-up placement);
    faces (T, 3) int: fixed connectivity;
    fps: frame rate (keyframe f is at f / fps seconds);
    up (3,): world up direction (e.g. ``cameras.mean_up``); None keeps the world
        axes as they are;
    ground (N, 3): the points the Y-up placement stands on the ground (default
        frame 0; the chunks of one sequence pass the same points so they line up);
    normals: also store smooth vertex normals and their per-frame morph deltas
        (smooth shading that follows the motion; doubles the file size).

    Returns the structural summary of :func:`check_glb`.
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    _check_sequence(path, vertices, faces, fps)
    F = len(vertices)
    base = np.ascontiguousarray(vertices[0], dtype=np.float32)
    base_n = vertex_normals(base.astype(np.float64), faces).astype(np.float32) if normals else None

    buf = _GlbBuffer()
    attributes, i_acc = _add_base_mesh(buf, base, base_n, faces)
    targets = _add_morph_targets(buf, vertices, faces, base, base_n)
    primitive = {"attributes": attributes, "indices": i_acc, "material": 0, "mode": 4}
    mesh = {"name": name, "primitives": [primitive]}
    animations = []
    if targets:
        primitive["targets"] = targets
        mesh["weights"] = [0.0] * len(targets)
        mesh["extras"] = {"targetNames": [f"frame_{f:06d}" for f in range(1, F)]}
        animations.append(_add_weight_animation(buf, F, fps, name))

    node = {"name": name, "mesh": 0}
    if up is not None:
        node["rotation"], node["translation"] = up_to_y_transform(up, base if ground is None else ground)
    return _write_glb_file(path, _gltf_document(buf, mesh, node, animations, name, color), buf)


def read_glb_json(path: str | Path) -> tuple[dict, bytes]:
    """The JSON chunk (as a dict) and the BIN chunk (bytes) of a .glb file."""
    data = Path(path).read_bytes()
    if len(data) < 20:
        raise GlbError(f"{path}: too short for a glb file")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise GlbError(f"{path}: not a glb file (magic {magic:#x})")
    if version != 2:
        raise GlbError(f"{path}: glb version {version}, expected 2")
    if length != len(data):
        raise GlbError(f"{path}: header says {length} bytes, file has {len(data)}")
    jlen, jtype = struct.unpack_from("<II", data, 12)
    if jtype != CHUNK_JSON:
        raise GlbError(f"{path}: first chunk is not JSON")
    if jlen % 4:
        raise GlbError(f"{path}: JSON chunk length {jlen} is not a multiple of 4")
    gltf = json.loads(data[20 : 20 + jlen].decode("utf-8"))
    binary = b""
    pos = 20 + jlen
    if pos < len(data):
        blen, btype = struct.unpack_from("<II", data, pos)
        if btype != CHUNK_BIN:
            raise GlbError(f"{path}: second chunk is not BIN")
        if blen % 4:
            raise GlbError(f"{path}: BIN chunk length {blen} is not a multiple of 4")
        binary = data[pos + 8 : pos + 8 + blen]
        if len(binary) != blen or pos + 8 + blen != len(data):
            raise GlbError(f"{path}: BIN chunk length does not match the file")
    return gltf, binary


def accessor_array(gltf: dict, binary: bytes, index: int) -> np.ndarray:
    """The data of accessor ``index`` as a numpy array (count, components)."""
    acc = gltf["accessors"][index]
    view = gltf["bufferViews"][acc["bufferView"]]
    dtype = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}[
        acc["componentType"]
    ]
    ncomp = _TYPE_SIZE[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    arr = np.frombuffer(binary, dtype=dtype, count=acc["count"] * ncomp, offset=start)
    return arr.reshape(acc["count"], ncomp)


class _GlbChecker:
    """The checks of :func:`check_glb` on one parsed file; :meth:`fail` raises GlbError naming it."""

    def __init__(self, where: str, gltf: dict, binary: bytes):
        self.where, self.gltf, self.binary = where, gltf, binary
        self.views = gltf.get("bufferViews", [])
        self.accessors = gltf.get("accessors", [])

    def fail(self, msg):
        raise GlbError(f"{self.where}: {msg}")

    def buffer_and_views(self) -> None:
        """asset.version 2.0, one buffer matching the BIN chunk, every bufferView inside it and aligned."""
        gltf, fail = self.gltf, self.fail
        if gltf.get("asset", {}).get("version") != "2.0":
            fail("asset.version must be '2.0'")
        buffers = gltf.get("buffers", [])
        if len(buffers) != 1 or "uri" in buffers[0]:
            fail("a glb holds exactly one buffer, the BIN chunk, without uri")
        if buffers[0]["byteLength"] > len(self.binary) or len(self.binary) - buffers[0]["byteLength"] > 3:
            fail(f"buffer byteLength {buffers[0]['byteLength']} does not match BIN chunk ({len(self.binary)} bytes)")
        for i, v in enumerate(self.views):
            off, ln = v.get("byteOffset", 0), v["byteLength"]
            if off < 0 or ln <= 0 or off + ln > buffers[0]["byteLength"]:
                fail(f"bufferView {i} lies outside the buffer")
            if off % 4:
                fail(f"bufferView {i} byteOffset {off} is not 4-byte aligned")
            if v.get("target") not in (None, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER):
                fail(f"bufferView {i} has an invalid target {v.get('target')}")

    def accessor_layout(self) -> None:
        """Every accessor of a valid type, inside its bufferView, aligned, with matching min/max lengths."""
        fail = self.fail
        for i, a in enumerate(self.accessors):
            if a["componentType"] not in _COMPONENT_SIZE or a["type"] not in _TYPE_SIZE:
                fail(f"accessor {i} has an invalid componentType/type")
            if a["count"] < 1:
                fail(f"accessor {i} has count < 1")
            v = self.views[a["bufferView"]]
            csize = _COMPONENT_SIZE[a["componentType"]]
            esize = csize * _TYPE_SIZE[a["type"]]
            stride = v.get("byteStride", esize)
            aoff = a.get("byteOffset", 0)
            if (v.get("byteOffset", 0) + aoff) % csize:
                fail(f"accessor {i} is not aligned to its component size")
            if aoff + stride * (a["count"] - 1) + esize > v["byteLength"]:
                fail(f"accessor {i} does not fit in bufferView {a['bufferView']}")
            if ("min" in a) != ("max" in a):
                fail(f"accessor {i} has only one of min/max")
            if "min" in a and len(a["min"]) != _TYPE_SIZE[a["type"]]:
                fail(f"accessor {i} min/max have the wrong length")

    def position(self, ai, what) -> int:
        """Check POSITION accessor ``ai`` (float VEC3, min/max equal to the data); its vertex count."""
        fail = self.fail
        a = self.accessors[ai]
        if a["type"] != "VEC3" or a["componentType"] != FLOAT:
            fail(f"{what} POSITION accessor {ai} must be float VEC3")
        if "min" not in a:
            fail(f"{what} POSITION accessor {ai} lacks min/max (required by the spec)")
        arr = accessor_array(self.gltf, self.binary, ai)
        if not (
            np.allclose(arr.min(axis=0), a["min"], rtol=0, atol=1e-6)
            and np.allclose(arr.max(axis=0), a["max"], rtol=0, atol=1e-6)
        ):
            fail(f"{what} POSITION accessor {ai}: min/max do not match the data")
        if self.views[a["bufferView"]].get("target") not in (None, ARRAY_BUFFER):
            fail(f"{what} POSITION accessor {ai} view must target ARRAY_BUFFER")
        return len(arr)

    def indices(self, prim: dict, nv: int, what: str) -> int:
        """Check the primitive's index accessor (unsigned scalars, triangles, in range); its triangle count."""
        fail = self.fail
        a = self.accessors[prim["indices"]]
        if a["type"] != "SCALAR" or a["componentType"] not in (5121, UINT16, UINT32):
            fail(f"{what}: indices must be unsigned integer scalars")
        if self.views[a["bufferView"]].get("target") not in (None, ELEMENT_ARRAY_BUFFER):
            fail(f"{what}: index view must target ELEMENT_ARRAY_BUFFER")
        idx = accessor_array(self.gltf, self.binary, prim["indices"])
        if idx.size % 3 and prim.get("mode", 4) == 4:
            fail(f"{what}: triangle index count is not a multiple of 3")
        if idx.size and idx.max() >= nv:
            fail(f"{what}: an index points past the last vertex")
        return idx.size // 3

    def morph_targets(self, targets: list, nv: int, what: str) -> None:
        """All targets hold the same attributes, each with ``nv`` entries (POSITION checked as above)."""
        fail = self.fail
        keys = {frozenset(t) for t in targets}
        if len(keys) > 1:
            fail(f"{what}: morph targets do not all hold the same attributes")
        for ti, t in enumerate(targets):
            if "POSITION" in t:
                if self.position(t["POSITION"], f"{what} target {ti}") != nv:
                    fail(f"{what} target {ti}: POSITION count differs from the base")
            for attr, ai in t.items():
                if self.accessors[ai]["count"] != nv:
                    fail(f"{what} target {ti}: {attr} count differs from the base")

    def mesh(self, mi: int, mesh: dict) -> tuple[int, int, int]:
        """Check one mesh's primitives, targets and weights; its (vertices, faces, targets)."""
        fail = self.fail
        n_vertices = n_faces = 0
        counts = set()
        for pi, prim in enumerate(mesh["primitives"]):
            what = f"mesh {mi} primitive {pi}"
            nv = self.position(prim["attributes"]["POSITION"], what)
            n_vertices += nv
            for attr, ai in prim["attributes"].items():
                if self.accessors[ai]["count"] != nv:
                    fail(f"{what}: attribute {attr} count differs from POSITION")
            if "indices" in prim:
                n_faces += self.indices(prim, nv, what)
            targets = prim.get("targets", [])
            self.morph_targets(targets, nv, what)
            counts.add(len(targets))
        if len(counts) > 1:
            fail(f"mesh {mi}: primitives have different numbers of morph targets")
        nt = counts.pop() if counts else 0
        if "weights" in mesh and len(mesh["weights"]) != nt:
            fail(f"mesh {mi}: weights has {len(mesh['weights'])} entries for {nt} morph targets")
        names = mesh.get("extras", {}).get("targetNames")
        if names is not None and len(names) != nt:
            fail(f"mesh {mi}: extras.targetNames has {len(names)} entries for {nt} targets")
        return n_vertices, n_faces, nt

    def scenes(self) -> None:
        """Every node a scene names exists."""
        nodes = self.gltf.get("nodes", [])
        for si, scene in enumerate(self.gltf.get("scenes", [])):
            for n in scene.get("nodes", []):
                if not 0 <= n < len(nodes):
                    self.fail(f"scene {si} names node {n} that does not exist")

    def animation(self, ai_: int, anim: dict) -> tuple[int, float]:
        """Check one animation's samplers and channels; its (keyframes, duration)."""
        fail = self.fail
        nodes, meshes = self.gltf.get("nodes", []), self.gltf.get("meshes", [])
        keyframes, duration = 0, 0.0
        if not anim.get("channels") or not anim.get("samplers"):
            fail(f"animation {ai_} needs at least one channel and one sampler")
        for ch in anim["channels"]:
            s = anim["samplers"][ch["sampler"]]
            tin, tout = self.accessors[s["input"]], self.accessors[s["output"]]
            if tin["type"] != "SCALAR" or tin["componentType"] != FLOAT or "min" not in tin:
                fail(f"animation {ai_}: sampler input must be float scalars with min/max")
            times = accessor_array(self.gltf, self.binary, s["input"]).ravel()
            if np.any(np.diff(times) <= 0):
                fail(f"animation {ai_}: keyframe times are not strictly increasing")
            if not (np.isclose(times.min(), tin["min"][0]) and np.isclose(times.max(), tin["max"][0])):
                fail(f"animation {ai_}: input min/max do not match the times")
            node = nodes[ch["target"]["node"]]
            if ch["target"]["path"] == "weights":
                if "mesh" not in node:
                    fail(f"animation {ai_}: weights channel targets a node without a mesh")
                nt = len(meshes[node["mesh"]]["primitives"][0].get("targets", []))
                if nt == 0:
                    fail(f"animation {ai_}: weights channel on a mesh without morph targets")
                per = 3 if s.get("interpolation") == "CUBICSPLINE" else 1
                if tout["count"] != tin["count"] * nt * per:
                    fail(f"animation {ai_}: {tout['count']} weights for {tin['count']} keyframes x {nt} targets")
            keyframes = max(keyframes, int(tin["count"]))
            duration = max(duration, float(times.max()))
        return keyframes, duration


def check_glb(path: str | Path, name: str | None = None) -> dict:
    """Check a .glb against the glTF 2.0 layout rules; GlbError on the first violation.

    Checks: header and chunk framing (4-byte aligned lengths, BIN last);
    asset.version 2.0; every bufferView inside the buffer, 4-byte aligned,
    vertex-attribute views aligned; every accessor inside its view with an
    offset that is a multiple of its component size; POSITION accessors (base
    and morph targets) carry min and max that equal the data; indices in range;
    all morph targets of a primitive hold the same attributes, the mesh's
    ``weights`` has one entry per target; animation sampler inputs are float
    scalars with min/max, increasing, and weight outputs hold keyframes x
    targets values (x3 for CUBICSPLINE).

    Returns {"vertices", "faces", "targets", "keyframes", "duration", "animations"}.
    """
    gltf, binary = read_glb_json(path)
    check = _GlbChecker(name or str(path), gltf, binary)
    check.buffer_and_views()
    check.accessor_layout()
    meshes = gltf.get("meshes", [])
    if not meshes:
        check.fail("holds no mesh")
    n_vertices = n_faces = n_targets = 0
    for mi, mesh in enumerate(meshes):
        nv, nf, nt = check.mesh(mi, mesh)
        n_vertices, n_faces, n_targets = n_vertices + nv, n_faces + nf, n_targets + nt
    check.scenes()
    keyframes, duration = 0, 0.0
    for ai_, anim in enumerate(gltf.get("animations", [])):
        k, d = check.animation(ai_, anim)
        keyframes, duration = max(keyframes, k), max(duration, d)
    return {
        "vertices": n_vertices,
        "faces": n_faces,
        "targets": n_targets,
        "keyframes": keyframes,
        "duration": duration,
        "animations": len(gltf.get("animations", [])),
    }


def write_meshes(folder: str | Path, vertices: np.ndarray, faces: np.ndarray, progress=None) -> list[Path]:
    """One binary PLY per frame, ``folder/<frame>.ply`` (6 digits), scan vertex order.

    vertices (F, V, 3) metres, faces (T, 3). Returns the paths written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in range(len(vertices)):
        p = folder / f"{f:06d}.ply"
        write_ply(p, vertices[f], faces)
        paths.append(p)
        if progress is not None:
            progress.step()
    return paths


def write_sequence_npz(path: str | Path, vertices: np.ndarray, faces: np.ndarray, fps: float) -> None:
    """One NPZ with ``vertices`` (F, V, 3) float32 metres, ``faces`` (T, 3) int32,
    ``fps`` () float64 and ``frames`` (F,) int32 (frame numbers)."""
    write_npz(
        path,
        vertices=np.asarray(vertices, dtype=np.float32),
        faces=np.asarray(faces, dtype=np.int32),
        fps=np.float64(fps),
        frames=np.arange(len(vertices), dtype=np.int32),
    )


# ------------------------------------------------------------------ every export of a sequence
EXPORT_FORMATS = ("glb", "npz", "ply", "pc2", "mdd", "usd")
DEFAULT_EXPORT = {"formats": list(EXPORT_FORMATS), "glb_max_frames": 100, "usd_normals": True}


def glb_chunks(n_frames: int, max_frames: int) -> list[tuple[int, int]]:
    """[first, last] frame ranges (inclusive) of the .glb files of a sequence.

    One range (the whole sequence) when ``n_frames <= max_frames``; else
    consecutive chunks of ``max_frames`` frames, the last one shorter.
    """
    if max_frames < 1:
        raise MeshtrackError(f"export.glb_max_frames must be >= 1, got {max_frames}")
    return [(a, min(a + max_frames, n_frames) - 1) for a in range(0, n_frames, max_frames)]


class _ExportFiles:
    """The files list of :func:`write_exports`: paths relative to ``out`` with what each holds."""

    def __init__(self, out: Path, log=None):
        self.out, self.log, self.files = out, log, []

    def add(self, path: Path, what: str) -> None:
        self.files.append({"path": str(Path(path).relative_to(self.out)), "what": what})

    def say(self, msg, *args) -> None:
        if self.log:
            self.log.info(msg, *args)


def _export_glb(files: _ExportFiles, vertices, faces, fps, up, max_frames: int, normals: bool, name: str) -> dict:
    """tracked.glb, or glb/tracked_<first>-<last>.glb chunks above ``max_frames``; the summary's "glb"."""
    out, F = files.out, len(vertices)
    ranges = glb_chunks(F, max_frames)
    chunks = []
    for a, b in ranges:
        path = out / "tracked.glb" if len(ranges) == 1 else out / "glb" / f"tracked_{a:06d}-{b:06d}.glb"
        info = write_glb(
            path, vertices[a : b + 1], faces, fps=fps, up=up, normals=normals, name=name, ground=vertices[0]
        )
        chunks.append({"path": str(path.relative_to(out)), "first": a, "last": b, **info})
        files.add(
            path,
            f"animated glTF 2.0 binary, frames {a}-{b}: {info['vertices']} vertices, "
            f"{info['faces']} triangles, {info['targets']} morph targets at {fps:g} fps",
        )
    g = {
        "mode": "single" if len(ranges) == 1 else "chunks",
        "max_frames": max_frames,
        "chunks": chunks,
        "vertices": chunks[0]["vertices"],
        "faces": chunks[0]["faces"],
        "targets": sum(c["targets"] for c in chunks),
    }
    g["choice"] = (
        f"one file, one morph target per frame after the first ({F} frames <= "
        f"export.glb_max_frames = {g['max_frames']})"
        if g["mode"] == "single"
        else f"{len(ranges)} files of at most {g['max_frames']} frames each ({F} frames > "
        f"export.glb_max_frames = {g['max_frames']}): one morph target per frame grows the file "
        "with every frame and viewers blend few targets, so each chunk is a standalone "
        "animation starting at time 0; the point caches and USD hold the whole sequence"
    )
    files.say("export: glb as %s", g["choice"])
    return g


def _export_point_caches(files: _ExportFiles, vertices, faces, fps, placement, formats, name: str) -> int:
    """tracked.obj and tracked.pc2 / tracked.mdd in the Y-up placement; the number of loose vertices."""
    from meshtrack.export.pointcache import loose_vertices, write_mdd, write_obj, write_pc2

    out = files.out
    F, V = vertices.shape[:2]
    R, t = placement[:3, :3].astype(np.float32), placement[:3, 3].astype(np.float32)
    placed = np.asarray(vertices, dtype=np.float32) @ R.T + t  # (F, V, 3) float32
    write_obj(out / "tracked.obj", placed[0], faces, name=name)
    loose = loose_vertices(V, faces)
    files.add(
        out / "tracked.obj",
        f"template for the point caches: {V} vertices in the scan's order, "
        f"{len(faces)} triangles, frame 0, Y up, metres"
        + (
            f" ({len(loose)} vertices no face uses: OBJ importers drop them, "
            "so the caches will not fit the imported mesh)"
            if len(loose)
            else ""
        ),
    )
    if "pc2" in formats:
        write_pc2(out / "tracked.pc2", placed)
        files.add(
            out / "tracked.pc2",
            f"PC2 point cache: {F} samples of {V} points from frame 0, one per frame, "
            "float32, Y up, metres (tracked.obj's vertices)",
        )
    if "mdd" in formats:
        write_mdd(out / "tracked.mdd", placed, fps)
        files.add(
            out / "tracked.mdd",
            f"MDD point cache: {F} frames of {V} points at {fps:g} fps, float32, Y up, metres (tracked.obj's vertices)",
        )
    return int(len(loose))


def write_exports(
    out: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    fps: float,
    *,
    cameras: dict | None = None,
    params: dict | None = None,
    glb_normals: bool = True,
    name: str = "tracked",
    log=None,
) -> dict:
    """Write the export files of a tracked sequence into folder ``out`` (README "exports").

    vertices (F, V, 3) world positions (metres), faces (T, 3), fps > 0;
    cameras: name -> Camera (their mean image-up is the world's up; USD gets
    them as cameras); params: the export config section (formats,
    glb_max_frames, usd_normals; missing keys take DEFAULT_EXPORT's values).

    Files (each format in params["formats"]):
      glb  tracked.glb, or above glb_max_frames frames glb/tracked_<first>-<last>.glb
           chunks of at most glb_max_frames frames (each a standalone animation
           starting at time 0; one morph target per frame stops being practical);
      npz  tracked.npz;  ply  meshes/<frame>.ply;
      pc2  tracked.pc2 + tracked.obj;  mdd  tracked.mdd + tracked.obj, the OBJ and
           the caches in the Y-up placement (Y up, metres, subject on the ground at
           the origin), the matrix in the summary;
      usd  tracked.usdc (meshtrack.export.usd: mesh in world coordinates under a
           root prim holding the same placement, cameras with their intrinsics).

    Returns {"files": [{"path", "what"}], "glb": {...}, "placement": (4, 4) list,
    "formats": [...], "frames", "loose_vertices"}.
    """
    from meshtrack.data.cameras import mean_up

    out = Path(out)
    p = {**DEFAULT_EXPORT, **(params or {})}
    formats = list(p["formats"])
    bad = [f for f in formats if f not in EXPORT_FORMATS]
    if bad:
        raise MeshtrackError(f"export.formats: unknown format(s) {bad}; known: {list(EXPORT_FORMATS)}")
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    F, V = vertices.shape[:2]
    cameras = cameras or {}
    up = mean_up(list(cameras.values())) if cameras else np.array([0.0, 1.0, 0.0])
    placement = y_up_placement(up, vertices[0])
    files = _ExportFiles(out, log)
    summary: dict = {"formats": formats, "frames": F, "placement": placement.tolist(), "glb": None}

    if "glb" in formats:
        summary["glb"] = _export_glb(files, vertices, faces, fps, up, int(p["glb_max_frames"]), glb_normals, name)
    if "npz" in formats:
        write_sequence_npz(out / "tracked.npz", vertices, faces, fps)
        files.add(out / "tracked.npz", f"vertices ({F}, {V}, 3) float32 metres, faces, fps, frames")
    if "ply" in formats:
        files.say("export: writing %d per-frame PLYs", F)
        write_meshes(out / "meshes", vertices, faces)
        files.add(out / "meshes", f"{F} PLY meshes <frame>.ply, scan vertex order, metres")
    if "pc2" in formats or "mdd" in formats:
        summary["loose_vertices"] = _export_point_caches(files, vertices, faces, fps, placement, formats, name)
    if "usd" in formats:
        from meshtrack.export.usd import write_usd

        info = write_usd(
            out / "tracked.usdc",
            vertices,
            faces,
            fps,
            cameras=cameras,
            placement=placement,
            normals=bool(p["usd_normals"]),
        )
        summary["usd"] = info
        files.add(
            out / "tracked.usdc",
            f"USD stage: mesh with {F} time samples at {fps:g} fps, "
            f"{len(info['cameras'])} capture cameras, Y up, metres",
        )
    summary["files"] = files.files
    return summary
