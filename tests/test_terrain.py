"""The heightfield (docs/model.md G1-G2): planes exactly, bilinear cells, round trips, seeded
procedural terrain, clear errors."""

import math

import mujoco
import numpy as np
import pytest

from terramj.coupling import Terrain
from terramj.terrain import Heightfield


@pytest.mark.parametrize("slope,heading", [(0.0, 0.0), (10.0, 30.0), (25.0, -120.0)])
def test_a_plane_is_the_coupling_plane_everywhere(slope, heading):
    """Heights and normals of Heightfield.plane against the closed form of the plane the
    coupling kernel takes (z = z0 + gx x + gy y), inside the grid and beyond it."""
    hf = Heightfield.plane(
        size=(20.0, 10.0), slope_deg=slope, uphill_heading_deg=heading, resolution=0.5
    )
    g = math.tan(math.radians(slope))
    gx, gy = g * math.cos(math.radians(heading)), g * math.sin(math.radians(heading))
    plane = Terrain(0.0, gx, gy)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-2, 22, 200), rng.uniform(-2, 12, 200)
    ground = hf.ground(x, y)
    assert np.allclose(ground[:, 0], plane.z0 + plane.gx * x + plane.gy * y, atol=1e-12)
    n = np.array([-gx, -gy, 1.0]) / math.sqrt(gx * gx + gy * gy + 1.0)
    assert np.allclose(ground[:, 1:], n, atol=1e-12)
    assert np.allclose(hf.slope_deg(x, y), slope, atol=1e-6)


def test_a_cell_is_bilinear_and_its_normal_is_the_gradients():
    """One cell with corner heights 0, 1, 2, 5: the closed form at its centre, and the normal
    against a central finite difference of the height."""
    hf = Heightfield.from_array([[0.0, 1.0], [2.0, 5.0]], size=(2.0, 4.0))
    assert hf.height(1.0, 2.0) == pytest.approx((0 + 1 + 2 + 5) / 4)
    assert hf.height(2.0, 4.0) == pytest.approx(5.0) and hf.height(0.0, 4.0) == pytest.approx(2.0)
    x, y, e = 0.7, 1.3, 1e-6
    zx = (hf.height(x + e, y) - hf.height(x - e, y)) / (2 * e)
    zy = (hf.height(x, y + e) - hf.height(x, y - e)) / (2 * e)
    n = np.array([-zx, -zy, 1.0]) / math.sqrt(zx * zx + zy * zy + 1.0)
    assert np.allclose(hf.normal(x, y), n, atol=1e-8)


def test_an_array_round_trips_at_the_nodes():
    rng = np.random.default_rng(1)
    heights = rng.normal(0.0, 0.3, (31, 41))
    hf = Heightfield.from_array(heights, size=(40.0, 30.0))
    assert hf.spacing == (1.0, 1.0) and hf.shape == (31, 41)
    assert np.array_equal(Heightfield.from_array(hf.heights, hf.size).heights, heights)
    rows, cols = np.meshgrid(np.arange(31), np.arange(41), indexing="ij")
    assert np.allclose(hf.height(cols * 1.0, rows * 1.0), heights, atol=1e-12)
    heights[0, 0] = 99.0  # the heightfield keeps its own copy
    assert hf.heights[0, 0] != 99.0


def test_the_hfield_elevation_is_the_grid():
    """MuJoCo's elevation from hfield(): z_offset + data * z_top, node for node, and MuJoCo
    compiles the hfield (its size and data as built)."""
    hf = Heightfield.procedural(3, "craters", size=(30.0, 20.0), resolution=0.5)
    data, size, offset = hf.hfield()
    assert np.allclose(offset + data * size[2], hf.heights, atol=1e-9)
    ny, nx = data.shape
    spec = mujoco.MjSpec()
    field = spec.add_hfield(name="terrain", size=list(size), nrow=ny, ncol=nx)
    field.userdata = data.ravel().tolist()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain")
    model = spec.compile()
    assert model.hfield_nrow[0] == ny and model.hfield_ncol[0] == nx
    assert np.allclose(model.hfield_data.reshape(ny, nx), data, atol=1e-6)


@pytest.mark.parametrize("kind", ["hills", "craters"])
def test_procedural_terrain_is_seeded_and_flat_at_the_start_and_goal(kind):
    a = Heightfield.procedural(7, kind, resolution=0.5)
    assert np.array_equal(a.heights, Heightfield.procedural(7, kind, resolution=0.5).heights)
    assert not np.array_equal(a.heights, Heightfield.procedural(8, kind, resolution=0.5).heights)
    assert np.ptp(a.heights) > 0.3  # there is relief
    for x, y in ((5.0, 5.0), (100.0, 100.0)):
        ring = np.linspace(0, 2 * np.pi, 16)
        # within 3 m every node of the cells is within 4 m of the centre: exactly flat
        assert np.all(a.height(x + 3.0 * np.cos(ring), y + 3.0 * np.sin(ring)) == 0.0)


@pytest.mark.parametrize(
    "build,field",
    [
        (lambda: Heightfield.from_array([[0.0, 1.0]], (1.0, 1.0)), "heights"),
        (lambda: Heightfield.from_array([[0.0, np.nan], [0.0, 0.0]], (1.0, 1.0)), "heights"),
        (lambda: Heightfield.from_array(np.zeros((3, 3)), (0.0, 1.0)), "size"),
        (lambda: Heightfield.plane(slope_deg=95.0), "slope_deg"),
        (lambda: Heightfield.plane(resolution=0.0), "resolution"),
        (lambda: Heightfield.procedural(0, "dunes"), "kind"),
        (lambda: Heightfield.procedural(-1), "seed"),
    ],
)
def test_bad_input_names_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()
