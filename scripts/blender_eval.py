"""Imports a sinew .glb in Blender and writes the evaluated vertex positions of chosen frames.

    blender -b --factory-startup --python scripts/blender_eval.py -- shot.glb FRAMES out.npy

FRAMES: comma-separated sinew frame numbers (e.g. 1001,1003,1010), or "all".
Writes, in sinew's head space (millimetres, +Y up; Blender's Z-up import is undone):
  out.npy                 frames x V x 3 (float64) evaluated skin vertices (the "skin" object)
  out.rest.npy            V x 3 the skin's undeformed (basis) vertices, to match vertex order
  out.<part>.npy          frames x Vp x 3 for each rigid part object "parts/<part>"
  out.<part>.rest.npy     Vp x 3
  out.json                frames, objects, vertex counts, fps, Blender version
The glb's frame rate and first frame come from asset.extras.sinew (written by `sinew export`).
"""
import json
import struct
import sys

import numpy

# Blender 3.4's glTF add-on still uses numpy.bool, which numpy 1.24 removed.
numpy.bool = bool

import bpy  # noqa: E402


def glb_json(path):
    with open(path, "rb") as f:
        magic, _version, _length = struct.unpack("<4sII", f.read(12))
        if magic != b"glTF":
            raise SystemExit(f"{path}: not a binary glTF")
        chunk_length, chunk_type = struct.unpack("<I4s", f.read(8))
        if chunk_type != b"JSON":
            raise SystemExit(f"{path}: first chunk is not JSON")
        return json.loads(f.read(chunk_length))


def to_sinew_mm(points):
    """Blender world (Z up, metres) -> sinew head space (glTF axes, +Y up) in mm."""
    p = numpy.asarray(points, dtype=numpy.float64).reshape(-1, 3)
    return numpy.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1) * 1000.0


def world_vertices(obj, depsgraph):
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    co = numpy.empty(3 * len(mesh.vertices), dtype=numpy.float64)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = numpy.array(ev.matrix_world, dtype=numpy.float64)
    world = co @ m[:3, :3].T + m[:3, 3]
    ev.to_mesh_clear()
    return to_sinew_mm(world)


def rest_vertices(obj):
    co = numpy.empty(3 * len(obj.data.vertices), dtype=numpy.float64)
    obj.data.vertices.foreach_get("co", co)
    return to_sinew_mm(co)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 3:
        raise SystemExit("usage: blender -b --python blender_eval.py -- file.glb FRAMES out.npy")
    glb, frames_arg, out = argv
    info = glb_json(glb).get("asset", {}).get("extras", {}).get("sinew", {})
    fps = float(info.get("fps", 24))
    first = int(info.get("first_frame", 0))
    count = int(info.get("frame_count", 1))
    frames = list(range(first, first + count)) if frames_arg == "all" else [int(f) for f in frames_arg.split(",")]

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    # The importer keys time t at Blender frame t * scene.render.fps: set the solve's rate first.
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    bpy.ops.import_scene.gltf(filepath=glb)

    # Blender 3.4's importer widens a shape key's slider range from the first key only; sinew's
    # weights (R(θ) − R(θ*), AE') are signed, so open every slider to Blender's limits (±10).
    for obj in scene.objects:
        keys = obj.data.shape_keys if obj.type == "MESH" else None
        if keys:
            for kb in keys.key_blocks:
                kb.slider_min = -10.0
                kb.slider_max = 10.0

    meshes = {o.name: o for o in scene.objects if o.type == "MESH"}
    if "skin" not in meshes:  # older importers name skinned objects after the mesh
        skinned = [o for o in meshes.values() if any(m.type == "ARMATURE" for m in o.modifiers)]
        if len(skinned) == 1:
            meshes["skin"] = skinned[0]
    if "skin" not in meshes:
        raise SystemExit(f"no 'skin' object after import (objects: {sorted(meshes)})")
    parts = {name[len("parts/"):]: o for name, o in meshes.items() if name.startswith("parts/")}

    results = {"skin": []}
    for p in parts:
        results[p] = []
    for f in frames:
        t = (f - first) / fps
        blender_frame = t * scene.render.fps
        whole = int(numpy.floor(blender_frame + 1e-9))
        scene.frame_set(whole, subframe=max(0.0, blender_frame - whole))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        results["skin"].append(world_vertices(meshes["skin"], depsgraph))
        for p, o in parts.items():
            results[p].append(world_vertices(o, depsgraph))

    base = out[:-4] if out.endswith(".npy") else out
    numpy.save(base + ".npy", numpy.stack(results["skin"]))
    numpy.save(base + ".rest.npy", rest_vertices(meshes["skin"]))
    for p, o in parts.items():
        numpy.save(f"{base}.{p}.npy", numpy.stack(results[p]))
        numpy.save(f"{base}.{p}.rest.npy", rest_vertices(o))
    with open(base + ".json", "w") as f:
        json.dump({"frames": frames, "fps": fps, "first_frame": first, "blender": bpy.app.version_string,
                   "skin_vertices": len(meshes["skin"].data.vertices),
                   "shape_keys": len(meshes["skin"].data.shape_keys.key_blocks) - 1
                   if meshes["skin"].data.shape_keys else 0,
                   "parts": {p: len(o.data.vertices) for p, o in parts.items()}}, f, indent=1)


main()
