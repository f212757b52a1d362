"""lightning-pipe: task-aware active illumination for robot perception (Lightning)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("lightning-pipe")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"

__all__ = ["__version__"]
