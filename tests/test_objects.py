"""Hull objects: generation from the world config, objects.yaml round trip, look-ups, appearance."""

from __future__ import annotations

import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.config.schema import WorldConfig
from hullslam.hull.objects import HullObject, ObjectIndex
from hullslam.hull.surface import Hull
from hullslam.io.objects import read_objects_yaml, write_objects_yaml
from hullslam.sim.appearance import Appearance, CleanRaster
from hullslam.sim.objects import build_objects

HULL = Hull()
ANODE = {"id": "anode_7", "type": "anode", "s_m": 50.0, "g_m": 4.0, "length_m": 0.6,
         "width_m": 0.25, "height_m": 0.08}


def test_build_objects_welds_keel_and_listed():
    world = WorldConfig(objects=[ANODE])
    objs = build_objects(world, HULL)
    ids = [o.id for o in objs]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    butts = [o for o in objs if o.type == "weld_butt"]
    seams = [o for o in objs if o.type == "weld_seam"]
    assert len(butts) == int(200 // 12) + 1
    b12 = next(o for o in objs if o.id == "butt_012")
    assert b12.s_m == pytest.approx(144.0) and b12.width_m == pytest.approx(HULL.girth_total_m)
    assert len(seams) == int(HULL.girth_total_m // 2.5)
    s3 = next(o for o in objs if o.id == "seam_03")
    assert s3.g_m == pytest.approx(7.5) and s3.length_m == pytest.approx(200.0)
    keel = next(o for o in objs if o.id == "bilge_keel")
    br = HULL.girth_breaks_m
    assert keel.g_m == pytest.approx(0.5 * (br[1] + br[2])) and keel.s_m == pytest.approx(100.0)
    assert keel.length_m == pytest.approx(80.0)
    assert HullObject("anode_7", "anode", 50.0, 4.0, 0.6, 0.25, 0.08) in objs
    assert "bilge_keel" not in [o.id for o in build_objects(WorldConfig(bilge_keel=False), HULL)]


def test_duplicate_ids_are_errors():
    with pytest.raises(HullSlamError, match="anode_7"):
        build_objects(WorldConfig(objects=[ANODE, ANODE]), HULL)
    with pytest.raises(HullSlamError, match="butt_000"):
        build_objects(WorldConfig(objects=[{**ANODE, "id": "butt_000"}]), HULL)


def test_objects_yaml_round_trip(tmp_path):
    mark = {"id": "mark_8", "type": "depth_marking", "s_m": 30.0, "g_m": 8.0, "length_m": 0.5,
            "width_m": 0.3, "height_m": 0.003, "label": "8M"}
    objs = build_objects(WorldConfig(objects=[ANODE, mark]), HULL)
    path = tmp_path / "objects.yaml"
    write_objects_yaml(path, objs)
    assert read_objects_yaml(path) == objs


def test_objects_yaml_errors_name_file_entry_and_field(tmp_path):
    path = tmp_path / "objects.yaml"
    path.write_text("objects:\n  - {id: a, type: anode, s_m: 1, g_m: 1, length_m: 1, width_m: 1}\n"
                    "  - {id: b, type: anode, s_m: 1, g_m: 1, width_m: 1}\n")
    with pytest.raises(HullSlamError, match=r"objects\.yaml: objects\[1\]: length_m"):
        read_objects_yaml(path)
    path.write_text("objects:\n  - {id: a, type: bolt, s_m: 1, g_m: 1, length_m: 1, width_m: 1}\n")
    with pytest.raises(HullSlamError, match=r"objects\[0\]: type"):
        read_objects_yaml(path)
    path.write_text("objects:\n  - {id: a, type: hole, s_m: 1, g_m: 1, length_m: 1, width_m: 1}\n"
                    "  - {id: a, type: hole, s_m: 2, g_m: 1, length_m: 1, width_m: 1}\n")
    with pytest.raises(HullSlamError, match=r"objects\[1\]\.id: duplicate object id 'a'"):
        read_objects_yaml(path)
    path.write_text("- just a list\n")
    with pytest.raises(HullSlamError, match="objects.yaml"):
        read_objects_yaml(path)
    path.write_text("objects: [\n")
    with pytest.raises(HullSlamError, match="malformed YAML"):
        read_objects_yaml(path)


def test_object_index_cover():
    objs = build_objects(WorldConfig(objects=[ANODE]), HULL)
    index = ObjectIndex(objs)
    ids = [o.id for o in index.objects]
    s = np.array([50.0, 50.0, 51.3, 144.005, 30.0, 100.0])
    g = np.array([4.0, 5.0, 7.51, 3.0, 3.3, 11.57])
    got = [ids[k] if k >= 0 else None for k in index.cover(s, g)]
    # The anode sits on seam_02 (g = 5 is outside the anode, on the seam).
    assert got == ["anode_7", "seam_02", "seam_03", "butt_012", None, "bilge_keel"]


def test_appearance_deterministic_fouling_areas_and_openings():
    world = WorldConfig(fouling={"areas": [{"s_min_m": 10, "s_max_m": 20, "g_min_m": 1,
                                            "g_max_m": 4, "level": 1.0}], "level": 0.0},
                        objects=[{"id": "h", "type": "hole", "s_m": 30.0, "g_m": 3.0,
                                  "length_m": 0.5, "width_m": 0.5}])
    objs = build_objects(world, HULL)
    a = Appearance(world, HULL, objs, rng=np.random.default_rng(1))
    b = Appearance(world, HULL, objs, rng=np.random.default_rng(1))
    rng = np.random.default_rng(0)
    s, g = rng.uniform(10.5, 19.5, 2000), rng.uniform(1.2, 2.4, 2000)
    np.testing.assert_array_equal(a.reflectivity(s, g), b.reflectivity(s, g))
    fouled = a.reflectivity(s, g).mean()
    clean = a.reflectivity(s + 20.0, g).mean()
    assert fouled > 1.5 * clean
    assert a.reflectivity(np.array([30.0]), np.array([3.0]))[0] == 0.0
    assert a.reflectivity(np.array([30.0]), np.array([-0.5]))[0] == 0.0  # air
    keel_h = a.height(np.array([100.0]), np.array([objs[[o.id for o in objs].index(
        "bilge_keel")].g_m]))
    assert keel_h[0] == pytest.approx(world.bilge_keel_height_m)


def test_clean_raster_keeps_first_pass_time():
    t = np.array([0.0, 10.0, 20.0, 30.0])
    s = np.array([0.0, 10.0, 10.0, 0.0])  # out along g = 0, back along g = 0.3
    g = np.array([0.0, 0.0, 0.3, 0.3])
    r = CleanRaster(t, s, g, width_m=0.9)
    first = r.first_clean_time(np.array([5.0, 5.0, 5.0, 20.0]), np.array([0.0, 0.3, 2.0, 0.0]))
    # The 0.45 m half width reaches s = 5 when the robot is at s = 4.55 (0.1 m/s).
    assert first[0] == pytest.approx(4.55, abs=0.06)
    # 0.3 m off the first lane: cleaned on the way out (t = 5 - 0.335), not on the way back.
    assert first[1] == pytest.approx(5.0 - np.sqrt(0.45**2 - 0.3**2), abs=0.06)
    assert np.isinf(first[2]) and np.isinf(first[3])
