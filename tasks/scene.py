"""The scene builder: the rover's ``scene.xml`` plus a world's obstacles (static geoms, or
bodies moved kinematically as mocap bodies), entrapment markers, start, goal and a drawn path."""

from __future__ import annotations

import copy

import mujoco as mj
import numpy as np

from terramj.assets import SCENE_XML
from terramj.tasks.constants import GOAL_RADIUS, MOVING_RGBA, OBSTACLE_RGBA
from terramj.tasks.physics import Physics
from terramj.util.memo import recall

__all__ = ["build_model_xml", "build_spec", "make_physics", "RUT_PATCH_NODES"]

#: Nodes a side of the rut patch drawn around the rover on a deformable heightfield.
RUT_PATCH_NODES = 101

#: The flat scenes this process compiled, by what they are built from (world, path): the
#: runs of a benchmark that share a world (every controller and soil of a seed) write and
#: compile its MJCF once per worker (about 35 ms a run); each run gets its own copy of the
#: compiled model. At most MODEL_CACHE of them.
_MODELS: dict = {}
MODEL_CACHE = 16


def _cone_vertices(radius: float, height: float, sides: int = 24) -> list:
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(sides)], axis=1)
    return np.concatenate([ring.ravel(), [0.0, 0.0, height]]).tolist()


def _add_shape(spec, parent, name: str, obstacle, rgba, pos, z=0.0) -> None:
    if obstacle.shape == "cone":
        spec.add_mesh(
            name=f"{name}_mesh", uservert=_cone_vertices(obstacle.radius, obstacle.height)
        )
        geom = parent.add_geom(
            name=name,
            type=mj.mjtGeom.mjGEOM_MESH,
            meshname=f"{name}_mesh",
            pos=[pos[0], pos[1], z],
        )
    else:
        geom = parent.add_geom(
            name=name,
            type=mj.mjtGeom.mjGEOM_CYLINDER,
            size=[obstacle.radius, obstacle.height / 2, 0.0],
            pos=[pos[0], pos[1], z + obstacle.height / 2],
        )
    geom.rgba = rgba
    geom.contype, geom.conaffinity = 1, 1


def _marker(parent, name, center, radius, rgba, z=0.004, height=0.004):
    geom = parent.add_geom(
        name=name,
        type=mj.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, height, 0.0],
        pos=[center[0], center[1], z],
    )
    geom.rgba = rgba
    geom.contype, geom.conaffinity = 0, 0
    geom.group = 2


def _terrain(terrain):
    """The checked ground: a ``terrain.Ground`` (None: the flat plane)."""
    from terramj.physics.terrain import FLAT, Ground

    if terrain is None:
        return FLAT
    if isinstance(terrain, Ground):
        return terrain
    raise ValueError(f"terrain must be a terramj.terrain.Ground, got {type(terrain).__name__}")


def build_model_xml(world=None, path=None, terrain=None) -> str:
    """The scene MJCF (``build_spec``) as text."""
    return build_spec(world, path, terrain).to_xml()


def build_spec(world=None, path=None, terrain=None) -> mj.MjSpec:
    """The scene with the world's obstacles, entrapment regions, markers and path on
    ``terrain`` (a ``terrain.Ground``; None: the flat field): where it is not flat the scene's
    ground is its hfield, and everything placed stands on it."""
    terrain = _terrain(terrain)
    spec = mj.MjSpec.from_file(str(SCENE_XML))
    wb = spec.worldbody

    def z_at(x, y):
        return float(terrain.height(x, y))

    if not terrain.flat:  # the ground is an hfield of the terrain's grid
        data, size, offset = terrain.hfield()
        ny, nx = data.shape
        field = spec.add_hfield(name="terrain", size=list(size), nrow=ny, ncol=nx)
        field.userdata = data.ravel().astype(np.float32)
        ground = spec.geom("ground")
        ground.type = mj.mjtGeom.mjGEOM_HFIELD
        ground.hfieldname = "terrain"
        ground.pos = [size[0], size[1], offset]
        if terrain.deformable:  # the ruts around the rover, drawn at the grid's resolution
            nodes = RUT_PATCH_NODES
            patch = spec.add_hfield(name="ruts", size=[1.0, 1.0, 1.0, 0.05], nrow=nodes, ncol=nodes)
            patch.userdata = np.zeros(nodes * nodes, dtype=np.float32)
            geom = wb.add_geom(
                name="ruts",
                type=mj.mjtGeom.mjGEOM_HFIELD,
                hfieldname="ruts",
                material="soil",
                pos=[size[0], size[1], offset],
            )
            geom.contype, geom.conaffinity = 0, 0
    if world is not None:
        for i, o in enumerate(world.obstacles):
            zc = z_at(*o.center)
            if o.is_static:
                _add_shape(spec, wb, f"obstacle_{i}", o, OBSTACLE_RGBA, o.center, zc)
                continue
            # kinematic: a mocap body, moved every physics step, contacts without a solver DOF
            body = wb.add_body(name=f"obstacle_{i}_body", mocap=True, pos=[*o.center, zc])
            _add_shape(spec, body, f"obstacle_{i}", o, MOVING_RGBA, (0.0, 0.0))
        for i, e in enumerate(world.entrapments):
            z = z_at(*e.center) + 0.004
            _marker(wb, f"entrapment_{i}", e.center, e.radius, (0.95, 0.95, 1.0, 1.0), z=z)
        z = z_at(*world.start) + 0.006
        _marker(wb, "start_marker", world.start, 1.0, (0.1, 0.7, 0.2, 1.0), z=z)
        z = z_at(*world.goal) + 0.006
        _marker(wb, "goal_marker", world.goal, GOAL_RADIUS, (0.85, 0.1, 0.1, 1.0), z=z)
    if path is not None:
        pts = np.asarray(path, dtype=np.float64)
        for k in range(len(pts) - 1):
            geom = wb.add_geom(
                name=f"path_{k}",
                type=mj.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*pts[k], z_at(*pts[k]) + 0.02, *pts[k + 1], z_at(*pts[k + 1]) + 0.02],
                size=[0.06, 0, 0],
            )
            geom.rgba = (0.1, 0.4, 0.95, 1.0)
            geom.contype, geom.conaffinity, geom.group = 0, 0, 2
    return spec


def _flat_model(world, path, terrain):
    """A copy of the flat scene's model compiled from its MJCF text (``_MODELS``)."""
    from dm_control.mujoco import wrapper

    points = None if path is None else tuple(map(tuple, np.asarray(path, dtype=np.float64)))
    model = recall(
        _MODELS,
        (world, points),
        lambda: mj.MjModel.from_xml_string(build_model_xml(world, path, terrain)),
        MODEL_CACHE,
    )
    return wrapper.MjModel(copy.copy(model))


def make_physics(world=None, path=None, terrain=None) -> Physics:
    """The rover's Physics of the scene (``build_spec``); on a heightfield the coupling reads
    the grid the hfield is made of (compiled from the spec: its elevation data is not
    written out as text)."""
    terrain = _terrain(terrain)
    if terrain.flat:  # the model from its MJCF text
        physics = Physics.from_model(_flat_model(world, path, terrain))
    else:  # the heightfield's elevations are not written out as text: compiled from the spec
        from dm_control.mujoco import wrapper

        physics = Physics.from_model(wrapper.MjModel(build_spec(world, path, terrain).compile()))
    physics.set_terrain(terrain)
    if world is not None:
        physics.attach_world(world)
    return physics
