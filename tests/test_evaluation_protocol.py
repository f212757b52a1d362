"""The headline metrics follow the authors' protocol exactly: ``evo_ape tum GT EST -va -as``
once over the whole estimate, C from the path length of evo's aligned estimate over the
whole ground truth's."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.evaluation.aggregate import eval_params, score_files


def _write_tum(path, t, xyz):
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    rows = np.column_stack([t, xyz, q])
    np.savetxt(path, rows, fmt="%.9f")


def _fragmented(tmp_path):
    rng = np.random.default_rng(4)
    t = 1.0 + 0.1 * np.arange(120)
    gt = np.column_stack([np.cos(t) * 3, np.sin(0.7 * t) * 2, 0.1 * t])
    # Two maps: frames 10..49 in one frame and scale, 70..119 in another; a gap between.
    est_t = np.concatenate([t[10:50], t[70:]])
    a = 0.4 * gt[10:50] + np.array([1.0, 0.0, 0.0])
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    b = 1.7 * gt[70:] @ rot.T + np.array([0.0, 5.0, 1.0])
    est = np.concatenate([a, b]) + rng.normal(0, 0.01, (len(est_t), 3))
    _write_tum(tmp_path / "gt.tum", t, gt)
    _write_tum(tmp_path / "est.tum", est_t, est)
    states = ["NOT_INITIALIZED"] * 10 + ["OK"] * 40 + ["LOST"] * 20 + ["OK"] * 50
    lines = ["frame_index,timestamp_s,state"] + [f"{i},{t[i]:.9f},{s}"
                                                 for i, s in enumerate(states)]
    (tmp_path / "states.csv").write_text("\n".join(lines) + "\n")
    return tmp_path


def test_headline_equals_evo_ape_va_as(tmp_path):
    from evo.core import metrics, sync
    from evo.tools import file_interface

    root = _fragmented(tmp_path)
    ours = score_files(root / "gt.tum", root / "est.tum", "mono", root / "states.csv",
                       eval_params({}))
    ref = file_interface.read_tum_trajectory_file(str(root / "gt.tum"))
    est = file_interface.read_tum_trajectory_file(str(root / "est.tum"))
    ref_whole_length = ref.path_length
    ref_sync, est_sync = sync.associate_trajectories(ref, est, max_diff=0.01)
    est_sync.align(ref_sync, correct_scale=True)  # what -as does, on the whole estimate
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref_sync, est_sync))
    c_evo = 1.0 - abs(est_sync.path_length - ref_whole_length) / ref_whole_length
    assert ours["ATE"] == pytest.approx(ape.get_statistic(metrics.StatisticsType.rmse), rel=1e-6)
    assert ours["C"] == pytest.approx(max(0.0, c_evo), rel=1e-6)
    assert ours["WRMSE"] == pytest.approx(ours["ATE"] / ours["C"] ** 2, rel=1e-9)
    # Beside the headline: the per-map view flatters the fragmented run, and the tracked
    # fraction tells lost tracking from lost scale.
    assert ours["ATE_per_map"] < 0.2 * ours["ATE"]
    assert ours["per_map"]["groups"] == 2
    assert ours["tracked_fraction"] == pytest.approx(90 / 120)


def test_stereo_headline_equals_evo_ape_va_a(tmp_path):
    """Stereo (metric scale): the same protocol with an SE(3) alignment, ``evo_ape -va -a``;
    a scale error then counts in the ATE instead of being aligned away."""
    from evo.core import metrics, sync
    from evo.tools import file_interface

    root = _fragmented(tmp_path)
    ours = score_files(root / "gt.tum", root / "est.tum", "stereo", root / "states.csv",
                       eval_params({}))
    ref = file_interface.read_tum_trajectory_file(str(root / "gt.tum"))
    est = file_interface.read_tum_trajectory_file(str(root / "est.tum"))
    ref_sync, est_sync = sync.associate_trajectories(ref, est, max_diff=0.01)
    est_sync.align(ref_sync, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref_sync, est_sync))
    c_evo = 1.0 - abs(est_sync.path_length - ref.path_length) / ref.path_length
    assert ours["ATE"] == pytest.approx(ape.get_statistic(metrics.StatisticsType.rmse), rel=1e-6)
    assert ours["C"] == pytest.approx(min(1.0, max(0.0, c_evo)), rel=1e-6)
