"""ILC, the illumination control policy: the oracle distilled into a real-time controller.

Stages: :mod:`.data` (multi-stride tuples from oracle schedules), :mod:`.model` (CLID
encoder + MLP head), :mod:`.train` (behaviour cloning), :mod:`.rollout` (held commands,
offline replay), :mod:`.online` (closed loop in the simulator, recorded as a bag),
:mod:`.evaluate` / :mod:`.metrics` (against the oracle), :mod:`.controller` (deployment,
ONNX), :mod:`.figure` (Fig. 5); :mod:`.cli` the commands.
"""

from lightning_pipe.policy.params import PolicyParams

__all__ = ["PolicyParams"]
