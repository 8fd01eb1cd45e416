# Imports a motion into Blender as a user would, headless, and writes what Blender made of it:
# the armature's bones, the action's frame range and every bone's world head position at
# a few frames, in Waymark's axes (Y up) and metres.
#
#   blender -b --factory-startup --python scripts/blender-import.py -- MOTION OUT.json [FRAMES]
#
# MOTION is a .bvh (read in centimetres, as `waymark generate` writes it by default), .fbx or
# .glb; FRAMES is a comma list of 0-based frame numbers (default 0). Exit status 1 when
# Blender cannot import the file or makes no armature of it.
import builtins
import json
import sys

import bpy

# Blender 3.4's BVH importer opens files with mode "rU", which Python 3.11 (Debian 12's) no
# longer accepts: without this, Debian's Blender cannot import any BVH.
_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if len(argv) < 2:
    print("usage: blender -b --factory-startup --python blender-import.py -- MOTION OUT.json [FRAMES]")
    sys.exit(2)
path, out = argv[0], argv[1]
frames = [int(f) for f in argv[2].split(",")] if len(argv) > 2 else [0]

# An empty scene at the motions' 30 fps.
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 30
scene.render.fps_base = 1.0

try:
    lower = path.lower()
    if lower.endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, frame_start=0, use_fps_scale=False,
                                update_scene_fps=False, update_scene_duration=True)
    elif lower.endswith(".fbx"):
        bpy.ops.import_scene.fbx(filepath=path)
    elif lower.endswith(".glb") or lower.endswith(".gltf"):
        bpy.ops.import_scene.gltf(filepath=path)
    else:
        raise RuntimeError("unsupported file type")
except Exception as e:  # noqa: BLE001 - any importer failure is the answer
    print("blender-import: %s: %s" % (path, e))
    sys.exit(1)

arms = [o for o in scene.objects if o.type == "ARMATURE"]
if not arms:
    print("blender-import: %s: no armature was made" % path)
    sys.exit(1)
arm = arms[0]
action = arm.animation_data.action if arm.animation_data else None
start = int(round(action.frame_range[0])) if action else 0
result = {
    "file": path,
    "bones": [b.name for b in arm.data.bones],
    "frame_range": list(action.frame_range) if action else None,
    "fps": scene.render.fps / scene.render.fps_base,
    "frames": {},
}
for f in frames:
    scene.frame_set(start + f)
    heads = {}
    for pb in arm.pose.bones:
        h = arm.matrix_world @ pb.head
        heads[pb.name] = [h.x, h.z, -h.y]  # Blender's Z up back to Waymark's Y up
    result["frames"][str(f)] = heads
with open(out, "w") as fo:
    json.dump(result, fo, indent=1)
print("blender-import: %s: %d bones, frames %s" % (path, len(result["bones"]), result["frame_range"]))
