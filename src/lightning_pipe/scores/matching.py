"""Matching score M_t,t+1(k, l): how well frame t at level k and frame t+1 at level l match.

The interface follows the paper's use of MASt3R: every candidate image is *encoded once*
(:meth:`Matcher.encode`) and its encoding is reused for all K pairs it takes part in —
frame t+1's encodings become frame t's in the next step, so a sequence costs T·K
encodings instead of 2·(T−1)·K² — and :meth:`Matcher.score` turns K × K encodings into
K × K scores in [0, 1], normalised by a fixed maximum so scores compare across frames.

Default ``orb`` (CPU, weight-free): ORB on the captured 8-bit image, mutual nearest
neighbours in Hamming distance with a distance cap and ratio test, RANSAC fundamental (or
essential) matrix, then ``unique verified matches / max_matches`` (default ``nfeatures``,
the most ORB can give), clipped to 1. ``mast3r``: the paper's matcher behind the same
interface (unique reciprocal matches on the subsample grid over the grid size); it imports
``mast3r`` lazily and needs its weights and, in practice, a GPU.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from lightning_pipe.errors import ConfigError
from lightning_pipe.imaging import linear_to_rgb8
from lightning_pipe.params import Params, named_block
from lightning_pipe.scores.capture import Capture
from lightning_pipe.scores.features import (
    BinaryFeatures,
    mutual_nearest,
    second_best,
    similarity_matrix,
)


class Matcher(Protocol):
    name: str

    def params(self) -> dict[str, Any]:
        """Every setting that changes the scores (stored in the cache metadata)."""

    def encode(self, captures: Sequence[Capture]) -> list[Any]:
        """One reusable encoding per capture."""

    def score(self, first: Sequence[Any], second: Sequence[Any]) -> np.ndarray:
        """(len(first), len(second)) float64 scores in [0, 1]."""


MatcherFactory = Callable[[Params, Mapping[str, Any]], Matcher]
MATCHERS: dict[str, MatcherFactory] = {}


def register_matcher(name: str) -> Callable[[MatcherFactory], MatcherFactory]:
    """Make a matcher available as ``matcher: {name: <name>, ...}``; the factory gets the
    params block and a context (``intrinsics``, ``height``, ``width`` of the sequence)."""
    def deco(factory: MatcherFactory) -> MatcherFactory:
        MATCHERS[name] = factory
        return factory
    return deco


def build_matcher(spec: Mapping[str, Any] | None, context: Mapping[str, Any] | None = None,
                  key: str = "matcher") -> Matcher:
    block = named_block("scores.matcher", spec, key)
    name = block.choice("name", sorted(MATCHERS))
    return MATCHERS[name](block, dict(context or {}))


class OrbMatcher:
    """ORB + mutual NN + ratio test + RANSAC epipolar verification; unique inliers / maximum."""

    name = "orb"

    def __init__(self, nfeatures: int = 500, nlevels: int = 8, scale_factor: float = 1.2,
                 fast_threshold: int = 12, patch_size: int = 31, max_distance: float = 64.0,
                 ratio: float = 0.9,
                 geometry: str = "fundamental", ransac_threshold: float = 1.0,
                 confidence: float = 0.99, max_matches: int | None = None,
                 intrinsics: Mapping[str, float] | None = None):
        import cv2

        self.nfeatures, self.nlevels, self.scale_factor = nfeatures, nlevels, scale_factor
        self.fast_threshold, self.patch_size = fast_threshold, patch_size
        self.max_distance, self.ratio = max_distance, ratio
        self.geometry, self.ransac_threshold, self.confidence = geometry, ransac_threshold, confidence
        self.max_matches = int(max_matches or nfeatures)
        self.min_matches = 8 if geometry == "fundamental" else 5
        self.camera = None
        if geometry == "essential":
            if not intrinsics:
                raise ConfigError("scores.matcher.geometry",
                                  "essential needs the camera intrinsics in the input metadata")
            self.camera = np.array([[intrinsics["fx"], 0, intrinsics["cx"]],
                                    [0, intrinsics["fy"], intrinsics["cy"]], [0, 0, 1]], float)
        self._orb = cv2.ORB_create(nfeatures=nfeatures, scaleFactor=scale_factor, nlevels=nlevels,
                                   fastThreshold=fast_threshold, patchSize=patch_size,
                                   edgeThreshold=patch_size)
        self.extractions = 0

    @classmethod
    def from_params(cls, p: Params, context: Mapping[str, Any]) -> OrbMatcher:
        p.check_known({"name", "nfeatures", "nlevels", "scale_factor", "fast_threshold",
                       "patch_size", "max_distance", "ratio", "geometry", "ransac_threshold", "confidence",
                       "max_matches"})
        nfeatures = p.integer("nfeatures", minimum=8)
        # max_matches has no schema default: it is nfeatures unless given
        max_matches = p.integer("max_matches", minimum=1) if "max_matches" in p.data else nfeatures
        return cls(nfeatures=nfeatures,
                   nlevels=p.integer("nlevels", minimum=1, maximum=16),
                   scale_factor=p.number("scale_factor", minimum=1.0, strict_min=True),
                   fast_threshold=p.integer("fast_threshold", minimum=1, maximum=254),
                   patch_size=p.integer("patch_size", minimum=7, maximum=63),
                   max_distance=p.number("max_distance", minimum=0, maximum=256),
                   ratio=p.number("ratio", minimum=0, maximum=1, strict_min=True),
                   geometry=p.choice("geometry", ("fundamental", "essential")),
                   ransac_threshold=p.number("ransac_threshold", minimum=0, strict_min=True),
                   confidence=p.number("confidence", minimum=0, maximum=1, strict_min=True),
                   max_matches=max_matches,
                   intrinsics=context.get("intrinsics"))

    def params(self) -> dict[str, Any]:
        return {"name": self.name, "nfeatures": self.nfeatures, "nlevels": self.nlevels,
                "scale_factor": self.scale_factor, "fast_threshold": self.fast_threshold,
                "patch_size": self.patch_size, "max_distance": self.max_distance, "ratio": self.ratio,
                "geometry": self.geometry, "ransac_threshold": self.ransac_threshold,
                "confidence": self.confidence, "max_matches": self.max_matches}

    def encode(self, captures: Sequence[Capture]) -> list[BinaryFeatures]:
        out = []
        for c in captures:
            keypoints, descriptors = self._orb.detectAndCompute(c.gray8(0), None)
            out.append(BinaryFeatures.from_opencv(keypoints, descriptors))
        self.extractions += len(captures)
        return out

    def score(self, first: Sequence[BinaryFeatures], second: Sequence[BinaryFeatures]
              ) -> np.ndarray:
        return np.array([[self.score_pair(a, b) for b in second] for a in first], dtype=np.float64)

    def verified_matches(self, a: BinaryFeatures, b: BinaryFeatures) -> int:
        """Unique matches that survive mutual NN, distance cap, ratio test and RANSAC."""
        import cv2

        if len(a) < self.min_matches or len(b) < self.min_matches:
            return 0
        # Work in similarity s = nbits - 2·hamming: one BLAS product, no extra pass.
        sim = similarity_matrix(a, b)
        rows, cols = mutual_nearest(sim)
        nbits = a.nbits
        d = 0.5 * (nbits - sim[rows, cols])
        keep = d <= self.max_distance
        if self.ratio < 1.0:
            keep &= d < self.ratio * 0.5 * (nbits - second_best(sim, rows, cols))
        rows, cols = rows[keep], cols[keep]
        if len(rows) < self.min_matches:
            return 0
        pa, pb = a.points[rows], b.points[cols]
        if self.camera is None:
            model, mask = cv2.findFundamentalMat(pa, pb, cv2.FM_RANSAC, self.ransac_threshold,
                                                 self.confidence)
        else:
            model, mask = cv2.findEssentialMat(pa, pb, self.camera, cv2.RANSAC, self.confidence,
                                               self.ransac_threshold)
        if model is None or mask is None:
            return 0
        inliers = mask.ravel().astype(bool)
        # ORB's pyramid can put two keypoints on one spot: count each location once.
        unique_a = len(np.unique(np.rint(pa[inliers]).astype(np.int32), axis=0))
        unique_b = len(np.unique(np.rint(pb[inliers]).astype(np.int32), axis=0))
        return min(unique_a, unique_b)

    def score_pair(self, a: BinaryFeatures, b: BinaryFeatures) -> float:
        return min(1.0, self.verified_matches(a, b) / self.max_matches)


@register_matcher("orb")
def _orb(p: Params, context: Mapping[str, Any]) -> Matcher:
    return OrbMatcher.from_params(p, context)


class Mast3rMatcher:
    """The paper's matcher: MASt3R dense descriptors, reciprocal NNs on a subsample grid.

    Each capture is encoded once by MASt3R's ViT encoder; a pair runs the decoder and heads
    on the two cached encodings and counts unique reciprocal matches from
    ``mast3r.fast_nn.fast_reciprocal_NNs``, normalised like the authors' fork by
    ``(H//s)·(W//s)·2``. Needs ``pip install`` of naver/mast3r (CC BY-NC-SA), its weights and
    a GPU in practice. Not exercised here beyond its error paths (no weights, no GPU).
    """

    name = "mast3r"

    def __init__(self, model: str, size: int, subsample: int, device: str):
        try:
            import torch
            from mast3r.fast_nn import fast_reciprocal_NNs
            from mast3r.model import AsymmetricMASt3R
        except ImportError as exc:
            raise ConfigError("scores.matcher.name",
                              f"mast3r is not importable ({exc}); install naver/mast3r and its "
                              "weights, or use the default 'orb' matcher") from exc
        self.model_name, self.size, self.subsample, self.device = model, size, subsample, device
        self._torch = torch
        self._nn = fast_reciprocal_NNs
        self._net = AsymmetricMASt3R.from_pretrained(model).to(device).eval()
        self.extractions = 0

    @classmethod
    def from_params(cls, p: Params, context: Mapping[str, Any]) -> Mast3rMatcher:
        p.check_known({"name", "model", "size", "subsample", "device"})
        return cls(model=p.string("model"),
                   size=p.integer("size", minimum=64),
                   subsample=p.integer("subsample", minimum=1),
                   device=p.string("device"))

    def params(self) -> dict[str, Any]:
        from lightning_pipe.scores.utility import distribution_version

        return {"name": self.name, "model": self.model_name, "size": self.size,
                "subsample": self.subsample, "device": self.device,
                "package_version": distribution_version("mast3r")}

    def _tensor(self, capture: Capture):
        import cv2

        rgb = linear_to_rgb8(capture.recorded_linear(0))
        h, w = rgb.shape[:2]
        scale = self.size / max(h, w)
        nh, nw = max(16, round(h * scale) // 16 * 16), max(16, round(w * scale) // 16 * 16)
        rgb = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA)
        img = self._torch.from_numpy(rgb).permute(2, 0, 1).float().div(127.5).sub(1.0)
        return img[None].to(self.device)

    def encode(self, captures: Sequence[Capture]) -> list[Any]:
        out = []
        with self._torch.no_grad():
            for c in captures:
                img = self._tensor(c)
                shape = self._torch.tensor(img.shape[-2:], device=self.device)[None]
                feat, pos, _ = self._net._encode_image(img, shape)
                out.append((feat, pos, shape))
        self.extractions += len(captures)
        return out

    def score(self, first: Sequence[Any], second: Sequence[Any]) -> np.ndarray:
        scores = np.zeros((len(first), len(second)))
        with self._torch.no_grad():
            for i, (fa, pa, sa) in enumerate(first):
                for j, (fb, pb, sb) in enumerate(second):
                    dec1, dec2 = self._net._decoder(fa, pa, fb, pb)
                    res1 = self._net._downstream_head(1, [t.float() for t in dec1], sa)
                    res2 = self._net._downstream_head(2, [t.float() for t in dec2], sb)
                    xy1, _ = self._nn(res1["desc"][0], res2["desc"][0],
                                      subsample_or_initxy1=self.subsample, device=self.device,
                                      dist="dot", block_size=2**13)
                    h, w = (int(v) for v in sa[0])
                    unique = len(np.unique(np.asarray(xy1).reshape(-1, 2), axis=0))
                    grid = (h // self.subsample) * (w // self.subsample) * 2
                    scores[i, j] = min(1.0, unique / grid)
        return scores


@register_matcher("mast3r")
def _mast3r(p: Params, context: Mapping[str, Any]) -> Matcher:
    return Mast3rMatcher.from_params(p, context)
