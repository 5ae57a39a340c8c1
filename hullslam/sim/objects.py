"""The a-priori object map of a simulated world: weld lines, the bilge keel and the scenario's
objects on a hull (``HullObject`` rectangles in the hull chart)."""

from __future__ import annotations

import numpy as np

from hullslam import HullSlamError
from hullslam.config.schema import WorldConfig
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull


def build_objects(world: WorldConfig, hull: Hull) -> list[HullObject]:
    """All objects of a world on a hull, sorted by id.

    Weld butts cross the ship (full girth) every ``butt_spacing_m`` from ``butt_offset_m`` over
    the hull length ("butt_012" is the butt at s = offset + 12 * spacing); weld seams run along
    the whole ship every ``seam_spacing_m`` of girth ("seam_03" at g = 3 * spacing; none at the
    waterline g = 0); the bilge keel sits on the middle of the port bilge; then ``world.objects``.

    Raises:
        HullSlamError: an id occurs twice (in the config, or clashing with a generated one).
    """
    girth = float(hull.girth_total_m)
    out: list[HullObject] = []
    n_butts = int(np.floor((hull.length_m - world.butt_offset_m) / world.butt_spacing_m + 1e-9))
    for k in range(n_butts + 1):
        s = world.butt_offset_m + k * world.butt_spacing_m
        if s <= hull.length_m:
            out.append(HullObject(f"butt_{k:03d}", "weld_butt", float(s), 0.5 * girth,
                                  world.weld_width_m, girth, world.weld_height_m))
    k = 1
    while k * world.seam_spacing_m < girth - 1e-9:
        out.append(HullObject(f"seam_{k:02d}", "weld_seam", 0.5 * hull.length_m,
                              k * world.seam_spacing_m, hull.length_m, world.weld_width_m,
                              world.weld_height_m))
        k += 1
    if world.bilge_keel:
        s0, s1 = world.bilge_keel_s_m
        br = hull.girth_breaks_m
        out.append(HullObject("bilge_keel", "bilge_keel", 0.5 * (s0 + s1),
                              float(0.5 * (br[1] + br[2])),
                              abs(s1 - s0), world.bilge_keel_width_m, world.bilge_keel_height_m))
    generated = {o.id for o in out}
    seen: set[str] = set()
    for i, o in enumerate(world.objects):
        if o.id in seen or o.id in generated:
            raise HullSlamError(f"world.objects[{i}].id: duplicate object id '{o.id}'")
        seen.add(o.id)
        out.append(HullObject(o.id, o.type, o.s_m, o.g_m, o.length_m, o.width_m, o.height_m,
                              o.label))
    return sorted(out, key=lambda o: o.id)
