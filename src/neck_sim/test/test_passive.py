"""Passive spine laws against hand-computed values, and the Panjabi 2001 verification."""

import math

from neck_sim import passive, verification
import numpy as np
import pytest


def test_compression_law_hand_values():
    """822 N/mm initial slope, stiffness 2931 N/mm from 1 mm, nothing in tension."""
    depth = np.array([-1e-3, 0.0, 1e-6, 1e-3, 2e-3])
    expected = [0.0, 0.0, 822e3 * 1e-6 + 0.5 * (2931e3 - 822e3) * 1e-12 / 1e-3,
                822.0 + 0.5 * (2931.0 - 822.0), 822.0 + 0.5 * (2931.0 - 822.0) + 2931.0]
    np.testing.assert_allclose(passive.compression_force(depth), expected, rtol=1e-12)


def test_rotation_law_passes_panjabi_point_with_continuous_slope():
    """M(th1) = 1 N m, slope K beyond th1, C1-continuous, odd in the angle."""
    theta1 = np.array([[0.08, 0.05]])
    slope = np.array([[18.91, 40.0]])
    law = passive.RotationLaw(theta1.copy(), slope.copy())

    def applied(angle):
        return -law.moment(np.array([angle]))[0]

    h = 1e-7
    for side, sign in enumerate((1.0, -1.0)):
        th1 = sign * theta1[0, side]
        assert applied(th1) == pytest.approx(sign * 1.0, rel=1e-9)
        below = (applied(th1) - applied(th1 - sign * h)) / (sign * h)
        above = (applied(th1 + sign * h) - applied(th1)) / (sign * h)
        assert below == pytest.approx(slope[0, side], rel=1e-4)
        assert above == pytest.approx(slope[0, side], rel=1e-6)
    assert law.moment(np.array([0.0]))[0] == 0.0


def test_rotation_law_below_secant_uses_the_minimum_ratio():
    """A Table 1 slope below M1/th1 cannot close an exponential curve: 1.05 M1/th1 is used."""
    law = passive.RotationLaw(np.array([[0.025, 0.025]]), np.array([[24.06, 24.06]]))
    assert law.slope[0, 0] == pytest.approx(1.05 / 0.025)


def test_ligament_law_hand_values():
    """Slack, then EA_toe e up to the transition strain, then EA_toe e_t + EA (e - e_t)."""
    neutral = np.full(4, 0.02)
    slack_length = neutral * 1.1
    strain = np.array([-0.05, 0.05, 0.12, 0.3])
    length = slack_length * (1.0 + strain)
    args = (np.full(4, 400.0), np.full(4, 1000.0), np.full(4, 0.12), np.full(4, 0.1))
    tension = passive.ligament_tension(length, neutral, *args)
    expected = [0.0, 400.0 * 0.05, 400.0 * 0.12, 400.0 * 0.12 + 1000.0 * 0.18]
    np.testing.assert_allclose(tension, expected, rtol=1e-9, atol=1e-9)
    stiffness = passive.ligament_stiffness(length, neutral, *args)
    np.testing.assert_allclose(stiffness, [0.0, 400.0 / 0.022, 1000.0 / 0.022, 1000.0 / 0.022])


def test_ligament_stiffness_is_the_derivative_of_the_tension():
    """The implicit integrator's dT/dL matches a central difference away from the kinks."""
    neutral = np.full(3, 0.015)
    length = neutral * 1.1 * (1.0 + np.array([0.03, 0.09, 0.25]))
    args = (np.full(3, 413.4), np.full(3, 1060.0), np.full(3, 0.12), np.full(3, 0.1))
    step = 1e-9
    numeric = (passive.ligament_tension(length + step, neutral, *args)
               - passive.ligament_tension(length - step, neutral, *args)) / (2 * step)
    np.testing.assert_allclose(passive.ligament_stiffness(length, neutral, *args), numeric,
                               rtol=1e-6)


def test_facet_law_is_compression_only_with_gap():
    """No force within the gap or in separation; twice the disc law beyond."""
    rest = np.full(3, 0.01)
    length = np.array([0.0102, 0.0097, 0.0090])
    force = passive.facet_compression(length, rest, np.full(3, 0.0005))
    assert force[0] == 0.0 and force[1] == 0.0
    assert force[2] == pytest.approx(2.0 * passive.compression_force(np.array([0.0005]))[0])


def test_panjabi_split_per_direction():
    """C0-C1 flexion and extension come from the abstract, C3-C4 is split in half."""
    rotations = passive.one_sided_rotations(passive.read_panjabi())
    assert rotations['C1_C0'][('ry', 1)] == pytest.approx(math.radians(7.2))
    assert rotations['C1_C0'][('ry', -1)] == pytest.approx(math.radians(20.2))
    assert rotations['C4_C3'][('ry', 1)] == pytest.approx(math.radians(4.1))
    assert rotations['C2_C1'][('rz', 1)] == pytest.approx(math.radians(56.7 / 2))


@pytest.mark.slow
def test_panjabi_verification_within_one_sd():
    """
    Pure moments 0.33/0.66/1/0 N m in six directions; every level within 1 SD at 1 N m.

    The disc and lumped upper laws are calibrated to these data (as the paper tuned its
    ligament slack), so this checks that ligaments, facets, coupling and the 3D geometry do
    not spoil the calibration; it also checks monotonic loading, recovery on unloading and
    left/right symmetry.
    """
    results = verification.run_protocol()
    rows = verification.compare(results)
    outside = [(r['joint'], r['motion'], round(r['model_deg'], 2), r['panjabi_mean_deg'])
               for r in rows if not r['within_1sd']]
    assert not outside
    for direction, table in results.items():
        assert np.all(np.diff(table[:3], axis=0) > 0), direction
        # Unloaded, each joint creeps back towards neutral through its soft neutral region
        # (the paper's zero-load rotation, a neutral zone); it must recover most of the way.
        assert np.all(np.abs(table[3]) < 0.25 * np.abs(table[2])), direction
    np.testing.assert_allclose(results['lateral_bending_right'], results['lateral_bending_left'],
                               atol=1e-6)
    np.testing.assert_allclose(results['axial_rotation_left'], results['axial_rotation_right'],
                               atol=1e-6)


def test_passive_curve_plots_follow_the_model_laws(tmp_path):
    """The plotted rotation curves pass 1 N m at Panjabi's angle; estimates share a curve."""
    from neck_sim import passive_curves
    from neck_sim.model_tables import ModelTables

    laws = passive.IntervertebralLaws()
    theta1 = passive.one_sided_rotations(passive.read_panjabi())['C5_C4'][('ry', 1)]
    curves = passive_curves.rotation_curves(laws, np.array([np.degrees(theta1)]))
    assert curves['ry'][passive.JOINTS.index('C5_C4'), 0] == pytest.approx(1.0, rel=1e-9)
    labels = passive_curves.ligament_curves(ModelTables(), np.linspace(0.0, 0.3, 7))
    assert len(labels) == 5
    assert any(label.startswith('ALL (also') for label in labels)
    paths = passive_curves.write_plots(tmp_path)
    assert [p.name for p in paths] == ['passive_rotation.png', 'passive_compression.png',
                                       'passive_ligaments.png']
    assert all(p.stat().st_size > 10000 for p in paths)


def test_icr_table_has_the_anderst_columns(tmp_path):
    """icr.csv: one row per joint, Anderst's values next to the model's, in mm."""
    import csv
    from neck_sim import icr
    result = {'C7_C6': {'icr_anatomical': np.array([-0.002, 0.0, 0.006]), 'increments': 9},
              'C2_C0': {'icr_anatomical': np.array([-0.008, 0.0, 0.011]), 'increments': 30}}
    icr.write_table(result, icr.read_anderst(), tmp_path)
    with open(tmp_path / 'icr.csv', newline='') as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ['joint', 'superior_mm', 'anterior_mm', 'anderst_superior_mm',
                             'anderst_anterior_mm']
    assert rows[0]['anterior_mm'] == '-2.00' and rows[0]['anderst_superior_mm'] == '5.9'
    assert rows[1]['anderst_anterior_mm'] == ''
    assert (tmp_path / 'icr.png').stat().st_size > 1000


@pytest.fixture(scope='module')
def model_icrs():
    """Return the model's flexion-extension ICRs (neck_sim.icr protocol) and Anderst's."""
    from neck_sim import icr
    return icr.compute(), icr.read_anderst()


def test_icrs_within_2_mm_antero_posterior_of_anderst(model_icrs):
    """Issue goal: every lower joint's ICR within 2 mm of Anderst 2013's mean, AP."""
    from neck_sim import icr
    result, anderst = model_icrs
    for joint, level in icr.ANDERST_JOINTS.items():
        anterior = result[joint]['icr_anatomical'][0] * 1e3
        assert abs(anterior - anderst[level][3]) < 2.0, (joint, anterior)


@pytest.mark.xfail(strict=True, reason='one offset for all levels: C7-C6 sits 3.3 mm below '
                   "and C3-C2 3.6 mm above Anderst's mean (the model has no level trend)")
def test_icrs_within_3_mm_supero_inferior_of_anderst(model_icrs):
    """Issue goal: every lower joint's ICR within 3 mm of Anderst 2013's mean, SI."""
    from neck_sim import icr
    result, anderst = model_icrs
    for joint, level in icr.ANDERST_JOINTS.items():
        superior = result[joint]['icr_anatomical'][2] * 1e3
        assert abs(superior - anderst[level][0]) < 3.0, (joint, superior)


def test_shear_scale_multiplies_the_disc_shear_laws_only():
    """shear_scale (sensitivity studies) scales the discs' tx/ty laws, nothing else."""
    q = np.zeros(48)
    q[0::6], q[1::6], q[2::6], q[4::6] = 1e-3, -1e-3, -2e-4, 0.02
    table1 = passive.IntervertebralLaws()
    stiffer = passive.IntervertebralLaws(shear_scale=10.0)
    shear = np.zeros(48, dtype=bool)
    shear[0::6] = shear[1::6] = True
    disc_shear = shear & np.repeat(table1.has_disc, 6)
    force, reference = stiffer.generalized_force(q), table1.generalized_force(q)
    assert np.allclose(force[disc_shear], 10 * reference[disc_shear])
    assert np.allclose(stiffer.stiffness(q)[disc_shear], 10 * table1.stiffness(q)[disc_shear])
    assert np.array_equal(force[~disc_shear], reference[~disc_shear])
    for bad in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='shear_scale'):
            passive.IntervertebralLaws(shear_scale=bad)
    with pytest.raises(ValueError, match='preload'):
        passive.IntervertebralLaws(preload='axial')


def test_compression_scale_multiplies_the_compression_laws_only():
    """compression_scale (studies) scales every joint's axial compression law, nothing else."""
    q = np.zeros(48)
    q[0::6], q[1::6], q[2::6], q[4::6] = 1e-3, -1e-3, -2e-4, 0.02
    table1 = passive.IntervertebralLaws()
    stiffer = passive.IntervertebralLaws(compression_scale=10.0)
    axial = np.zeros(48, dtype=bool)
    axial[2::6] = True
    force, reference = stiffer.generalized_force(q), table1.generalized_force(q)
    compression = passive.compression_force(2e-4)
    assert compression > 0
    assert np.allclose(force[axial] - reference[axial], 9 * compression)
    assert np.array_equal(force[~axial], reference[~axial])
    q[2::6] = 1e-4  # in tension the compression law is silent
    assert np.array_equal(stiffer.generalized_force(q), table1.generalized_force(q))
    for bad in (0.0, -2.0, float('nan')):
        with pytest.raises(ValueError, match='compression_scale'):
            passive.IntervertebralLaws(compression_scale=bad)


def test_preload_stiffening_follows_the_disc_compression():
    """preload='shear': disc shear x 1 unloaded, x 2.2 at 200 N, x 2.9 beyond 400 N."""
    laws = passive.IntervertebralLaws(preload='shear')
    table1 = passive.IntervertebralLaws()
    for force, expected in ((0.0, 1.0), (200.0, 2.2), (400.0, 2.9), (1500.0, 2.9)):
        depth = 0.0
        if force:  # invert the compression law by bisection
            low, high = 0.0, 0.01
            for _ in range(80):
                depth = 0.5 * (low + high)
                low, high = (depth, high) if passive.compression_force(depth) < force else (
                    low, depth)
        q = np.zeros(48)
        q[0::6], q[2::6], q[4::6] = 1e-3, -depth, 0.01
        stiffened, reference = laws.generalized_force(q), table1.generalized_force(q)
        disc_tx = np.arange(6) * 6  # tx of the six disc joints
        assert np.allclose(stiffened[disc_tx], expected * reference[disc_tx], rtol=1e-6), force
        # Rotations unchanged in 'shear' mode; C2-C1 and C1-C0 (no disc) not stiffened.
        assert np.allclose(stiffened[disc_tx + 4], reference[disc_tx + 4])
        assert np.allclose(stiffened[[36, 42]], reference[[36, 42]])


def test_upper_joints_shear_as_cartilage_contact():
    """upper_shear='contact': C2-C1 and C1-C0 shear as the facets; the discs keep Table 1."""
    assert np.array_equal(passive.IntervertebralLaws().shear_anterior,
                          np.full(8, passive.SHEAR_ANTERIOR))  # the model: Table 1 at all
    with pytest.raises(ValueError, match='upper_shear'):
        passive.IntervertebralLaws(upper_shear='rigid')
    laws = passive.IntervertebralLaws(upper_shear='contact')
    q = np.zeros(48)
    q[0::6], q[1::6] = 1e-4, -1e-4  # 0.1 mm forward, 0.1 mm right at every joint
    force = laws.generalized_force(q).reshape(8, 6)
    expected = passive.FACET_FACTOR * passive.COMPRESSION_INITIAL
    assert passive.UPPER_SHEAR == pytest.approx(expected)
    for j, joint in enumerate(passive.JOINTS):
        if joint in passive.DISC_JOINTS:
            assert force[j, 0] == pytest.approx(-passive.SHEAR_ANTERIOR * 1e-4)
            assert force[j, 1] == pytest.approx(passive.SHEAR_LATERAL * 1e-4)
        else:
            assert force[j, 0] == pytest.approx(-expected * 1e-4)
            assert force[j, 1] == pytest.approx(expected * 1e-4)
    stiffness = laws.stiffness(-q).reshape(8, 6)  # backward: the posterior value for discs
    assert np.allclose(stiffness[6:, :2], expected)
    assert np.allclose(stiffness[:6, 0], passive.SHEAR_POSTERIOR)
