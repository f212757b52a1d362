"""Image-utility and matching-score caches: D_t(k) and M_t,t+1(k, l) of the oracle's energy.

Every relit candidate image is judged as the sensor would have recorded it (noise,
quantisation, clipping, demosaicing) through :mod:`lightning_pipe.scores.capture`; the
utility scorer (:mod:`.utility`) and the matcher (:mod:`.matching`) are pluggable by name;
:mod:`.cache` computes the per-sequence cache in chunks of frames and merges them.
"""
