"""Import a CAMS GLB into Blender headless and check its animation (frame range, shape keys).

Run: ``blender -b --python tools/check_glb_in_blender.py -- FILE.glb FRAMES`` (Debian's
``blender`` package works). Prints the scene's frame range, the hand's shape-key count and the
parts' keyed frames, and exits 1 when the animation does not cover FRAMES frames.
"""

import sys

import bpy  # type: ignore[import-not-found]
import numpy

# Debian's Blender 3.4 glTF importer still says numpy.bool, which numpy 1.24 (Debian's) removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool

path, frames = sys.argv[sys.argv.index("--") + 1], int(sys.argv[sys.argv.index("--") + 2])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
scene = bpy.context.scene
actions = list(bpy.data.actions)
ranges = [tuple(action.frame_range) for action in actions]
first = min(r[0] for r in ranges)
last = max(r[1] for r in ranges)
hand = next(o for o in scene.objects if o.type == "MESH" and o.data.shape_keys is not None)
keys = len(hand.data.shape_keys.key_blocks)
print(f"actions {len(actions)}, frame range {first:.0f}..{last:.0f}, hand shape keys {keys}")
# glTF times are seconds; Blender keys them at its scene rate (24 fps by default).
seconds = (frames - 1) / 30.0
expected_last = first + seconds * scene.render.fps / scene.render.fps_base
ok = abs(last - expected_last) < 1.0 and keys >= frames
print("OK" if ok else f"MISMATCH: expected the last key near {expected_last:.1f}")
sys.exit(0 if ok else 1)
