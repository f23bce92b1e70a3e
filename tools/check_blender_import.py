"""Checks that Blender's own BVH importer reads a BVH file written by gesturegru.

Run inside Blender (optional check, Debian's `blender` package; see docs/predict.md):

    blender -b --factory-startup --python-exit-code 1 --python tools/check_blender_import.py -- FILE.bvh

It imports FILE.bvh as an armature and compares, against the file's own header, the bone names
(every ROOT/JOINT, in order), the frame count, the frame time and the number of keyframes of every
animated bone. Exit status 0 when all match, 1 otherwise (one line per mismatch on stderr).

Blender 3.4's importer opens the file with mode 'rU', which Python 3.11 rejects ("invalid mode"),
so builtins.open is wrapped to read 'rU' as 'r' (universal newlines are the default in Python 3).
"""
import builtins
import re
import sys

import bpy
from bpy_extras.io_utils import axis_conversion

_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    if isinstance(mode, str) and "U" in mode:
        mode = mode.replace("U", "") or "r"
    return _open(file, mode, *args, **kwargs)


builtins.open = _open_without_u

from io_anim_bvh import import_bvh  # noqa: E402  (after the patch, which it needs)


def header_of(path):
    """Joint names, frame count and frame time as written in the file."""
    names, frames, frame_time = [], None, None
    with _open(path, "r") as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            if words[0] in ("ROOT", "JOINT"):
                names.append(words[1])
            elif words[0] == "Frames:":
                frames = int(words[1])
            elif line.strip().startswith("Frame Time:"):
                frame_time = float(line.split(":", 1)[1])
                break
    return names, frames, frame_time


def main(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    if len(args) != 1:
        print("usage: blender -b --python tools/check_blender_import.py -- FILE.bvh", file=sys.stderr)
        return 1
    path = args[0]
    names, frames, frame_time = header_of(path)
    problems = []
    if frames is None or frame_time is None:
        problems.append("%s: no 'Frames:' / 'Frame Time:' lines" % path)
        frames, frame_time = frames or 0, frame_time or 0.0

    before = set(bpy.data.objects.keys())
    # The import operator's default axes (BVH: Y up, -Z forward).
    global_matrix = axis_conversion(from_forward="-Z", from_up="Y").to_4x4()
    import_bvh.load(bpy.context, path, target="ARMATURE", rotate_mode="NATIVE", global_matrix=global_matrix,
                    update_scene_fps=True, update_scene_duration=True,
                    report=lambda kind, text: print(kind, text))
    created = [bpy.data.objects[n] for n in bpy.data.objects.keys() if n not in before]
    armatures = [o for o in created if o.type == "ARMATURE"]
    if len(armatures) != 1:
        problems.append("expected one armature, the import made %d" % len(armatures))
    else:
        arm = armatures[0]
        bones = [b.name for b in arm.data.bones]
        if bones != names:
            problems.append("bones %s differ from the file's joints %s" % (bones, names))
        action = arm.animation_data.action if arm.animation_data else None
        if action is None:
            problems.append("the armature has no animation")
        else:
            start, end = action.frame_range
            imported = int(round(end - start)) + 1
            if frames > 1 and imported != frames:
                problems.append("animation spans %d frames, the file has %d" % (imported, frames))
            # Every animated bone gets one keyframe per file frame.
            pattern = re.compile(r'pose\.bones\["(.+)"\]')
            for curve in action.fcurves:
                match = pattern.match(curve.data_path)
                if match and len(curve.keyframe_points) != frames:
                    problems.append("%s: %d keyframes, the file has %d frames" %
                                    (curve.data_path, len(curve.keyframe_points), frames))
                    break
        scene = bpy.context.scene
        fps = scene.render.fps / scene.render.fps_base
        if frame_time > 0 and abs(fps * frame_time - 1.0) > 1e-3:
            problems.append("scene runs at %.4f fps, the file's frame time is %.6f s" % (fps, frame_time))
        print("blender import: %s: %d bones, %d frames at %.4f fps" % (path, len(bones), frames, fps))

    for p in problems:
        print("blender import check failed: " + p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
