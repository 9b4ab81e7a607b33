# Run by tests/host/stages/export_clients_test.cpp as
#   blender -b --factory-startup --python blender_import_glb.py -- FILE.glb OUT.json FPS FRAME [FRAME ...]
# Imports the glb with Blender's own glTF importer and writes what a user of the file would see:
# the armature's bone count, the action, the shape keys, whether colours came through, and the
# evaluated (depsgraph: armature + shape keys) mesh at the given frames of our motion (frame 0 =
# the first key), converted back from Blender's Z-up to glTF's +Y up: (x, y, z)_gltf = (x, z, -y)_blender.
import json
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
glb, out, fps, frames = args[0], args[1], float(args[2]), [int(a) for a in args[3:]]

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
# The importer turns key times into frames with the scene's rate: ours, so key f lands on a frame.
scene.render.fps = int(round(fps))
scene.render.fps_base = scene.render.fps / fps
# Shading "SMOOTH": Debian's Blender 3.4 importer fails on the default "NORMALS" guess with the
# packaged numpy (np.bool was removed); smooth shading keeps the file's normals as they are.
bpy.ops.import_scene.gltf(filepath=glb, import_shading="SMOOTH")

armatures = [o for o in scene.objects if o.type == "ARMATURE"]
meshes = [o for o in scene.objects if o.type == "MESH"]
report = {"armatures": len(armatures), "meshes": len(meshes)}
arm, obj = armatures[0], meshes[0]
report["bones"] = len(arm.data.bones)
report["bone_names"] = [b.name for b in arm.data.bones]
action = arm.animation_data.action if arm.animation_data else None
report["action"] = action.name if action else ""
report["action_frame_range"] = list(action.frame_range) if action else []
keys = obj.data.shape_keys
report["shape_keys"] = [k.name for k in keys.key_blocks] if keys else []
report["shape_key_action"] = bool(keys and keys.animation_data and keys.animation_data.action)
report["colour_attributes"] = [a.name for a in obj.data.color_attributes]
# The baked atlas (when the file has one): the image textures of the mesh's materials, with sizes.
report["image_textures"] = [[n.image.name, list(n.image.size)] for mat in obj.data.materials if mat and mat.use_nodes
                            for n in mat.node_tree.nodes if n.type == "TEX_IMAGE" and n.image]
report["uv_layers"] = [u.name for u in obj.data.uv_layers]
# What feeds each material's Principled BSDF Base Color: the image texture alone, or a node that
# mixes it with the vertex colours (the importer multiplies them when the file has COLOR_0).
report["base_colour_from"] = [
    (n.inputs["Base Color"].links[0].from_node.type if n.inputs["Base Color"].is_linked else "")
    for mat in obj.data.materials if mat and mat.use_nodes
    for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
report["rest"] = [[v.co.x, v.co.z, -v.co.y] for v in obj.data.vertices]

start = int(round(action.frame_range[0])) if action else 0
report["frames"] = {}
for f in frames:
    scene.frame_set(start + f)
    deps = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(deps)
    mesh = ev.to_mesh()
    m = ev.matrix_world
    pts = []
    for v in mesh.vertices:
        w = m @ v.co
        pts.append([w.x, w.z, -w.y])
    report["frames"][str(f)] = pts
    ev.to_mesh_clear()

with open(out, "w") as fh:
    json.dump(report, fh)
