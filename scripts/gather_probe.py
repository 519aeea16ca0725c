"""Where the renderer's indirect diffuse light differs from the exact one-bounce gather, per
surface and per source.

For every pixel of a frame the script casts the camera ray on the CPU, then N cosine-weighted
rays over the hit point's hemisphere, and sums the radiance that the point lights' direct light
leaves on whatever they meet (two-sided Lambertian, shadowed): the mean is the exact one-bounce
indirect radiance the renderer's `indirect_diffuse` output divided by the albedo estimates, with
no path tracer's noise or specular terms in the way. It prints, per scene part, the renderer's
total over the exact one and, with --sources, each source part's share (the renderer's share
measured by rendering again with that part black).

    pip install embreex   # optional: trimesh's ray engine is ~50x slower without it
    python scripts/gather_probe.py --size 128 --rays 1500 --sources

Measured on the default Cornell box in BENCHMARKS.md ("What the remaining error is").
"""

import argparse
from dataclasses import replace

import numpy as np
import trimesh

import svo


class OneBounce:
    """The scene's triangles on the CPU, with the exact direct light they reflect."""

    def __init__(self, scene: svo.Scene):
        verts, faces, albedo, part = [], [], [], []
        offset = 0
        for i, p in enumerate(scene.parts):
            f = np.asarray(p.mesh.faces) + offset
            verts.append(p.world_vertices().astype(np.float64))
            faces.append(f)
            albedo.append(np.tile(np.asarray(p.material.base_color), (len(f), 1)))
            part.append(np.full(len(f), i))
            offset += len(p.mesh.vertices)
        self.mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
        self.albedo = np.concatenate(albedo)
        self.part = np.concatenate(part)
        self.normals = self.mesh.face_normals
        self.lights = []
        for li in scene.lights:
            if li.kind != "point":
                raise SystemExit(f"only point lights are gathered exactly, not {li.kind!r}")
            self.lights.append((np.asarray(li.position, float), li.intensity * np.asarray(li.color, float)))
        self.rays = self.mesh.ray

    def hit(self, origins, dirs):
        """First face hit (-1: none) and where."""
        tri, ray, loc = self.rays.intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
        face = np.full(len(origins), -1)
        pos = np.zeros((len(origins), 3))
        face[ray], pos[ray] = tri, loc
        return face, pos

    def reflected(self, pos, face, dirs):
        """Radiance that direct light leaves at pos (on face) back along -dirs."""
        out = np.zeros((len(pos), 3))
        ok = face >= 0
        n = self.normals[face[ok]]
        n *= np.sign(-(n * dirs[ok]).sum(1))[:, None]  # two-sided: the side the ray meets
        for light_pos, rgb in self.lights:
            to = light_pos - pos[ok]
            d2 = (to * to).sum(1)
            to_light = to / np.sqrt(d2)[:, None]
            cos = np.maximum((n * to_light).sum(1), 0.0)
            o = pos[ok] + n * 1e-5
            f2, p2 = self.hit(o, to_light)
            lit = (f2 < 0) | (((p2 - o) ** 2).sum(1) > d2 - 1e-6)
            out[ok] += self.albedo[face[ok]] / np.pi * rgb * (cos * lit / d2)[:, None]
        return out

    def gather(self, p, n, count, rng):
        """The rays' radiance over p's cosine-weighted hemisphere (normal n) and the parts hit."""
        u1, u2 = rng.random(count), rng.random(count)
        r, phi = np.sqrt(u1), 2 * np.pi * u2
        local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], -1)
        t = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        t /= np.linalg.norm(t)
        dirs = local @ np.stack([t, np.cross(n, t), n])
        face, pos = self.hit(np.tile(p + n * 1e-5, (count, 1)), dirs)
        return self.reflected(pos, face, dirs), np.where(face >= 0, self.part[np.maximum(face, 0)], -1)


def camera_rays(cam: svo.Camera, w: int, h: int):
    """Pixel-centre rays of the renderer's perspective camera, row 0 at the top."""
    eye, target, up = (np.asarray(v, float) for v in (cam.eye, cam.target, cam.up))
    f = target - eye
    f /= np.linalg.norm(f)
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    u = np.cross(right, f)
    th = np.tan(np.radians(cam.fov) / 2)
    ys, xs = np.mgrid[0:h, 0:w]
    px = ((xs + 0.5) / w * 2 - 1) * th * w / h
    py = (1 - (ys + 0.5) / h * 2) * th
    d = (f + px[..., None] * right + py[..., None] * u).reshape(-1, 3)
    return eye, d / np.linalg.norm(d, axis=1, keepdims=True)


def ours(scene, size, levels):
    f = svo.Renderer(scene, levels=levels).render_all(size, size)
    return (f["indirect_diffuse"] / np.maximum(f["albedo"], 1e-6)).reshape(-1, 3).mean(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=128, help="frame edge, pixels (default 128)")
    ap.add_argument("--rays", type=int, default=1500, help="gather rays per pixel (default 1500)")
    ap.add_argument("--levels", type=int, default=8, help="octree levels (default 8)")
    ap.add_argument("--sources", action="store_true", help="also split each part's light by the part it comes from")
    ap.add_argument("--empty", action="store_true", help="the Cornell box without its bunny")
    args = ap.parse_args()
    scene = svo.Scene.cornell_box(mesh=None if args.empty else "bunny")
    cpu = OneBounce(scene)
    eye, dirs = camera_rays(scene.camera, args.size, args.size)
    face, pos = cpu.hit(np.tile(eye, (len(dirs), 1)), dirs)
    part = np.where(face >= 0, cpu.part[np.maximum(face, 0)], -1)
    parts = len(scene.parts)
    exact = np.zeros((len(dirs), parts))  # per pixel, the light from each source part
    rng = np.random.default_rng(1)
    for i in np.flatnonzero(face >= 0):
        n = cpu.normals[face[i]] * np.sign(-(cpu.normals[face[i]] @ dirs[i]))
        radiance, source = cpu.gather(pos[i], n, args.rays, rng)
        exact[i] = [radiance[source == k].mean(1).sum() / args.rays for k in range(parts)]
    full = ours(scene, args.size, args.levels)
    names = [f"part {k} {scene.parts[k].material.base_color}" for k in range(parts)]
    for k in range(parts):
        m = part == k
        print(f"{names[k]}: {m.sum()} px, ours / exact {full[m].sum() / exact[m].sum():.3f}")
    if not args.sources:
        return
    for src in range(parts):
        black = list(scene.parts)
        black[src] = replace(black[src], material=svo.Material.diffuse((0.0, 0.0, 0.0)))
        share = full - ours(replace(scene, parts=black), args.size, args.levels)
        for k in range(parts):
            m = part == k
            # A part's light from itself is left out: blacking it blacks its albedo too.
            if k != src and exact[m, src].sum() > 1e-3 * exact[m].sum():
                print(
                    f"  {names[k]} from part {src}: exact share {exact[m, src].sum() / exact[m].sum():.2f}, "
                    f"ours / exact {share[m].sum() / exact[m, src].sum():.3f}"
                )


if __name__ == "__main__":
    main()
