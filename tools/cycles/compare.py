"""Renders one of our TOML scenes in Blender Cycles and with pbrcl at the same size, and compares
them (issue 6, item 3). Runs inside Blender:

    blender -b --factory-startup -P tools/cycles/compare.py -- SCENE.toml --name NAME \
        [--width 160] [--height 160] [--samples 128] [--single-light] [--environment PATH] \
        [--compensation off|on|both] [--pbrcl target/release/pbrcl] [--out docs/img]

What is matched (our world is y up, Blender's z up: blender (x, y, z) = ours (x, −z, y), the
mapping under which Blender's equirectangular Environment Texture reads a map as
glsl/ibl_common.glsl does):
- camera: position/look_at (or rotation_deg), vertical field of view or orthographic height,
  clip planes;
- directional lights: a Sun of strength = our intensity (both are irradiance, W/m²), angle 0;
- environment: the same .hdr file on the world (or a uniform world for builtin:uniform) at the
  same intensity; without one, the world shows our background colour to camera rays only and
  lights nothing (our background is a clear colour, not a light);
- meshes: builtin:icosphere = Blender's ico sphere with the same vertex count, smooth; OBJ files
  imported with forward −Z / up Y, winding made consistent (ours shades flipped faces
  two-sided), centred on their bounding box and scaled to `fit` / diagonal as
  MeshRenderer::fitted does;
- materials: Principled BSDF, base colour = albedo (linear), metallic, roughness =
  max(roughness, 0.045) (both perceptual: α = r²), specular 0.5 (F0 = 0.04), Multiscatter GGX;
- film: box pixel filter of 1 px (our 4× MSAA is a box), no denoising, no adaptive sampling,
  seed fixed, view transform
  "Standard" with look None, exposure 0, written as linear EXR; this script then applies our own
  tone curve (exposure, Narkowicz ACES, sRGB — glsl/tonemap.glsl) to Cycles' linear radiance, so
  both images go through the identical curve and only the light transport differs.

Cycles' three EXRs (two seeds and the coverage pass) are cached in --cache (default
tools/cycles/cache, git-ignored) under a key of the derived scene as Cycles sees it, the size,
samples, --direct-only, --cycles-distribution and the source of build_cycles: a rerun after a
change on our side only renders ours (--cached-only refuses to render Cycles at all).
`--ours KEY=VALUE` sets a [settings] key of our render only (e.g. diffuse="burley"),
`--cycles-distribution GGX` gives Principled single-scatter GGX instead of Multiscatter GGX, and
`--no-image` skips the side-by-side PNG.

`--direct-only` sets Cycles' max bounces to 0 (no global illumination; shadows and occlusion
stay), which splits the gap into what GI adds and what the shading model does.

`--single-light` keeps the first directional light of the scene and sets our ambient hemisphere
to zero (the material grid "under one directional light"). `--environment` replaces the scene's
lights and ambient by an environment (e.g. builtin:uniform, the white furnace). Our render uses a
derived TOML written into the work folder (paths made absolute).

Writes docs/img/cycles_NAME[_comp_on|_comp_off].png (ours | Cycles | |Δ| × 4) and appends the
numbers to docs/img/cycles_results.json: mean |Δ| of display values (0–1) over the frame and
over the pixels fully covered by geometry, per channel, the signed mean (ours − Cycles) and the
noise floor (two Cycles renders of different seeds). It leaves the display images in the work
folder (NAME_pair.npz) for tools/cycles/flip.py, which adds FLIP to the same JSON.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
import tomllib

import bpy
import numpy as np
from mathutils import Matrix, Vector

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def fail(msg):
    print(f"compare.py: error: {msg}", file=sys.stderr)
    sys.exit(2)


# ---------------------------------------------------------------------------------------------
# Our conventions


def to_blender(v):
    """Our y-up world → Blender's z-up one."""
    return Vector((v[0], -v[2], v[1]))


def aces(x):
    x = x * 0.6
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def srgb(c):
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(np.maximum(c, 0.0), 1.0 / 2.4) - 0.055)


def display(radiance, exposure):
    return srgb(aces(radiance * exposure))


def euler_zyx(deg):
    """glam's DQuat::from_euler(ZYX, z, y, x) as a 3×3 matrix: Rz · Ry · Rx."""
    x, y, z = (math.radians(a) for a in deg)
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def actor_rotation(a, at):
    """Our actor's world rotation (3×3, columns = local axes in our world) and position."""
    pos = np.array(a.get("position", [0.0, 0.0, 0.0]), dtype=float)
    if "look_at" in a:
        target = np.array(a["look_at"], dtype=float)
        f = target - pos
        if np.linalg.norm(f) < 1e-12:
            fail(f"{at}: look_at equals position")
        f /= np.linalg.norm(f)
        up = np.array([0.0, 0.0, 1.0]) if np.linalg.norm(np.cross(f, [0, 1, 0])) < 1e-6 else np.array([0.0, 1.0, 0.0])
        r = np.cross(f, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        return np.column_stack([r, u, -f]), pos
    if "rotation_deg" in a:
        return euler_zyx(a["rotation_deg"]), pos
    return np.eye(3), pos


def blender_matrix(rot, pos, scale=1.0):
    """A Blender world matrix from our rotation (columns in our world) and position."""
    cols = [to_blender(rot[:, k]) * scale for k in range(3)]
    p = to_blender(pos)
    return Matrix(
        (
            (cols[0].x, cols[1].x, cols[2].x, p.x),
            (cols[0].y, cols[1].y, cols[2].y, p.y),
            (cols[0].z, cols[1].z, cols[2].z, p.z),
            (0.0, 0.0, 0.0, 1.0),
        )
    )


# ---------------------------------------------------------------------------------------------
# A small TOML writer for the derived scene


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def write_toml(d, path):
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.append(f"[{k}]")
            out += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
            out.append("")
    for table in ("actor", "gltf"):
        for a in d.get(table, []):
            out.append(f"[[{table}]]")
            out += [f"{kk} = {toml_value(vv)}" for kk, vv in a.items()]
            out.append("")
    with open(path, "w") as f:
        f.write("\n".join(out))


def derived_scene(scene, base, args):
    """Our scene as compared: the options applied, paths absolute."""
    d = json.loads(json.dumps(scene))  # deep copy
    if args.single_light or args.environment:
        d.setdefault("settings", {})
        d["settings"]["ambient_sky"] = [0.0, 0.0, 0.0]
        d["settings"]["ambient_ground"] = [0.0, 0.0, 0.0]
    if args.single_light:
        actors, kept = [], False
        for a in d.get("actor", []):
            if "light" in a:
                if kept or a["light"].get("kind", "directional") != "directional":
                    continue
                kept = True
            actors.append(a)
        if not kept:
            fail(f"{args.scene}: --single-light, but the scene has no directional light")
        d["actor"] = actors
    if args.environment:
        d["actor"] = [a for a in d.get("actor", []) if "light" not in a]
        d["environment"] = {"path": args.environment, "intensity": 1.0, "skybox": True}
    env = d.get("environment")
    if env is not None:
        p = env["path"]
        if not p.startswith("builtin:"):
            env["path"] = os.path.normpath(os.path.join(base, p))
    for i, g in enumerate(d.get("gltf", [])):
        g["path"] = os.path.normpath(os.path.join(base, g["path"]))
        if "fit" in g or isinstance(g.get("scale", 1.0), list):
            fail(f"{args.scene}: gltf[{i}]: fit and per-axis scale are not exported: give position and a uniform scale")
    for a in d.get("actor", []):
        m = a.get("mesh")
        if m and not (m["path"].startswith("builtin:") or m["path"].startswith("embedded:")):
            m["path"] = os.path.normpath(os.path.join(base, m["path"]))
        if a.get("children"):
            fail(f"{args.scene}: actor {a.get('name', '?')}: children are not exported to Cycles")
    return d


# ---------------------------------------------------------------------------------------------
# The Cycles scene


def import_gltf(d):
    """The scene's [[gltf]] files through Blender's own glTF importer (issue 21, item 8): the
    file's nodes, meshes with their own normals, materials (Principled BSDF as the importer
    makes it: textures, factors, alpha, emission) and KHR_lights_punctual lights. Light units
    as ours: the importer's COMPAT mode makes a Sun's strength the glTF intensity (irradiance,
    W/m², as ours) and a point or spot light's power 4π × the intensity (ours is radiant
    intensity, W/sr, over d²); lights are made punctual (radius 0) as glTF's are. The importer
    converts glTF's y up to Blender's z up, the mapping this script uses; [[gltf]]'s position
    and uniform scale go on an empty above the file's root nodes."""
    sc = bpy.context.scene
    if d.get("gltf") and not hasattr(np, "bool"):
        # Blender 3.4's importer (gltf2_blender_mesh.py) still says np.bool, which numpy 1.24
        # (Debian 12's python3-numpy) removed: give the alias back for this process.
        np.bool = bool
    for i, g in enumerate(d.get("gltf", [])):
        before = set(bpy.data.objects)
        bpy.ops.import_scene.gltf(filepath=g["path"], convert_lighting_mode="COMPAT",
                                  import_shading="NORMALS")
        new = [o for o in bpy.data.objects if o not in before]
        root = bpy.data.objects.new(f"gltf {i}", None)
        sc.collection.objects.link(root)
        root.matrix_world = (Matrix.Translation(to_blender(np.array(g.get("position", [0.0, 0.0, 0.0]), dtype=float)))
                             @ Matrix.Scale(float(g.get("scale", 1.0)), 4))
        for o in new:
            if o.parent is None:
                o.parent = root
            if o.type == "LIGHT":
                o.data.shadow_soft_size = 0.0
            if o.type == "MESH":
                for m in o.data.materials:
                    if m and m.node_tree:
                        for node in m.node_tree.nodes:
                            if node.type == "BSDF_PRINCIPLED":
                                node.distribution = "MULTI_GGX"
        if sc.camera is None:
            cams = [o for o in new if o.type == "CAMERA"]
            if cams:
                sc.camera = cams[0]


def build_cycles(d, args, work):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = args.samples
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    cy.seed = 1
    if args.direct_only:
        # No global illumination: the first hit's lights / world only (shadows stay).
        cy.max_bounces = 0
    sc.render.resolution_x = args.width
    sc.render.resolution_y = args.height
    sc.render.resolution_percentage = 100
    sc.render.film_transparent = False  # Cycles draws its own background; coverage is a 2nd pass
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"
    sc.render.image_settings.color_mode = "RGBA"
    sc.render.threads_mode = "AUTO"

    settings = d.get("settings", {})
    world = bpy.data.worlds.new("world")
    sc.world = world
    world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    env = d.get("environment")
    if env is None or not env.get("skybox", True):
        # Camera rays see our background colour; other rays see black (env is None) or the map.
        light_path = nt.nodes.new("ShaderNodeLightPath")
        seen = nt.nodes.new("ShaderNodeBackground")
        b = settings.get("background", [0.18, 0.19, 0.21])
        seen.inputs["Color"].default_value = (b[0], b[1], b[2], 1.0)
        mix = nt.nodes.new("ShaderNodeMixShader")
        nt.links.new(light_path.outputs["Is Camera Ray"], mix.inputs["Fac"])
        nt.links.new(bg.outputs["Background"], mix.inputs[1])
        nt.links.new(seen.outputs["Background"], mix.inputs[2])
        nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    if env is None:
        # Nothing lights the scene but its lights (the ambient hemisphere is zeroed).
        amb = settings.get("ambient_sky", [0.30, 0.32, 0.36])
        if any(amb) or any(settings.get("ambient_ground", [0.08, 0.07, 0.06])):
            fail(f"{args.scene}: an ambient hemisphere has no Cycles counterpart here: use --single-light or --environment")
        bg.inputs["Strength"].default_value = 0.0
    elif env["path"] == "builtin:uniform":
        bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        bg.inputs["Strength"].default_value = env.get("intensity", 1.0)
    elif env["path"].startswith("builtin:"):
        fail(f"[environment] path = {env['path']}: only builtin:uniform is exported")
    else:
        tex = nt.nodes.new("ShaderNodeTexEnvironment")
        tex.image = bpy.data.images.load(env["path"])
        tex.image.colorspace_settings.name = "Linear"
        tex.interpolation = "Linear"
        nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
        bg.inputs["Strength"].default_value = env.get("intensity", 1.0)

    cam_found = False
    for i, a in enumerate(d.get("actor", [])):
        at = f"actor[{i}] ({a.get('name', '')})"
        rot, pos = actor_rotation(a, at)
        if "camera" in a:
            c = a["camera"]
            cam = bpy.data.cameras.new("camera")
            cam.sensor_fit = "VERTICAL"
            if c.get("projection", "perspective") == "orthographic":
                cam.type = "ORTHO"
                cam.ortho_scale = c.get("height", 2.0)
            else:
                cam.type = "PERSP"
                cam.angle_y = math.radians(c.get("fov_deg", 45.0))
            cam.clip_start = c.get("near", 0.05)
            cam.clip_end = c.get("far", 100.0)
            ob = bpy.data.objects.new("camera", cam)
            sc.collection.objects.link(ob)
            ob.matrix_world = blender_matrix(rot, pos)
            sc.camera = ob
            cam_found = True
        if "light" in a:
            l = a["light"]
            kind = l.get("kind", "directional")
            if kind == "directional":
                light = bpy.data.lights.new("sun", "SUN")
                light.energy = l.get("intensity", 1.0)
                light.angle = 0.0
            elif kind in ("point", "spot"):
                # Ours: radiant intensity I (W/sr) over d²; Blender's point and spot power P
                # gives I = P / 4π inside the cone (a spot is a masked point light).
                light = bpy.data.lights.new(kind, kind.upper())
                light.energy = 4.0 * math.pi * l.get("intensity", 1.0)
                light.shadow_soft_size = 0.0
                if kind == "spot":
                    inner = math.radians(l.get("inner_deg", 0.0))
                    outer = math.radians(l.get("outer_deg", 45.0))
                    # As Blender's glTF importer maps KHR_lights_punctual's cone; Blender's
                    # blend is a smoothstep, ours glTF's squared linear ramp (close, not equal).
                    light.spot_size = 2.0 * outer
                    light.spot_blend = 1.0 - inner / outer
            else:
                fail(f"{at}: light kind {kind} is not exported")
            light.color = l.get("color", [1.0, 1.0, 1.0])
            ob = bpy.data.objects.new(kind, light)
            sc.collection.objects.link(ob)
            # Ours shines along the actor's −z, Blender's Sun and Spot along local −Z: same axes.
            ob.matrix_world = blender_matrix(rot, pos)
        if "mesh" in a:
            m = a["mesh"]
            p = m["path"]
            if p == "builtin:icosphere":
                bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=5, radius=1.0)
                ob = bpy.context.active_object
                centre, diag = Vector((0, 0, 0)), 2.0 * math.sqrt(3.0)
            elif p.startswith("builtin:") or p.startswith("embedded:"):
                fail(f"{at}: mesh {p} is not exported (use builtin:icosphere or an OBJ file)")
            else:
                bpy.ops.wm.obj_import(filepath=p, forward_axis="NEGATIVE_Z", up_axis="Y")
                ob = bpy.context.selected_objects[0]
                # Scans carry faces of flipped winding (the decimated Stanford dragons); our
                # renderer shades them two-sided with a consistency test (glsl/pbr.frag), Blender
                # would average opposed face normals into dark specks: make the winding
                # consistent first.
                bpy.context.view_layer.objects.active = ob
                bpy.ops.object.mode_set(mode="EDIT")
                bpy.ops.mesh.select_all(action="SELECT")
                bpy.ops.mesh.normals_make_consistent(inside=False)
                bpy.ops.object.mode_set(mode="OBJECT")
                vs = np.array([v.co[:] for v in ob.data.vertices])
                lo, hi = vs.min(axis=0), vs.max(axis=0)
                centre, diag = Vector(((lo + hi) / 2).tolist()), float(np.linalg.norm(hi - lo))
            for poly in ob.data.polygons:
                poly.use_smooth = True
            ob.data.transform(Matrix.Translation(-centre))
            s = m.get("fit", None)
            scale = (s / diag) if s is not None and diag > 0 else 1.0
            sc_ = a.get("scale", 1.0)
            if isinstance(sc_, list):
                fail(f"{at}: per-axis scale is not exported")
            ob.matrix_world = blender_matrix(rot, pos, scale * sc_)
            mat = a.get("material", {})
            for key in ("albedo_map", "metallic_map", "roughness_map", "ao_map", "normal_map"):
                if key in mat:
                    fail(f"{at}: material.{key}: texture maps are not exported")
            bm = bpy.data.materials.new("m")
            bm.use_nodes = True
            bsdf = bm.node_tree.nodes["Principled BSDF"]
            bsdf.distribution = "MULTI_GGX"
            alb = mat.get("albedo", [0.8, 0.8, 0.8])
            bsdf.inputs["Base Color"].default_value = (alb[0], alb[1], alb[2], 1.0)
            bsdf.inputs["Metallic"].default_value = mat.get("metallic", 0.0)
            bsdf.inputs["Roughness"].default_value = max(mat.get("roughness", 0.5), 0.045)
            bsdf.inputs["Specular"].default_value = 0.5
            ob.data.materials.clear()
            ob.data.materials.append(bm)
    import_gltf(d)
    if not cam_found and sc.camera is None:
        fail(f"{args.scene}: no camera actor")


def add_ground(d):
    """[settings] ground = "shadow" as ours places it (src/render/shadow/ground.rs): a plane under
    the world box of every mesh (each mesh's own box through its matrix, joined), centred on it
    at its lowest point (our y, Blender's z), 12 bounding radii (half the box's diagonal) to each
    side, made a Cycles shadow catcher (ours draws the shadow as black over the background with
    Cycles' catcher ratio). Outside build_cycles so the other scenes' cache keys stay."""
    mode = d.get("settings", {}).get("ground", "none")
    if mode == "none":
        return
    if mode != "shadow":
        fail(f'[settings] ground = "{mode}": only "shadow" (a shadow catcher) is exported to Cycles')
    bpy.context.view_layer.update()  # bound_box and matrix_world are stale until evaluated
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if not meshes:
        return
    corners = np.array([(o.matrix_world @ Vector(c))[:] for o in meshes for c in o.bound_box])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    half = 12.0 * max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]))
    ob = bpy.context.active_object
    ob.scale = (half, half, 1.0)
    ob.is_shadow_catcher = True


def env_label(d):
    env = d.get("environment")
    if env is None:
        return None
    p = env["path"]
    return p if p.startswith("builtin:") else os.path.relpath(p, ROOT)


def load_pixels(path):
    img = bpy.data.images.load(path)
    w, h = img.size
    a = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[::-1]  # top row first
    bpy.data.images.remove(img)
    return a


def save_png(rgb, path):
    h, w, _ = rgb.shape
    img = bpy.data.images.new("out", w, h, alpha=True)
    img.colorspace_settings.name = "Non-Color"  # values are display-encoded already
    rgba = np.concatenate([np.clip(rgb, 0, 1), np.ones((h, w, 1))], axis=-1)[::-1]
    img.pixels[:] = rgba.astype(np.float32).ravel()
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


def heat(delta):
    """|Δ| per pixel (max over channels) × 4, black → red → yellow → white."""
    m = np.clip(delta.max(axis=-1) * 4.0, 0, 1)
    return np.stack([np.clip(3 * m, 0, 1), np.clip(3 * m - 1, 0, 1), np.clip(3 * m - 2, 0, 1)], axis=-1)


def cache_key(d, args):
    """The cache key of a Cycles render: everything Cycles' image depends on (the derived scene,
    the size, samples, --direct-only and the source of build_cycles), hashed."""
    import hashlib
    import inspect

    inputs = {
        "scene": {k: v for k, v in d.items() if k != "settings"} | {
            "settings": {k: v for k, v in d.get("settings", {}).items() if k in CYCLES_SETTINGS}},
        "size": [args.width, args.height],
        "samples": args.samples,
        "direct_only": args.direct_only,
        **({"distribution": args.cycles_distribution} if args.cycles_distribution != "MULTI_GGX" else {}),
        "build_cycles": inspect.getsource(build_cycles),
    }
    if d.get("settings", {}).get("ground", "none") != "none":
        inputs["add_ground"] = inspect.getsource(add_ground)
    if d.get("gltf"):
        inputs["import_gltf"] = inspect.getsource(import_gltf)
        inputs["gltf_sha256"] = [hashlib.sha256(open(g["path"], "rb").read()).hexdigest() for g in d["gltf"]]
    digest = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:16]
    stem = os.path.splitext(os.path.basename(args.scene))[0] + ("_direct" if args.direct_only else "")
    stem += "_ggx" if args.cycles_distribution == "GGX" else ""
    return f"{stem}_{args.width}x{args.height}_{args.samples}spp_{digest}", inputs


# [settings] keys Cycles sees (the rest shape only our render, e.g. the shading-model options).
CYCLES_SETTINGS = ("exposure", "background", "ambient_sky", "ambient_ground", "ground")


# ---------------------------------------------------------------------------------------------


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="compare.py")
    ap.add_argument("scene")
    ap.add_argument("--name", required=True)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=160)
    ap.add_argument("--samples", type=int, default=128)
    ap.add_argument("--single-light", action="store_true")
    ap.add_argument("--environment")
    ap.add_argument("--compensation", choices=["off", "on", "both"], default="off")
    ap.add_argument("--direct-only", action="store_true", help="Cycles with max_bounces = 0")
    ap.add_argument("--cycles-distribution", choices=["MULTI_GGX", "GGX"], default="MULTI_GGX",
                    help="Principled's lobe: Multiscatter GGX (default) or single-scatter GGX")
    ap.add_argument("--pbrcl", default=os.path.join(ROOT, "target/release/pbrcl"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs/img"))
    ap.add_argument("--work", default="/tmp/pbrcl_cycles")
    ap.add_argument("--cache", default=os.path.join(ROOT, "tools/cycles/cache"),
                    help="Cycles EXRs by scene, size, samples and setup (git-ignored)")
    ap.add_argument("--no-image", action="store_true", help="numbers only, no docs/img PNG")
    ap.add_argument("--cached-only", action="store_true", help="fail instead of rendering Cycles")
    ap.add_argument("--ours", action="append", default=[], metavar="KEY=VALUE",
                    help="a [settings] key for our render only (TOML value), e.g. energy_compensation=true")
    ap.add_argument("--ours-flag", action="append", default=[], metavar="FLAG",
                    help="an argument of our `pbrcl render` only, e.g. --ours-flag=--vertex-ao=64")
    args = ap.parse_args(argv)
    if not os.path.isfile(args.scene):
        fail(f"{args.scene}: no such scene file")
    if not os.access(args.pbrcl, os.X_OK):
        fail(f"{args.pbrcl}: not built; run `cargo build --release` first")
    with open(args.scene, "rb") as f:
        try:
            scene = tomllib.load(f)
        except tomllib.TOMLDecodeError as e:
            fail(f"{args.scene}: {e}")
    os.makedirs(args.work, exist_ok=True)
    os.makedirs(args.out, exist_ok=True)
    d = derived_scene(scene, os.path.dirname(os.path.abspath(args.scene)), args)
    exposure = d.get("settings", {}).get("exposure", 1.0)
    ours_settings = {}
    for kv in args.ours:
        k, sep, v = kv.partition("=")
        try:
            if not sep or k in CYCLES_SETTINGS:
                raise ValueError("not KEY=VALUE of a setting Cycles does not see")
            ours_settings[k] = tomllib.loads(f"v = {v}")["v"]
        except (ValueError, tomllib.TOMLDecodeError) as e:
            fail(f"--ours {kv}: {e}\n  fix: give a [settings] key and a TOML value, e.g. --ours energy_compensation=true")

    # Cycles, once per (scene as Cycles sees it, size, samples, GI, this script's Cycles setup):
    # the three EXRs are cached under --cache, so our side can be iterated on in seconds.
    build_cycles(d, args, args.work)
    add_ground(d)
    if args.cycles_distribution != "MULTI_GGX":
        for m in bpy.data.materials:
            if m.node_tree and "Principled BSDF" in m.node_tree.nodes:
                m.node_tree.nodes["Principled BSDF"].distribution = args.cycles_distribution
    key, key_inputs = cache_key(d, args)
    cached = {k: os.path.join(args.cache, f"{key}_{k}.exr") for k in ("seed1", "seed2", "coverage")}
    meta_path = os.path.join(args.cache, f"{key}.json")
    if all(os.path.isfile(p) for p in [meta_path, *cached.values()]):
        with open(meta_path) as f:
            cycles_s = json.load(f)["cycles_seconds"]
        print(f"compare.py: Cycles from the cache ({os.path.relpath(meta_path, ROOT)})")
    elif args.cached_only:
        fail(f"{args.name}: no cached Cycles render {os.path.relpath(meta_path, ROOT)}\n"
             f"  fix: run without --cached-only to render it (minutes)")
    else:
        os.makedirs(args.cache, exist_ok=True)
        sc = bpy.context.scene
        sc.render.filepath = cached["seed1"]
        t0 = time.time()
        bpy.ops.render.render(write_still=True)
        cycles_s = round(time.time() - t0, 1)
        # Cycles' own noise at this sample count: a second render with another seed.
        sc.cycles.seed = 2
        sc.render.filepath = cached["seed2"]
        bpy.ops.render.render(write_still=True)
        # Coverage: the same scene with a transparent film at a few samples; the metric
        # "objects" takes the pixels fully covered by geometry (background and silhouettes out).
        sc.render.film_transparent = True
        sc.cycles.samples = 16
        sc.render.filepath = cached["coverage"]
        bpy.ops.render.render(write_still=True)
        with open(meta_path, "w") as f:
            json.dump({"cycles_seconds": cycles_s, "key_inputs": key_inputs}, f, indent=1)
    cycles_lin = load_pixels(cached["seed1"])[..., :3]
    cycles_disp = display(cycles_lin, exposure)
    cycles_disp2 = display(load_pixels(cached["seed2"])[..., :3], exposure)
    mask = load_pixels(cached["coverage"])[..., 3] > 0.999
    noise = np.abs(cycles_disp2 - cycles_disp)

    comps = [False, True] if args.compensation == "both" else [args.compensation == "on"]
    results = []
    for comp in comps:
        dd = json.loads(json.dumps(d))
        dd.setdefault("settings", {}).update(ours_settings)
        suffix = ""
        if "environment" in dd:
            dd["environment"]["energy_compensation"] = comp
            if args.compensation == "both":
                suffix = "_comp_on" if comp else "_comp_off"
        toml_path = os.path.join(args.work, f"{args.name}{suffix}.toml")
        write_toml(dd, toml_path)
        ours_png = os.path.join(args.work, f"{args.name}{suffix}_ours.png")
        cmd = [args.pbrcl, "render", toml_path, "-o", ours_png, "--width", str(args.width), "--height", str(args.height), "--samples", "4", *args.ours_flag]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            fail(f"{' '.join(cmd)} failed:\n{r.stderr}")
        ours = load_pixels(ours_png)[..., :3]  # display values (the PNG is sRGB-encoded)
        delta = ours - cycles_disp
        ad = np.abs(delta)
        res = {
            "name": args.name + suffix,
            "scene": os.path.relpath(os.path.abspath(args.scene), ROOT),
            "options": {"single_light": args.single_light, "cycles_direct_only": args.direct_only, "cycles_distribution": args.cycles_distribution, "environment": env_label(dd), "energy_compensation": comp if "environment" in dd else None, "ours_settings": ours_settings, **({"ours_flags": args.ours_flag} if args.ours_flag else {})},
            "size": [args.width, args.height],
            "cycles_samples": args.samples,
            "cycles_seconds": round(cycles_s, 1),
            "mean_abs_delta": round(float(ad.mean()), 4),
            "mean_abs_delta_rgb": [round(float(x), 4) for x in ad.reshape(-1, 3).mean(axis=0)],
            "mean_abs_delta_objects": round(float(ad[mask].mean()), 4) if mask.any() else None,
            "mean_delta_objects_rgb": [round(float(x), 4) for x in delta[mask].mean(axis=0)] if mask.any() else None,
            "object_pixels": int(mask.sum()),
            # |Δ| between two Cycles renders of different seeds: the noise floor of the numbers.
            "cycles_noise_mean_abs_delta": round(float(noise.mean()), 4),
            "cycles_noise_mean_abs_delta_objects": round(float(noise[mask].mean()), 4) if mask.any() else None,
            "image": None if args.no_image else f"docs/img/cycles_{args.name}{suffix}.png",
        }
        results.append(res)
        # The display images (0–1, sRGB-encoded) and the coverage mask, for tools/cycles/flip.py
        # (NVIDIA's flip-evaluator runs outside Blender's Python).
        np.savez_compressed(
            os.path.join(args.work, f"{args.name}{suffix}_pair.npz"),
            ours=ours.astype(np.float32), cycles=cycles_disp.astype(np.float32),
            cycles_seed2=cycles_disp2.astype(np.float32), mask=mask)
        if args.no_image:
            print("RESULT " + json.dumps(res))
            continue
        side = np.concatenate([ours, np.ones((args.height, 2, 3)), cycles_disp, np.ones((args.height, 2, 3)), heat(ad)], axis=1)
        save_png(side, os.path.join(args.out, f"cycles_{args.name}{suffix}.png"))
        print("RESULT " + json.dumps(res))

    path = os.path.join(args.out, "cycles_results.json")
    old = []
    if os.path.exists(path):
        with open(path) as f:
            old = [r for r in json.load(f) if r["name"] not in {x["name"] for x in results}]
    with open(path, "w") as f:
        json.dump(old + results, f, indent=1)


main()
