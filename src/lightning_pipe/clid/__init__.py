"""CLID: co-located illumination decomposition (the paper's relighting network).

A U-Net splits a linear capture at light level k into ambient A and light map S_F, with one
learnable light colour C_F; any level is then ``I^k = A + k·S_F·C_F`` (clipped like the
sensor, ``lightning_pipe.relight.relight``). Modules: ``model`` (network, encoder for the
policy), ``checkpoint`` (safe save/load), ``data`` + ``losses`` + ``train`` (two-stage
training), ``infer`` (decomposition tables), ``evaluate`` + ``report`` (Table I, sequence
check, figure), ``synthetic`` (tiny A + k·S scenes for tests), ``cli``.
"""

from lightning_pipe.relight import relight

__all__ = ["relight"]
