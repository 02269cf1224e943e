"""Builds the metal/roughness sphere grid in Blender and exports it with Blender's own glTF
exporter: assets/gltf/sphere_grid.glb (issue 21, items 7 and 8). Runs inside Blender:

    blender -b --factory-startup -P tools/cycles/make_sphere_grid.py -- [OUT.glb]

The grid is assets/scenes/material_grid.toml's: metallic 0 → 1 bottom to top, roughness
0 → 1 left to right, spheres 2.4 apart, albedo (0.90, 0.45, 0.10) linear. Each sphere is an
ico sphere of 5 subdivisions (as compare.py makes builtin:icosphere), shaded smooth, with one
Principled BSDF material whose base colour, metallic and roughness the exporter writes as
glTF factors. No lights and no camera: the scenes that use the file
(assets/scenes/gltf_sphere_grid.toml) bring their own, as the OBJ comparison's do.
Blender is z up and glTF y up; the exporter converts (+Y up), so ours (x, y, 0) is Blender's
(x, 0, y).
"""
import os
import sys

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
out = argv[0] if argv else os.path.join(ROOT, "assets/gltf/sphere_grid.glb")

bpy.ops.wm.read_factory_settings(use_empty=True)
steps = [0.0, 0.25, 0.5, 0.75, 1.0]
for row, metallic in enumerate(steps):
    for col, roughness in enumerate(steps):
        x, y = -4.8 + 2.4 * col, -4.8 + 2.4 * row
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=5, radius=1.0, location=(x, 0.0, y))
        ob = bpy.context.active_object
        ob.name = f"sphere m{metallic:.2f} r{roughness:.2f}"
        for poly in ob.data.polygons:
            poly.use_smooth = True
        m = bpy.data.materials.new(f"m{metallic:.2f} r{roughness:.2f}")
        m.use_nodes = True
        bsdf = m.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (0.90, 0.45, 0.10, 1.0)
        bsdf.inputs["Metallic"].default_value = metallic
        bsdf.inputs["Roughness"].default_value = roughness
        ob.data.materials.append(m)

os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
bpy.ops.export_scene.gltf(filepath=out, export_format="GLB", export_yup=True,
                          export_apply=True, export_lights=False, export_cameras=False)
print(f"make_sphere_grid.py: wrote {out}")
