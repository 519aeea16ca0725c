"""Watertightness, colours and averages, coverage."""

import numpy as np
import trimesh
from scipy import ndimage

import svo


def occupancy(voxels):
    # A dense grid in the test only (R <= 160), to flood-fill.
    r = voxels.resolution
    grid = np.zeros((r, r, r), bool)
    c = voxels.coords
    grid[c[:, 0], c[:, 1], c[:, 2]] = True
    return grid


def winding_number(points, tris):
    """Generalised winding number (van Oosterom-Strackee solid angles): ~1 inside a closed mesh."""
    out = np.empty(len(points))
    for i, p in enumerate(points):
        a, b, c = (tris[:, k] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
        den += np.einsum("ij,ij->i", c, a) * lb
        out[i] = np.arctan2(det, den).sum() / (2 * np.pi)
    return out


def outside_component(grid):
    six = ndimage.generate_binary_structure(3, 1)
    labels, count = ndimage.label(~grid, structure=six)
    return labels == labels[0, 0, 0], count


def test_thin_voxelization_of_the_watertight_dragon_is_watertight(dragon):
    v = svo.voxelize(dragon, 128, "thin")
    grid = occupancy(v)
    outside, count = outside_component(grid)
    assert not grid[0, 0, 0]
    assert count >= 2, "no enclosed region: the surface leaks"
    enclosed = ~grid & ~outside
    assert enclosed.sum() > 10000
    # Cells the flood fill reached are outside the mesh; cells it could not reach are inside.
    rng = np.random.default_rng(0)
    tris = dragon.vertices.astype(np.float64)[dragon.faces]
    for region, expect_inside in ((outside, False), (enclosed, True)):
        cells = np.argwhere(region)
        cells = cells[rng.choice(len(cells), 60, replace=False)]
        inside = winding_number(v.origin + (cells + 0.5) * v.voxel_size, tris) > 0.5
        assert (inside == expect_inside).all(), (expect_inside, inside.mean())


def test_thin_sphere_is_watertight_and_hollow():
    ico = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    v = svo.voxelize(svo.Mesh(ico.vertices, ico.faces), 96, "thin")
    grid = occupancy(v)
    outside, count = outside_component(grid)
    centres = v.origin + (np.argwhere(~grid & ~outside) + 0.5) * v.voxel_size
    radius = np.linalg.norm(centres, axis=1)
    assert count == 2 and radius.max() < 1.0 and radius.min() < 0.1


def test_two_coloured_meshes_keep_their_colours():
    a = trimesh.creation.box(extents=(1, 1, 1))
    b = trimesh.creation.icosphere(radius=0.5)
    b.apply_translation((3, 0, 0))
    red, blue = (200, 30, 20, 255), (10, 40, 220, 255)
    mesh = svo.mesh.concatenate(
        [
            svo.Mesh(a.vertices, a.faces, np.tile(red, (len(a.vertices), 1)).astype(np.uint8)),
            svo.Mesh(b.vertices, b.faces, np.tile(blue, (len(b.vertices), 1)).astype(np.uint8)),
        ]
    )
    for mode in ("conservative", "thin"):
        v = svo.voxelize(mesh, 64, mode)
        left = v.centers()[:, 0] < 1.5
        assert (v.colors[left] == red).all() and (v.colors[~left] == blue).all()
        assert left.any() and (~left).any()


def test_colours_and_normals_are_averaged_exactly():
    # The same triangle twice, in two colours and with opposite windings: every voxel gets one
    # fragment of each, so its colour is the rounded mean and its normals cancel.
    v = np.array([[0.1, 0.2, 0.3], [0.9, 0.25, 0.4], [0.3, 0.8, 0.6]], np.float32)
    c1, c2 = np.array([250, 10, 101, 255]), np.array([11, 200, 50, 128])
    verts = np.concatenate([v, v])
    colors = np.concatenate([np.tile(c1, (3, 1)), np.tile(c2, (3, 1))]).astype(np.uint8)
    same = svo.voxelize(svo.Mesh(verts, [[0, 1, 2], [3, 4, 5]], colors), 40, origin=(0, 0, 0), size=1.0)
    expect = (c1 + c2 + 1) // 2  # round half up, as the GPU does (sum + count/2) / count
    assert (same.colors == expect).all()
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    np.testing.assert_allclose(same.normals, np.tile(n, (len(same), 1)), atol=2e-3)
    flipped = svo.voxelize(svo.Mesh(verts, [[0, 1, 2], [3, 5, 4]], colors), 40, origin=(0, 0, 0), size=1.0)
    assert np.abs(flipped.normals).max() == 0.0
    assert len(flipped) == len(same)


def test_vertex_colours_are_interpolated():
    # A quad in the z = 0.5 plane, black at x = 0 and white at x = 1: voxel colour follows x.
    from conftest import quad_mesh

    mesh = quad_mesh([[0, 0, 0.5], [1, 0, 0.5], [1, 1, 0.5], [0, 1, 0.5]])
    mesh.colors = np.array([[0, 0, 0, 255], [255, 255, 255, 255], [255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    v = svo.voxelize(mesh, 32, "thin", origin=(0, 0, 0), size=1.0)
    x = v.centers()[:, 0]
    np.testing.assert_allclose(v.colors[:, 0] / 255.0, x, atol=0.03)


def test_coverage_is_full_inside_and_partial_at_edges():
    from conftest import quad_mesh

    # A square from 0.25 to 0.75 at z = 0.51: on a 32 grid its edges lie exactly on pixel
    # boundaries (8 .. 24), so every pixel is fully covered or not at all.
    mesh = quad_mesh([[0.25, 0.25, 0.51], [0.75, 0.25, 0.51], [0.75, 0.75, 0.51], [0.25, 0.75, 0.51]])
    thin = svo.voxelize(mesh, 32, "thin", origin=(0, 0, 0), size=1.0)
    assert len(thin) == 16 * 16 and (thin.coverage == 1.0).all()
    # Shifted by a quarter voxel, the border pixels are partly covered.
    mesh.vertices += np.float32(0.25 / 32)
    cons = svo.voxelize(mesh, 32, "conservative", origin=(0, 0, 0), size=1.0)
    assert (cons.coverage == 1.0).sum() >= 15 * 15
    assert ((cons.coverage > 0) & (cons.coverage < 1)).sum() > 0
