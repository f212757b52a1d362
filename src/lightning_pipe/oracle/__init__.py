"""The Oracle: the optimal intensity schedule of a sequence by exact min-sum DP.

Pure cores: :mod:`.dp` (solver), :mod:`.energy` (terms, weights; the power model is
:mod:`lightning_pipe.power`), :mod:`.solve` (the calibrated energy of a sequence),
:mod:`.risk` and :mod:`.trust` (what the training sequences' SLAM runs say about it);
:mod:`.baselines` (constant and brightness-feedback schedules); :mod:`.figure` draws a
schedule with representative frames; :mod:`.cli` and :mod:`.baselines_cli` the commands.

This file imports nothing: a command's code version is the import closure of its module,
package files included (``import_graph``), so an import here would make every change to the
solver's energy rerun the fixed baselines' schedules, whose bytes it cannot change.
"""
