"""Image utility: how good one captured candidate image is for feature-based perception.

The paper uses NightHawk's ``M_feat = mean(R) · mean(Q)²`` with R2D2's repeatability map R
and reliability map Q (both in [0, 1]); its penalty is ``D = 1 - M_feat``. R2D2's weights
cannot ship here, so the default scorer ``stability`` measures the same two things without
weights, on a fixed grid of cells (the per-pixel maps' stand-in, so a score is comparable
across frames whatever the number of features):

* **repeatability** — a keypoint of the capture is *repeatable* if FAST re-detects it within
  ``radius`` px in an independent re-recording of the same radiance (a fresh draw of the
  sensor's noise). Dark frames fail (their corners are noise or below FAST's fixed
  contrast threshold), clipped areas fail (no corners inside a flat white blob).
* **reliability** — a keypoint is *reliable* if its ORB descriptor, matched against all
  descriptors of the re-recording, finds its own re-detection as nearest neighbour and
  passes the ratio test: noise-driven descriptors flip bits, repetitive texture fails the
  ratio test — what R2D2's reliability (descriptor matchability) expresses.

Each cell's R (Q) is the fraction of its strongest ``per_cell`` keypoints that are
repeatable (reliable), 0 for a cell without keypoints; ``mean(R)`` and ``mean(Q)`` average
over all cells, so utility = coverage × stability, in [0, 1].

Learned scorers plug in by name: :class:`MapScorer` takes any function image -> (R, Q) maps
(``name: maps``, ``entry_point: "module:factory"``) and :class:`R2D2Scorer` wraps a user's
R2D2 checkout and weights. Both import lazily and fail with a ConfigError naming the key.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from lightning_pipe.digest import file_sha256
from lightning_pipe.errors import ConfigError
from lightning_pipe.imaging import linear_to_rgb8
from lightning_pipe.params import Params, named_block
from lightning_pipe.scores.capture import Capture
from lightning_pipe.scores.features import BinaryFeatures, second_best, similarity_matrix


class UtilityScorer(Protocol):
    """image(s) -> utility in [0, 1] (higher is better; the oracle uses D = 1 - utility)."""

    name: str

    def params(self) -> dict[str, Any]:
        """Every setting that changes the scores (stored in the cache metadata)."""

    def utility(self, captures: Sequence[Capture]) -> np.ndarray:
        """(N,) float64 utilities of N captures."""


ScorerFactory = Callable[[Params], UtilityScorer]
SCORERS: dict[str, ScorerFactory] = {}


def register_scorer(name: str) -> Callable[[ScorerFactory], ScorerFactory]:
    """Make a scorer available as ``scorer: {name: <name>, ...}`` in the scores params."""
    def deco(factory: ScorerFactory) -> ScorerFactory:
        SCORERS[name] = factory
        return factory
    return deco


def build_scorer(spec: Mapping[str, Any] | None, key: str = "scorer") -> UtilityScorer:
    """A scorer from its params block ``{name: ..., <its parameters>}`` (default ``stability``)."""
    block = named_block("scores.scorer", spec, key)
    name = block.choice("name", sorted(SCORERS))
    return SCORERS[name](block)


def m_feat(repeatability: np.ndarray, reliability: np.ndarray) -> float:
    """NightHawk's M_feat = mean(R) · mean(Q)² of two maps in [0, 1]."""
    r = float(np.clip(np.mean(repeatability), 0.0, 1.0)) if np.size(repeatability) else 0.0
    q = float(np.clip(np.mean(reliability), 0.0, 1.0)) if np.size(reliability) else 0.0
    return r * q * q


class FeatureStabilityScorer:
    """Weight-free M_feat: repeatability under a noise resample × descriptor reliability²."""

    name = "stability"
    #: It compares two independent recordings of each candidate (draws 0 and 1), which a
    #: decomposition carrying its capture's noise cannot give (compute_chunk refuses it).
    needs_independent_draws = True

    def __init__(self, cell: int = 16, border: int = 16, fast_threshold: int = 12,
                 per_cell: int = 2, radius: float = 1.5, ratio: float = 0.8):
        import cv2

        self.cell, self.border, self.fast_threshold = cell, border, fast_threshold
        self.per_cell, self.radius, self.ratio = per_cell, radius, ratio
        self._fast = cv2.FastFeatureDetector_create(threshold=fast_threshold,
                                                    nonmaxSuppression=True)
        # Descriptors only (keypoints come from FAST); patch 31 as the matcher's ORB. ORB drops
        # keypoints closer than edgeThreshold to the border: the grid starts there.
        self._orb = cv2.ORB_create(edgeThreshold=border, patchSize=31)

    @classmethod
    def from_params(cls, p: Params) -> FeatureStabilityScorer:
        p.check_known({"name", "cell", "border", "fast_threshold", "per_cell", "radius", "ratio"})
        return cls(cell=p.integer("cell", minimum=4),
                   border=p.integer("border", minimum=16),
                   fast_threshold=p.integer("fast_threshold", minimum=1, maximum=254),
                   per_cell=p.integer("per_cell", minimum=1),
                   radius=p.number("radius", minimum=0.0, strict_min=True),
                   ratio=p.number("ratio", minimum=0.0, maximum=1.0, strict_min=True))

    def params(self) -> dict[str, Any]:
        return {"name": self.name, "cell": self.cell, "border": self.border,
                "fast_threshold": self.fast_threshold, "per_cell": self.per_cell,
                "radius": self.radius, "ratio": self.ratio}

    def utility(self, captures: Sequence[Capture]) -> np.ndarray:
        return np.array([self.maps_mean(c.gray8(0), c.gray8(1))[2] for c in captures])

    def _grid(self, shape: tuple[int, int]) -> tuple[int, int]:
        h, w = shape
        rows = (h - 2 * self.border) // self.cell
        cols = (w - 2 * self.border) // self.cell
        if rows < 1 or cols < 1:
            raise ConfigError("scores.scorer.cell",
                              f"image {w}x{h} leaves no {self.cell}px cell inside a "
                              f"{self.border}px border")
        return rows, cols

    def _cells(self, points: np.ndarray, cols: int) -> tuple[np.ndarray, np.ndarray]:
        """Grid column and row of each point (may be outside the grid)."""
        cx = np.floor((points[:, 0] - self.border) / self.cell).astype(np.intp)
        cy = np.floor((points[:, 1] - self.border) / self.cell).astype(np.intp)
        return cx, cy

    def _keypoints(self, gray: np.ndarray, rows: int, cols: int):
        """(FAST corners kept: the strongest ``per_cell`` of each grid cell, all corner points)."""
        kps = self._fast.detect(gray)
        if not kps:
            return [], np.zeros((0, 2), np.float32)
        pts = np.array([k.pt for k in kps], dtype=np.float32)
        resp = np.array([k.response for k in kps], dtype=np.float32)
        cx, cy = self._cells(pts, cols)
        inside = (cx >= 0) & (cx < cols) & (cy >= 0) & (cy < rows)
        idx = np.flatnonzero(inside)
        cell_id = cy[idx] * cols + cx[idx]
        order = np.lexsort((-resp[idx], cell_id))
        idx, cell_id = idx[order], cell_id[order]
        first = np.r_[0, np.flatnonzero(np.diff(cell_id)) + 1]
        rank = np.arange(len(idx)) - np.repeat(first, np.diff(np.r_[first, len(idx)]))
        keep = idx[rank < self.per_cell]
        return [kps[i] for i in keep], pts

    def maps_mean(self, gray: np.ndarray, regray: np.ndarray) -> tuple[float, float, float]:
        """(mean R, mean Q, M_feat) of a capture ``gray`` against its re-recording ``regray``."""

        grid_rows, grid_cols = self._grid(gray.shape)
        kps0, _ = self._keypoints(gray, grid_rows, grid_cols)
        kps1, all1 = self._keypoints(regray, grid_rows, grid_cols)
        n_cells = grid_rows * grid_cols
        if not kps0:
            return 0.0, 0.0, 0.0
        kps0, desc0 = self._orb.compute(gray, kps0)
        kps1, desc1 = self._orb.compute(regray, kps1)
        f0 = BinaryFeatures.from_opencv(kps0, desc0)
        f1 = BinaryFeatures.from_opencv(kps1, desc1)
        cx, cy = self._cells(f0.points, grid_cols)  # after compute: ORB may drop some
        cells0 = cy * grid_cols + cx
        # Repeatable: some re-recorded FAST corner (any, not only the kept ones) within
        # ``radius``, by exact distance, as the reliability test below measures it (a
        # dilated pixel mask reached √5 px at radius 1.5).
        repeatable = has_neighbour_within(f0.points, all1, self.radius)
        reliable = np.zeros(len(f0), bool)
        if len(f1):
            sim = similarity_matrix(f0, f1)  # nbits - 2·hamming
            rows = np.arange(len(f0))
            nearest = sim.argmax(axis=1)
            d1 = 0.5 * (f0.nbits - sim[rows, nearest])
            d2 = 0.5 * (f0.nbits - second_best(sim, rows, nearest))
            close = np.linalg.norm(f1.points[nearest] - f0.points, axis=1) <= self.radius
            reliable = close & (d1 < self.ratio * d2)
        counts = np.bincount(cells0, minlength=n_cells).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            r_cell = np.where(counts > 0, np.bincount(cells0, repeatable, n_cells) / counts, 0.0)
            q_cell = np.where(counts > 0, np.bincount(cells0, reliable, n_cells) / counts, 0.0)
        return float(r_cell.mean()), float(q_cell.mean()), m_feat(r_cell, q_cell)


def has_neighbour_within(points: np.ndarray, others: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: whether each of ``points`` (N, 2) has one of ``others`` (M, 2) within
    ``radius`` pixels (Euclidean, inclusive)."""
    if len(points) == 0 or len(others) == 0:
        return np.zeros(len(points), bool)
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(np.asarray(others, np.float64)).query(
        np.asarray(points, np.float64), k=1)
    return np.asarray(distance <= radius)


@register_scorer("stability")
def _stability(p: Params) -> UtilityScorer:
    return FeatureStabilityScorer.from_params(p)


MapsFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class MapScorer:
    """A learned scorer: ``maps(rgb8 (H, W, 3) uint8) -> (R, Q)`` maps in [0, 1], then M_feat.

    The image given is the capture as recorded (draw 0) through the fixed response curve.
    """

    name = "maps"

    def __init__(self, maps: MapsFunction, settings: Mapping[str, Any]):
        self._maps = maps
        self._settings = dict(settings)

    def params(self) -> dict[str, Any]:
        return {"name": self.name, **self._settings}

    def utility(self, captures: Sequence[Capture]) -> np.ndarray:
        out = []
        for c in captures:
            rep, rel = self._maps(linear_to_rgb8(c.recorded_linear(0)))
            out.append(m_feat(np.asarray(rep, np.float64), np.asarray(rel, np.float64)))
        return np.array(out)


def _import(module: str, key: str, hint: str):
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ConfigError(key, f"cannot import '{module}' ({exc}); {hint}") from exc


def distribution_version(module_name: str) -> str | None:
    """The installed version of the distribution that provides ``module_name`` (None if
    none is known): a plugged-in scorer or matcher is recorded by it, so an upgrade shows."""
    from importlib import metadata

    top = module_name.split(".")[0]
    for dist in metadata.packages_distributions().get(top, [top]):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return None


@register_scorer("maps")
def _maps(p: Params) -> UtilityScorer:
    """``entry_point: "package.module:factory"``; ``factory(**options)`` returns the maps function."""
    p.check_known({"name", "entry_point", "options"})
    entry = p.optional_string("entry_point")
    if not entry or ":" not in entry:
        raise ConfigError(p.key("entry_point"), "needs 'package.module:factory'")
    module_name, attr = entry.split(":", 1)
    module = _import(module_name, p.key("entry_point"), "install the package that provides it")
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(p.key("entry_point"), f"'{module_name}' has no callable '{attr}'")
    options = p.data["options"]
    if not isinstance(options, Mapping):
        raise ConfigError(p.key("options"), "must be a mapping of keyword arguments")
    return MapScorer(factory(**options), {"entry_point": entry, "options": dict(options),
                                          "package_version": distribution_version(module_name)})


class R2D2Scorer(MapScorer):
    """NightHawk's scorer proper: R2D2's repeatability and reliability maps.

    Needs a checkout of naver/r2d2 (``repo``: its directory, put on ``sys.path``) and a
    checkpoint (``weights``); R2D2 is CC BY-NC-SA, so neither ships with this project.
    Not exercised here beyond its error paths (no weights available).
    """

    name = "r2d2"

    @classmethod
    def from_params(cls, p: Params) -> R2D2Scorer:
        p.check_known({"name", "repo", "weights", "device"})
        weights = p.optional_string("weights")
        if not weights or not Path(weights).is_file():
            raise ConfigError(p.key("weights"), f"R2D2 checkpoint not found: {weights!r}")
        repo = p.optional_string("repo")
        device = p.string("device")
        if repo:
            if not Path(repo, "extract.py").is_file():
                raise ConfigError(p.key("repo"), f"{repo} is not an R2D2 checkout (no extract.py)")
            sys.path.insert(0, str(Path(repo).resolve()))
        torch = _import("torch", p.key("device"), "R2D2 needs torch")
        extract = _import("extract", p.key("repo"), "point 'repo' at a checkout of naver/r2d2")
        net = extract.load_network(weights).to(device).eval()
        mean = torch.tensor([0.485, 0.456, 0.406], device=device).view(1, 3, 1, 1)
        std = torch.tensor([0.229, 0.224, 0.225], device=device).view(1, 3, 1, 1)

        def maps(rgb8: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            img = torch.from_numpy(rgb8).to(device).permute(2, 0, 1)[None].float() / 255.0
            with torch.no_grad():
                res = net(imgs=[(img - mean) / std])
            return (res["repeatability"][0][0, 0].cpu().numpy(),
                    res["reliability"][0][0, 0].cpu().numpy())

        # The checkpoint by content: one replaced at the same path scores differently.
        return cls(maps, {"repo": repo, "weights": weights, "weights_sha256": file_sha256(weights),
                          "device": device})


@register_scorer("r2d2")
def _r2d2(p: Params) -> UtilityScorer:
    return R2D2Scorer.from_params(p)
