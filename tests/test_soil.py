"""Soil presets and validation."""

import math

import pytest

from terramj.physics.soil import PRESETS, Soil, get

VALID = dict(kc=1000.0, kphi=1.5e6, n=1.1, c=200.0, phi=0.47, K=0.024, a0=0.4, a1=0.3)


def test_table1_verbatim_and_seed_sand():
    t1, sand = PRESETS["seed_table1"], PRESETS["seed_sand"]
    assert (t1.kc, t1.kphi, t1.n, t1.K, t1.c, t1.phi) == (1000, 1528600, 2.1, 0.024, 204, 0.4712)
    assert sand.replace(n=2.1) == t1  # the only difference is the exponent


@pytest.mark.parametrize(
    "name",
    [
        "seed_table1",
        "seed_sand",
        "dry_sand",
        "sandy_loam",
        "clayey_soil",
        "heavy_clay",
        "lete_sand",
        "snow",
        "lunar_nominal",
        "mars_simulant",
    ],
)
def test_required_presets_exist_and_are_physical(name):
    soil = PRESETS[name]
    assert soil.name == name
    assert 0.0 < soil.phi < math.pi / 2 and soil.K > 0 and soil.n > 0


def test_wong_dry_sand_values():
    s = PRESETS["dry_sand"]
    assert (s.kc, s.kphi, s.n, s.c) == (990.0, 1528430.0, 1.1, 1040.0)
    assert math.degrees(s.phi) == pytest.approx(28.0)


@pytest.mark.parametrize(
    "field,value",
    [
        ("kc", -1.0),
        ("kphi", -1.0),
        ("c", -1.0),
        ("n", 0.0),
        ("n", -0.5),
        ("phi", 0.0),
        ("phi", math.pi / 2),
        ("phi", -0.1),
        ("K", 0.0),
        ("K", -0.01),
        ("a0", -0.1),
        ("a0", 1.0),
        ("a1", -0.1),
        ("a1", 1.5),
        ("rebound", 1.5),
        ("kc", math.nan),
        ("kphi", math.inf),
        ("n", math.nan),
        ("c", math.inf),
        ("phi", math.nan),
        ("K", math.inf),
        ("a0", math.nan),
        ("a1", math.inf),
        ("kc", "soft"),
    ],
)
def test_bad_soil_field_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"Soil\.{field}\b"):
        Soil(**{**VALID, field: value})


def test_get_lists_valid_names():
    assert get("seed_sand") is PRESETS["seed_sand"]
    with pytest.raises(ValueError, match="seed_sand"):
        get("quicksand")
