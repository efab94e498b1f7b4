"""MJCF models of terramj: ``rover.xml`` (the rover only) and ``scene.xml`` (field + rover)."""

import pathlib

ASSETS_DIR = pathlib.Path(__file__).resolve().parent
SCENE_XML = ASSETS_DIR / "scene.xml"
ROVER_XML = ASSETS_DIR / "rover.xml"
