"""Meshes meshcat draws whole: COLLADA (DAE) files converted to coloured triangles.

meshcat's browser-side COLLADA loader places some DAE meshes wrongly: ur5's base
plate and end caps float apart (meshcat-python issue #84), and every
example-robot-data arm whose visuals are DAE is affected. Here trimesh (with
pycollada) reads the DAE, applies its node transforms and units, and the mesh goes
to meshcat as plain triangles with per-vertex colours from the DAE's materials.

Conversions are cached in ``$XDG_CACHE_HOME/pathtrack/meshes`` (default
``~/.cache/pathtrack/meshes``), keyed by the SHA-256 of the DAE file, so a robot's
meshes are converted once per machine (ur5's seven DAEs take about 0.2 s).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np

from pathtrack.viewer._common import PlaybackError, logger

#: Bump when the cached arrays change meaning.
CACHE_VERSION = 1
#: The colour of a mesh whose file gives none (meshcat's default grey).
DEFAULT_RGBA = (178.0, 178.0, 178.0, 255.0)


@dataclasses.dataclass(frozen=True)
class TriangleMesh:
    """A mesh as meshcat's ``TriangularMeshGeometry`` takes it.

    Attributes:
        vertices: Shape ``(V, 3)``, in the mesh file's frame, in [m].
        faces: Vertex indices, shape ``(F, 3)``.
        colors: Per-vertex RGB in [0, 1], shape ``(V, 3)``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray


def cache_dir() -> Path:
    """The folder converted meshes are cached in."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pathtrack" / "meshes"


def load_dae(path: str | os.PathLike[str]) -> TriangleMesh:
    """Read a COLLADA file as coloured triangles (cached by the file's hash).

    Raises:
        PlaybackError: If the file cannot be read or holds no triangles.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise PlaybackError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc
    key = hashlib.sha256(raw).hexdigest()
    cached = cache_dir() / f"{key}.v{CACHE_VERSION}.npz"
    if cached.is_file():
        try:
            with np.load(cached, allow_pickle=False) as data:
                return TriangleMesh(data["vertices"], data["faces"], data["colors"])
        except (OSError, ValueError, KeyError):  # a damaged cache entry: convert again
            logger.info("mesh cache entry %s is damaged; converting %s again", cached, path)
    mesh = _convert(path)
    try:
        from pathtrack._files import write_npz

        cached.parent.mkdir(parents=True, exist_ok=True)
        write_npz(cached, vertices=mesh.vertices, faces=mesh.faces, colors=mesh.colors)
    except Exception as exc:  # noqa: BLE001 - a cache that cannot be written is not an error
        logger.info("cannot cache the converted mesh %s: %s", path, exc)
    return mesh


def _convert(path: Path) -> TriangleMesh:
    import trimesh

    try:
        scene = trimesh.load(str(path), force="scene")
    except Exception as exc:  # noqa: BLE001 - trimesh and pycollada raise anything
        raise PlaybackError(f"cannot read the COLLADA mesh {path}: {exc}") from exc
    if scene.units not in (None, "meters", "m"):
        scene = scene.convert_units("meters")  # three.js's COLLADA loader scales too
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry[name]
        if not isinstance(geometry, trimesh.Trimesh) or not len(geometry.faces):
            continue
        vertices = trimesh.transform_points(geometry.vertices, transform)
        visual = geometry.visual
        if hasattr(visual, "to_color"):  # materials (and textures) to colours
            visual = visual.to_color()
        rgba = np.atleast_2d(np.asarray(getattr(visual, "vertex_colors", DEFAULT_RGBA),
                                        dtype=float))
        if rgba.shape[-1] < 3 or rgba.shape[0] not in (1, len(vertices)):
            rgba = np.atleast_2d(DEFAULT_RGBA)
        colors = np.broadcast_to(rgba[:, :3] / 255.0, (len(vertices), 3))  # one colour, or one each
        parts.append((vertices, np.asarray(geometry.faces), colors))
    if not parts:
        raise PlaybackError(f"the COLLADA mesh {path} holds no triangles")
    offsets = np.cumsum([0] + [len(v) for v, _, _ in parts[:-1]])
    return TriangleMesh(
        vertices=np.concatenate([v for v, _, _ in parts]).astype(np.float32),
        faces=np.concatenate([f + o for (_, f, _), o in zip(parts, offsets, strict=True)])
        .astype(np.uint32),
        colors=np.concatenate([c for _, _, c in parts]).astype(np.float32),
    )
