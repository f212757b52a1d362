"""lightning-pipe: task-aware active illumination for robot perception (Lightning)."""

# The one place the version is written (pyproject.toml reads it). A literal, not
# importlib.metadata: looking the installed distribution up cost every process 0.08 s,
# paid twice by each SLAM run (the command and its ORB-SLAM3 child).
__version__ = "0.1.0"

__all__ = ["__version__"]
