"""Tests of the moment-arm comparison against Ackland et al. 2011 (pure functions)."""

import pathlib

from neck_muscle_allocator.report import ackland_comparison, moment_arm_summary
import numpy as np
import pytest

VALIDATION = (pathlib.Path(__file__).resolve().parents[2] / 'neck_sim' / 'neck_sim' / 'data'
              / 'validation')


def _row(muscle, plane, model, ackland, sd):
    return {'muscle': muscle, 'segment': 'all', 'plane': plane, 'joint': 'C4-C3',
            'model_mm': model, 'ackland_mm': ackland, 'sd_mm': sd,
            'within_1sd': abs(model - ackland) <= sd,
            'within_2sd': abs(model - ackland) <= 2 * sd}


def test_summary_counts_errors_and_sagittal_residual():
    rows = [_row('a', 'flexion_extension', -30.0, -20.0, 4.0),   # 10 mm behind: > 2 SD
            _row('a', 'flexion_extension', -24.0, -20.0, 4.0),   # within 1 SD
            _row('a', 'lateral_bending', -10.0, -4.0, 4.0),      # within 2 SD
            _row('b', 'lateral_bending', 5.0, 5.0, 1.0)]
    summary = moment_arm_summary(rows)
    assert [g['muscle'] for g in summary] == ['a', 'b']
    a, b = summary
    assert (a['values'], a['within_1sd'], a['within_2sd']) == (3, 1, 2)
    assert a['median_abs_error_mm'] == pytest.approx(6.0)
    assert a['fe_residual_mm'] == pytest.approx(7.0)  # median of +10 and +4
    assert b['fe_residual_mm'] is None and b['median_abs_error_mm'] == 0.0


def test_comparison_skips_unspanned_and_missing_segments():
    index = {'splenius_capitis_c7_l': 0, 'sternocleidomastoid_sternal_l': 1,
             'sternocleidomastoid_cleidomastoid_l': 2, 'sternocleidomastoid_cleidooccipital_l': 3}
    pcsa = np.array([1.0, 2.0, 1.0, 1.0])

    def arm(indices, joint, axis):
        if joint == 'C2-C1':
            return None  # a joint this model lacks
        if indices == [0] and joint == 'C7-C6':
            return np.zeros(1)  # does not span it: not compared
        return np.full(len(indices), -0.020 if axis == 'ry' else 0.010)
    rows = ackland_comparison(VALIDATION, index, pcsa, arm)
    muscles = {r['muscle'] for r in rows}
    assert muscles == {'splenius_capitis', 'sternocleidomastoid'}
    assert not any(r['muscle'] == 'splenius_capitis' and r['joint'] == 'C7-C6' for r in rows)
    assert all(r['joint'] != 'C2-C1' for r in rows)
    for r in rows:
        expected = -20.0 if r['plane'] == 'flexion_extension' else 10.0
        assert r['model_mm'] == pytest.approx(expected)
        assert r['within_1sd'] == (abs(expected - r['ackland_mm']) <= r['sd_mm'])
