"""The material library of the virtual buildings: matte paint, brick, concrete, carpet,
wood, glossy tiles, a glossy whiteboard, brushed metal, laminated posters, glass-fronted
displays, light sources.

Albedo levels follow real surfaces (white paint ~0.75, concrete ~0.4, carpet ~0.25);
specular strengths and exponents are chosen so that the co-located LED produces the
failure modes the paper describes: a whiteboard, a metal door or glazed tiles within
~1.5 m blow out at full power, matte walls never do.
"""

from __future__ import annotations

from lightning_pipe.sim.scene import Material

# Busy prints (a glass-fronted display must have texture for the glare to erase).
GLASS_PHOTOS = ("astronaut", "coffee", "chelsea", "motorcycle", "page", "coins", "ihc")
POSTER_PHOTOS = ("astronaut", "coffee", "chelsea", "rocket", "hubble", "motorcycle",
                 "camera", "moon", "coins", "page", "color", "ihc", "clock")

LIBRARY: tuple[Material, ...] = (
    # Walls: nearly textureless paint (features must come from posters and furniture).
    Material("paint_white", "paint", tile_m=2.5, gain=0.82, specular=0.02, shininess=8),
    Material("paint_grey", "paint", tile_m=2.5, gain=0.55, tint=(0.95, 0.97, 1.0),
             specular=0.02, shininess=8),
    Material("paint_beige", "paint", tile_m=2.5, gain=0.75, tint=(1.0, 0.92, 0.78),
             specular=0.02, shininess=8),
    Material("brick_wall", "brick", tile_m=1.4, gain=1.6, tint=(1.0, 0.72, 0.58)),
    Material("concrete_wall", "concrete", tile_m=2.0, gain=0.75),
    # Floors and ceilings.
    Material("concrete_floor", "concrete", tile_m=1.5, gain=0.7, specular=0.05, shininess=20),
    Material("polished_concrete", "concrete", tile_m=1.8, gain=0.6, specular=0.2,
             shininess=60),
    Material("terrazzo", "gravel", tile_m=0.8, gain=1.6, specular=0.12, shininess=80),
    Material("floor_tiles", "tiles", tile_m=1.2, gain=0.72, specular=0.15, shininess=90),
    Material("carpet", "carpet", tile_m=1.0, gain=0.65),
    Material("ceiling_panels", "ceiling", tile_m=1.2, gain=0.9),
    Material("ceiling_concrete", "concrete", tile_m=2.0, gain=0.6),
    # Furniture and fittings.
    Material("wood", "wood", tile_m=0.9, gain=0.9, specular=0.05, shininess=20),
    Material("wood_door", "wood", tile_m=1.0, gain=0.7, tint=(0.9, 0.8, 0.7), specular=0.06,
             shininess=25),
    Material("lacquer_cabinet", "paint", tile_m=1.0, gain=0.7, tint=(0.85, 0.9, 1.0),
             specular=0.25, shininess=120),
    Material("kitchen_cabinet", "paint", tile_m=1.0, gain=0.45, tint=(0.8, 0.9, 1.0),
             specular=0.2, shininess=100),
    Material("partition", "carpet", tile_m=0.8, gain=0.7, tint=(0.9, 0.95, 1.0)),
    Material("crate", "wood", tile_m=0.6, gain=0.8, tint=(1.0, 0.9, 0.75)),
    Material("grass_mat", "grass", tile_m=0.6, gain=1.4, tint=(0.6, 1.0, 0.5)),
    Material("pipe_metal", "brushed", tile_m=0.5, gain=0.5, specular=0.3, shininess=40),
    # Reflective surfaces: the 100 % failure modes.
    Material("whiteboard", "text", mapping="fit", gain=2.0, specular=0.25, shininess=200),
    Material("metal_door", "brushed", tile_m=1.0, gain=0.35, specular=0.55, shininess=60,
             specular_tint=(0.9, 0.93, 0.97)),
    Material("steel_appliance", "brushed", tile_m=0.8, gain=0.45, specular=0.45,
             shininess=50, specular_tint=(0.92, 0.94, 0.97)),
    Material("glazed_tiles", "tiles", tile_m=0.6, gain=0.85, tint=(0.92, 0.97, 1.0),
             specular=0.3, shininess=150),
    Material("calibration_board", "chessboard", mapping="fit", gain=0.85, specular=0.15,
             shininess=100),
    # Light sources: dusk/overcast windows (templates; scenarios set each window's
    # radiance, always far above the white level once exposed), a monitor, an exit sign.
    Material("window_daylight", "paint", gain=0.0, emission_nits=200.0, emission_cct_k=6500),
    Material("doorway_daylight", "paint", gain=0.0, emission_nits=150.0, emission_cct_k=6000),
    Material("monitor_glow", "paint", gain=0.0, emission_nits=120.0, emission_cct_k=7500),
    Material("exit_sign", "paint", gain=0.0, emission_nits=300.0, emission_cct_k=10000),
) + tuple(
    # Posters: matte paper, and a laminated (glossy) version of each.
    Material(f"poster_{p}", p, mapping="fit", gain=0.9, specular=0.03, shininess=10)
    for p in POSTER_PHOTOS
) + tuple(
    Material(f"glossy_{p}", p, mapping="fit", gain=0.9, specular=0.18, shininess=120)
    for p in POSTER_PHOTOS
) + tuple(
    Material(f"glass_{p}", p, mapping="fit", gain=0.35, specular=0.2, shininess=8)
    for p in GLASS_PHOTOS
)
