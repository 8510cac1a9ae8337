"""The object catalog of the virtual rig: stable ids, shapes from primitives, materials.

Each entry is a :class:`~transpec3d.sim.scene.SceneObject` in its own frame (z up, origin at
the centre of its footprint on the table top) with a stable id ``obj_000`` … that is the same
in every scene, so that ``split`` can keep an object in one split only. Hollow objects are
built so that every surface normal points out of the material (see
:mod:`transpec3d.sim.scene`): outer walls outward, inner walls toward the axis, rims up,
bottoms down and inner bottoms up.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from transpec3d.errors import TranspecError
from transpec3d.sim.scene import (
    BOX, CONE, DISC, SPHERE, Material, Primitive, SceneObject, box, cone_wall, cylinder_wall,
    disc, sphere)

# --- materials ----------------------------------------------------------------------------

BOROSILICATE = Material("borosilicate glass", "transparent", refractive_index=1.47,
                        albedo=0.0, roughness=0.0, absorption_per_mm=0.002)
SODA_LIME = Material("soda-lime glass", "transparent", refractive_index=1.51, albedo=0.0,
                     roughness=0.0, absorption_per_mm=0.004)
PMMA = Material("PMMA", "transparent", refractive_index=1.49, albedo=0.0, roughness=0.0,
                absorption_per_mm=0.001)
POLYSTYRENE = Material("polystyrene", "transparent", refractive_index=1.58, albedo=0.0,
                       roughness=0.02, absorption_per_mm=0.003)
FROSTED_GLASS = Material("frosted glass", "translucent", refractive_index=1.5, albedo=0.35,
                         roughness=0.6, absorption_per_mm=0.05)
OPAL_PMMA = Material("opal PMMA", "translucent", refractive_index=1.49, albedo=0.55,
                     roughness=0.4, absorption_per_mm=0.2)
MILKY_PE = Material("milky polyethylene", "translucent", refractive_index=1.54, albedo=0.5,
                    roughness=0.5, absorption_per_mm=0.1)
GLAZED_CERAMIC = Material("glazed ceramic", "specular", albedo=0.85, roughness=0.03)
MIRROR_PLASTIC = Material("mirror-coated plastic", "specular", albedo=0.9, roughness=0.01)
ALUMINIUM = Material("aluminium", "metal", albedo=0.8, roughness=0.15)
STAINLESS = Material("stainless steel", "metal", albedo=0.65, roughness=0.05)
CLING_FILM = Material("PE film", "thin_film", refractive_index=1.51, albedo=0.0,
                      roughness=0.05)
PET_FOIL = Material("PET foil", "thin_film", refractive_index=1.57, albedo=0.0, roughness=0.0)


def _diffuse(name: str, seed: int, albedo: float, scale_mm: float) -> Material:
    return Material(name, "diffuse", albedo=albedo, texture_seed=seed,
                    texture_scale_mm=scale_mm, roughness=0.8)


# --- composite shapes ---------------------------------------------------------------------

def solid_cylinder(radius: float, height: float, base_z: float = 0.0) -> list[Primitive]:
    """Closed cylinder on the plane z = `base_z`: wall, top disc, bottom disc."""
    return [cylinder_wall(radius, height, base=(0, 0, base_z)),
            disc(radius, centre=(0, 0, base_z + height)),
            disc(radius, centre=(0, 0, base_z), down=True)]


def hollow_cylinder(r_outer: float, height: float, wall: float,
                    bottom: float = 0.0) -> list[Primitive]:
    """A glass, beaker, vial (``bottom > 0``: closed bottom of that thickness) or an open
    tube (``bottom = 0``), all dimensions in mm."""
    r_inner = r_outer - wall
    if not 0 < r_inner < r_outer or not 0 <= bottom < height:
        raise TranspecError(f"hollow cylinder: bad wall {wall} / bottom {bottom} for "
                            f"radius {r_outer}, height {height}")
    parts = [cylinder_wall(r_outer, height),
             cylinder_wall(r_inner, height - bottom, base=(0, 0, bottom), inward=True),
             disc(r_outer, r_inner=r_inner, centre=(0, 0, height))]
    if bottom > 0:
        parts += [disc(r_outer, down=True), disc(r_inner, centre=(0, 0, bottom))]
    else:
        parts.append(disc(r_outer, r_inner=r_inner, down=True))
    return parts


def revolved_wall(profile, *, inward: bool = False) -> list[Primitive]:
    """Frustum walls through a profile ``[(r, z), …]`` with z non-decreasing (mm).

    Horizontal steps become annuli facing the side away from the material (for an outer
    wall: up where the profile narrows, down where it widens; reversed for an inner wall).
    """
    profile = np.asarray(profile, dtype=float)
    parts = []
    for (r0, z0), (r1, z1) in zip(profile[:-1], profile[1:], strict=True):
        if z1 < z0:
            raise TranspecError(f"profile heights must not decrease, got {z0} then {z1}")
        if z1 > z0:
            parts.append(cone_wall(r0, r1, z1 - z0, base=(0, 0, z0), inward=inward))
        elif r1 != r0:
            faces_down = (r1 > r0) != inward
            parts.append(disc(max(r0, r1), r_inner=min(r0, r1), centre=(0, 0, z0),
                              down=faces_down))
    return parts


def revolved_solid(profile) -> list[Primitive]:
    """Closed solid of revolution: profile walls, a bottom disc and a top disc (mm)."""
    profile = np.asarray(profile, dtype=float)
    (r_bottom, z_bottom), (r_top, z_top) = profile[0], profile[-1]
    parts = revolved_wall(profile) + [disc(r_bottom, centre=(0, 0, z_bottom), down=True)]
    if r_top > 0:
        parts.append(disc(r_top, centre=(0, 0, z_top)))
    return parts


def revolved_shell(profile, wall: float, bottom: float, *,
                   base_disc: bool = True) -> list[Primitive]:
    """Open-topped vessel (flask, vase, bottle) with a closed bottom of thickness `bottom`.

    The inner profile is the outer one moved toward the axis by `wall` (mm), from the
    inner bottom up to the rim, where an annulus closes the wall. Without `base_disc` the
    outer bottom is left open for a stem that continues the outer wall downwards.
    """
    outer = np.asarray(profile, dtype=float)
    z_rim = outer[-1, 1]
    inner_z = np.concatenate([[bottom], outer[outer[:, 1] > bottom, 1]])
    inner_r = np.interp(inner_z, outer[:, 1], outer[:, 0]) - wall
    if np.any(inner_r <= 0):
        raise TranspecError(f"wall {wall} mm is too thick for the profile's narrowest radius")
    inner = np.column_stack([inner_r, inner_z])
    parts = (revolved_wall(outer) + revolved_wall(inner, inward=True)
             + [disc(inner_r[0], centre=(0, 0, bottom)),
                disc(outer[-1, 0], r_inner=inner_r[-1], centre=(0, 0, z_rim))])
    if base_disc:
        parts.append(disc(outer[0, 0], centre=(0, 0, outer[0, 1]), down=True))
    return parts


def block(size) -> list[Primitive]:
    """Box standing on the table, edge lengths `size` (x, y, z) in mm."""
    size = np.asarray(size, dtype=float)
    return [box(size, (0.0, 0.0, size[2] / 2))]


def ball(radius: float) -> list[Primitive]:
    """Sphere resting on the table."""
    return [sphere(radius, (0.0, 0.0, radius))]


def stemmed_glass(bowl_profile, wall: float, stem_height: float, foot_radius: float,
                  foot_height: float) -> list[Primitive]:
    """Wine glass: a foot, a stem of the bowl profile's bottom radius, and the bowl (mm).

    The stem continues the bowl's outer wall downwards and stands on the foot, so the
    three parts form one closed glass surface.
    """
    bowl = np.asarray(bowl_profile, dtype=float) + [0.0, foot_height + stem_height]
    stem_radius, bowl_bottom = bowl[0]
    return ([cylinder_wall(foot_radius, foot_height),
             disc(foot_radius, down=True),
             disc(foot_radius, r_inner=stem_radius, centre=(0, 0, foot_height)),
             cylinder_wall(stem_radius, stem_height, base=(0, 0, foot_height))]
            + revolved_shell(bowl, wall, bowl_bottom + wall, base_disc=False))


# --- the catalog --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CatalogItem:
    """A catalog object with what the scene generator needs to place it.

    Attributes
    ----------
    object : SceneObject
    footprint_radius_mm : float
        Radius of a circle about the object's z axis that contains it (mm).
    height_mm : float
        Height above the table (mm).
    """

    object: SceneObject
    footprint_radius_mm: float
    height_mm: float

    @property
    def kind(self) -> str:
        """Material kind of the object."""
        return self.object.material.kind


FLASK = [(32.0, 0.0), (32.0, 4.0), (13.0, 62.0), (12.0, 66.0), (12.0, 88.0)]
VASE = [(20.0, 0.0), (28.0, 25.0), (30.0, 40.0), (24.0, 62.0), (16.0, 75.0), (18.0, 85.0)]
BOTTLE = [(24.0, 0.0), (24.0, 55.0), (20.0, 65.0), (10.0, 75.0), (9.0, 92.0)]
SMALL_BOTTLE = [(15.0, 0.0), (15.0, 40.0), (7.0, 50.0), (6.0, 62.0)]
BOWL = [(3.0, 0.0), (20.0, 8.0), (28.0, 25.0), (27.0, 42.0)]
DIFFUSE_VASE = [(18.0, 0.0), (24.0, 20.0), (20.0, 45.0), (14.0, 65.0)]


def _entries() -> list[tuple[str, Material, list[Primitive]]]:
    """(name, material, primitives) in catalog-id order.

    Append only: the position in this list is the stable id.
    """
    return [
        ("drinking glass", SODA_LIME, hollow_cylinder(34.0, 95.0, 2.2, 6.0)),
        ("wine glass", SODA_LIME, stemmed_glass(BOWL, 1.5, 40.0, 30.0, 4.0)),
        ("small vial", BOROSILICATE, hollow_cylinder(8.0, 45.0, 1.0, 1.5)),
        ("vial", BOROSILICATE, hollow_cylinder(11.0, 60.0, 1.2, 2.0)),
        ("glass tube", BOROSILICATE, hollow_cylinder(7.5, 80.0, 1.0)),
        ("thick PMMA tube", PMMA, hollow_cylinder(25.0, 50.0, 5.0)),
        ("Erlenmeyer flask", BOROSILICATE, revolved_shell(FLASK, 1.8, 3.0)),
        ("glass vase", SODA_LIME, revolved_shell(VASE, 3.0, 6.0)),
        ("glass bottle", SODA_LIME, revolved_shell(BOTTLE, 2.5, 5.0)),
        ("PMMA block", PMMA, block((60.0, 40.0, 30.0))),
        ("PMMA cube", PMMA, block((40.0, 40.0, 40.0))),
        ("PMMA disc", PMMA, solid_cylinder(30.0, 10.0)),
        ("glass ball 30", BOROSILICATE, ball(15.0)),
        ("glass ball 40", SODA_LIME, ball(20.0)),
        ("PMMA rod", PMMA, solid_cylinder(12.0, 70.0)),
        ("beaker", BOROSILICATE, hollow_cylinder(28.0, 70.0, 1.5, 2.0)),
        ("polystyrene box", POLYSTYRENE, block((50.0, 30.0, 25.0))),
        ("frosted vase", FROSTED_GLASS, revolved_shell(VASE, 3.0, 6.0)),
        ("opal block", OPAL_PMMA, block((45.0, 45.0, 20.0))),
        ("milky bottle", MILKY_PE, revolved_shell(SMALL_BOTTLE, 1.5, 2.0)),
        ("glazed cup", GLAZED_CERAMIC, hollow_cylinder(26.0, 60.0, 4.0, 6.0)),
        ("mirror ball", MIRROR_PLASTIC, ball(18.0)),
        ("aluminium can", ALUMINIUM, solid_cylinder(26.0, 80.0)),
        ("steel ball", STAINLESS, ball(12.0)),
        ("steel block", STAINLESS, block((40.0, 25.0, 20.0))),
        ("film cup", CLING_FILM, hollow_cylinder(30.0, 65.0, 0.3, 0.3)),
        ("PET foil", PET_FOIL, block((70.0, 0.4, 60.0))),
        ("cardboard box", _diffuse("cardboard", 101, 0.6, 2.5), block((50.0, 40.0, 35.0))),
        ("wooden block", _diffuse("wood", 102, 0.5, 1.5), block((30.0, 70.0, 25.0))),
        ("painted cylinder", _diffuse("paint", 103, 0.7, 3.0), solid_cylinder(20.0, 60.0)),
        ("textured ball", _diffuse("stone", 104, 0.45, 2.0), ball(18.0)),
        ("ceramic vase (matte)", _diffuse("bisque", 105, 0.65, 2.0), revolved_solid(DIFFUSE_VASE)),
        ("PMMA flask", PMMA, revolved_shell(FLASK, 2.5, 4.0)),
        ("vial (thin film)", PET_FOIL, hollow_cylinder(12.0, 55.0, 0.3, 0.3)),
    ]


@cache
def catalog() -> tuple[CatalogItem, ...]:
    """Every catalog object, in id order (``obj_000`` first)."""
    items = []
    for index, (name, material, parts) in enumerate(_entries()):
        obj = SceneObject(id=f"obj_{index:03d}", name=name, material=material,
                          primitives=tuple(parts))
        items.append(CatalogItem(obj, *_envelope(parts)))
    return tuple(items)


def _envelope(parts: list[Primitive]) -> tuple[float, float]:
    """Footprint radius about z and height (mm) of primitives that are only translated."""
    radius, height = 0.0, 0.0
    for part in parts:
        if not np.allclose(part.pose[:3, :3], np.eye(3)):
            raise TranspecError("catalog primitives are placed by translations only")
        x, y, z = part.pose[:3, 3]
        p = part.params
        reach, top = {SPHERE: (p[0], z + p[0]), CONE: (max(p[0], p[1]), z + p[2]),
                      DISC: (p[1], z), BOX: (np.hypot(p[0], p[1]), z + p[2])}[part.kind]
        radius = max(radius, float(np.hypot(x, y) + reach))
        height = max(height, float(top))
    return radius, height


def catalog_item(object_id: str) -> CatalogItem:
    """The catalog entry with id `object_id` (``obj_012``)."""
    for item in catalog():
        if item.object.id == object_id:
            return item
    raise TranspecError(f"unknown catalog object id {object_id!r} "
                        f"(known: obj_000 … obj_{len(catalog()) - 1:03d})")
