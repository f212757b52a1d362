"""The virtual robot: a physically based simulator of a mobile robot with a stereo camera
and a co-located onboard light, the pipeline's default data source and its ground truth.

Scenes of textured axis-aligned quads (``scene``, ``materials``, ``textures``), lamps and
windows, an LED beside the lens, an exact ray caster (``raycast``) and a shader that returns
the ambient image A and the light's contribution S per unit level (``render``), so that a
capture at level k is the sensor's record of A + k S. ``scenarios`` holds the named,
seeded buildings and paths, ``motion`` the walking trajectories, ``robot`` the closed-loop
``VirtualRobot``, ``writers`` the MCAP / DNG / EXR outputs.
"""

from __future__ import annotations

__all__ = ["Frame", "VirtualRobot", "build_scenario", "scenario_names"]


def __getattr__(name: str):  # lazy: keep ``import lightning_pipe.sim`` light
    if name in ("Frame", "VirtualRobot"):
        from lightning_pipe.sim import robot

        return getattr(robot, name)
    if name in ("build_scenario", "scenario_names"):
        from lightning_pipe.sim import scenarios

        return getattr(scenarios, name)
    raise AttributeError(name)
