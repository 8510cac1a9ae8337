"""Random scenes: categories, placement inside the volume, overlap rules, determinism."""

import numpy as np
import pytest

from transpec3d.errors import TranspecError
from transpec3d.sim.config import build_true_rig, default_sim_config
from transpec3d.sim.generator import (
    SUB_CATEGORIES, TOP_CATEGORIES, TRANSPARENT_KINDS, _SilhouetteJudge, category_cycle,
    generate_scene, generate_scenes, single_kind_scene)

CONFIG = default_sim_config()
RIG = build_true_rig(CONFIG, 0.25)


@pytest.fixture(scope="module")
def scenes():
    return generate_scenes(16, 3, CONFIG, RIG, lightings=(0, 1))


def test_categories_cycle_through_all_eight(scenes):
    seen = {(s.category["top"], s.category["sub"]) for s in scenes}
    assert seen == {(t, s) for t in TOP_CATEGORIES for s in SUB_CATEGORIES}
    assert category_cycle(3) == [{"top": "transparent", "sub": "single"},
                                 {"top": "mixed", "sub": "single"},
                                 {"top": "transparent", "sub": "several"}]
    assert all(s.lightings == [0, 1] for s in scenes)
    assert all(s.table_angle_deg == RIG.delta_alpha_deg for s in scenes)


def test_object_kinds_and_counts_follow_the_category(scenes):
    for scene in scenes:
        kinds = [obj.material.kind for obj in scene.objects]
        ids = [obj.id for obj in scene.objects]
        assert len(set(ids)) == len(ids)
        if scene.category["top"] == "transparent":
            assert all(k in TRANSPARENT_KINDS for k in kinds)
        elif len(kinds) > 1:
            assert any(k in TRANSPARENT_KINDS for k in kinds)
            assert any(k not in TRANSPARENT_KINDS for k in kinds)
        low, high = {"single": (1, 1), "several": (2, 4), "overlap_simple": (2, 2),
                     "overlap_complex": (3, 5)}[scene.category["sub"]]
        assert low <= len(kinds) <= high


def test_objects_stand_on_the_table_inside_the_volume_without_collisions(scenes):
    half = np.array(CONFIG["volume"]["size_mm"][:2]) / 2
    from transpec3d.sim.catalog import catalog_item
    for scene in scenes:
        placed = [(obj.pose[:3, 3], catalog_item(obj.id).footprint_radius_mm)
                  for obj in scene.objects]
        for position, radius in placed:
            assert position[2] == CONFIG["table"]["top_z_mm"]
            assert np.all(np.abs(position[:2]) + radius <= half + 1e-9)
        for i, (p, r) in enumerate(placed):
            for q, s in placed[i + 1:]:
                assert np.linalg.norm(p[:2] - q[:2]) >= r + s


def test_overlap_rule_holds_in_sensor2_view(scenes):
    judge = _SilhouetteJudge(RIG, RIG.delta_alpha_deg)
    for scene in scenes:
        shared = judge.shared_pixels(scene.objects)
        sub = scene.category["sub"]
        if sub in ("single", "several"):
            assert not any(shared)
        elif sub == "overlap_simple":
            assert sum(c > 0 for c in shared) == 1
        else:
            assert sum(c > 0 for c in shared) >= 2


def test_scenes_depend_only_on_seed_and_index():
    again = generate_scenes(3, 3, CONFIG, RIG)
    longer = generate_scenes(4, 3, CONFIG, RIG)
    for a, b in zip(again, longer, strict=False):
        assert [o.id for o in a.objects] == [o.id for o in b.objects]
        assert all(np.array_equal(p.pose, q.pose) for p, q in zip(a.objects, b.objects))
    other = generate_scenes(3, 4, CONFIG, RIG)
    assert any([o.id for o in a.objects] != [o.id for o in b.objects]
               or not np.array_equal(a.objects[0].pose, b.objects[0].pose)
               for a, b in zip(again, other))


def test_single_kind_scene_and_bad_category():
    scene = single_kind_scene("diffuse", np.random.default_rng(0), CONFIG, RIG, n_objects=3)
    assert len(scene.objects) == 3 and {o.material.kind for o in scene.objects} == {"diffuse"}
    with pytest.raises(TranspecError, match="category"):
        generate_scene("s", {"top": "opaque", "sub": "single"}, np.random.default_rng(0),
                       CONFIG, RIG)
