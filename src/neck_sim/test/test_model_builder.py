"""The generated model: counts, determinism, symmetry, inertias, tables and bad rows."""

import pathlib
import shutil

import mujoco
from neck_sim import model_builder, segmentation
from neck_sim.model_builder import ModelDataError
from neck_sim.model_tables import ModelTables
from neck_sim.simulation import ModelOptions, NeckModel
import numpy as np
import pytest

# Mirror image of each DOF in the mid-sagittal plane: tx, ty, tz, rx, ry, rz.
MIRROR_SIGN = np.tile([1.0, -1.0, 1.0, -1.0, 1.0, -1.0], 8)


@pytest.fixture(scope='module')
def neck():
    """Build the default model, with meshes, at its neutral posture."""
    neck = NeckModel(ModelOptions(include_meshes=True))
    data = mujoco.MjData(neck.model)
    mujoco.mj_forward(neck.model, data)
    return neck, data


def test_counts_read_from_the_compiled_model(neck):
    """9 bodies besides the world, nv = 48, 258 muscle tendons (129 per side)."""
    neck, _ = neck
    model = neck.model
    assert model.nbody == 10
    assert model.nv == 48
    assert model.njnt == 48
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, i)
             for i in range(model.ntendon)]
    muscle_tendons = [n for n, t in zip(names, model.tendon_group)
                      if n in set(neck.muscle_names)]
    assert len(muscle_tendons) == 258
    assert sum(n.endswith('_r') for n in muscle_tendons) == 129
    assert sum(n.endswith('_l') for n in muscle_tendons) == 129
    assert len({m.muscle for m in neck.tables.muscles}) == 34


def test_builder_is_deterministic(neck):
    """Two builds from the same tables give the same bytes."""
    neck, _ = neck
    again = NeckModel(ModelOptions(include_meshes=True))
    assert again.xml == neck.xml


def test_generated_tables_are_current():
    """The shipped anatomy tables equal what neck_sim.segmentation writes now."""
    assert segmentation.main(['--check']) == 0


def test_inertias_are_physically_valid(neck):
    """Positive masses; principal moments positive and satisfying the triangle inequality."""
    model = neck[0].model
    for body in range(1, model.nbody):
        inertia = model.body_inertia[body]
        assert model.body_mass[body] > 0
        assert np.all(inertia > 0)
        a, b, c = inertia
        assert a + b >= c and a + c >= b and b + c >= a


def test_left_right_symmetry_of_lengths_and_moment_arms(neck):
    """Every _r muscle has a mirrored _l twin: equal length, mirrored moment arms (1e-9)."""
    neck, data = neck
    jacobian = neck.tendon_jacobian(data.ten_J)
    index = {name: i for i, name in enumerate(neck.muscle_names)}
    checked = 0
    for name, i in index.items():
        if not name.endswith('_r'):
            continue
        j = index[name[:-2] + '_l']
        assert abs(data.ten_length[i] - data.ten_length[j]) < 1e-9, name
        np.testing.assert_allclose(jacobian[j], MIRROR_SIGN * jacobian[i], atol=1e-9,
                                   err_msg=name)
        checked += 1
    assert checked == 129


def test_every_muscle_crosses_a_cervical_joint(neck):
    """Each segment has a nonzero moment arm about at least one joint axis."""
    neck, data = neck
    arms = neck.tendon_jacobian(data.ten_J)[neck.muscle_slice]
    assert np.all(np.abs(arms).max(axis=1) > 1e-4)


def test_strength_rules_and_sources_named():
    """Every row names its source; the default rule keeps HYOID; +60 % only when asked."""
    tables = ModelTables()
    for segment in tables.muscles:
        assert segment.source
        assert '+60 %' not in segment.source
    sternal = next(m for m in tables.muscles if m.name == 'sternocleidomastoid_sternal_r')
    assert sternal.pcsa == pytest.approx(186.165 / 70.0e4, rel=1e-5)
    anatomy = segmentation.Anatomy()
    plus60 = {(m, s): p for m, s, _, p, _ in segmentation.segment_pcsa(anatomy, 'hyoid_plus60')}
    hyoid = {(m, s): p for m, s, _, p, _ in segmentation.segment_pcsa(anatomy, 'hyoid')}
    for (muscle, segment), pcsa in hyoid.items():
        factor = 1.6 if muscle in segmentation.ENLARGED_MUSCLES else 1.0
        assert plus60[(muscle, segment)] == pytest.approx(factor * pcsa, rel=1e-12)
    with pytest.raises(ValueError, match='unknown strength rule'):
        segmentation.segment_pcsa(anatomy, 'borst')


def test_vivaplus_areas_where_hyoid_lacks_the_muscle():
    """HYOID-lacking muscles take VIVA+ element areas (hand-checked against its table)."""
    by_name = {m.name: m for m in ModelTables().muscles}
    # rhomboid minor: VIVA+ C6-Scap 47.8 + C7-Scap 47.8 mm^2
    assert by_name['rhomboid_minor_c7_r'].pcsa == pytest.approx(95.6e-6)
    # multifidus inserting on C2: VIVA+ C2-C5 + C2-C6 = 72.2 mm^2, shared by 2 fascicles
    assert by_name['multifidus_cervicis_c4_c2_r'].pcsa == pytest.approx(36.1e-6)
    assert by_name['rectus_capitis_anterior_all_r'].pcsa == pytest.approx(8.0e-6)
    assert 'VIVA+' in by_name['interspinalis_cervicis_c4_c3_r'].source
    assert by_name['interspinalis_cervicis_t1_c7_r'].source.startswith('estimate:')
    assert by_name['thyrohyoid_all_r'].source.startswith('estimate:')


def test_vivaplus_unknown_element_is_refused():
    """A label that VIVA+ lacks is a ModelDataError naming the muscle."""
    table = segmentation.read_vivaplus()
    with pytest.raises(ModelDataError, match='multifidus'):
        segmentation.vivaplus_area(table, 'multifidus cervicis', 'C9-C10')


def _copy_data(tmp_path):
    target = tmp_path / 'data'
    shutil.copytree(model_builder.DATA_DIR, target)
    return target


def _edit(path, old, new):
    text = pathlib.Path(path).read_text()
    assert old in text
    pathlib.Path(path).write_text(text.replace(old, new, 1))


def test_missing_field_names_the_row(tmp_path):
    """An empty PCSA cell is refused with the file, row number and segment."""
    data = _copy_data(tmp_path)
    table = data / 'muscle_segments.csv'
    line = table.read_text().splitlines()[5]
    fields = line.split(',')
    fields[7] = ''
    _edit(table, line, ','.join(fields))
    with pytest.raises(model_builder.ModelDataError, match=r'row 3 \(.*\): missing'):
        ModelTables(data)


def test_point_on_unknown_body_names_the_row(tmp_path):
    """A path point on a body the model lacks is refused, naming the row."""
    data = _copy_data(tmp_path)
    _edit(data / 'muscle_segments.csv', ',0,T1,', ',0,C9,')
    with pytest.raises(model_builder.ModelDataError, match="unknown body 'C9'"):
        ModelTables(data)


def test_negative_pcsa_names_the_row(tmp_path):
    """A negative PCSA is refused, naming the row."""
    data = _copy_data(tmp_path)
    table = data / 'muscle_segments.csv'
    line = table.read_text().splitlines()[3]
    fields = line.split(',')
    fields[7] = '-' + fields[7]
    _edit(table, line, ','.join(fields))
    with pytest.raises(model_builder.ModelDataError, match='row 1 .*pcsa_m2 .* out of range'):
        ModelTables(data)


def test_bad_ligament_rigidity_names_the_row(tmp_path):
    """A zero axial rigidity in ligaments.csv is refused, naming the row and the column."""
    data = _copy_data(tmp_path)
    _edit(data / 'ligaments.csv', ',413.4,1060,', ',0,1060,')
    with pytest.raises(model_builder.ModelDataError, match='row 1 .*toe_rigidity_N'):
        ModelTables(data)


def test_ligament_table_without_the_law_columns_is_refused(tmp_path):
    """A table in an older layout (no transition strain) is refused, naming the column."""
    data = _copy_data(tmp_path)
    _edit(data / 'ligaments.csv', 'transition_strain', 'toe_strain')
    with pytest.raises(model_builder.ModelDataError, match='transition_strain'):
        ModelTables(data)


def test_missing_model_files_are_refused(tmp_path):
    """A data folder without the tables, or without a mesh, gives a clear error."""
    with pytest.raises(model_builder.ModelDataError, match='model table not found'):
        model_builder.NeckModelData(data_dir=tmp_path)
    data = _copy_data(tmp_path)
    (data / 'meshes' / 'cerv4.stl').unlink()
    with pytest.raises(model_builder.ModelDataError, match='mesh file not found'):
        NeckModel(ModelOptions(data_dir=str(data)))


def test_hinges_sit_at_the_joint_centres_of_the_table(neck):
    """Every joint's three hinges share the point of joint_centres.csv (upper body frame)."""
    neck, _ = neck
    model = neck.model
    for body, centre in neck.data.joint_centres.items():
        for suffix in ('rx', 'ry', 'rz'):
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                      f'{model_builder.JOINT_NAMES[body]}_{suffix}')
            np.testing.assert_allclose(model.jnt_pos[joint], centre, atol=1e-9)


def test_disc_joint_centres_follow_the_stated_rule():
    """Disc joints: lower body centre + Anderst's mean ICR offset; C1-C0: Chancey's."""
    anatomy = segmentation.Anatomy()
    anterior, superior = segmentation.anderst_mean_offset()
    assert anterior == pytest.approx(-2.1e-3) and superior == pytest.approx(2.38e-3)
    rows = {row['joint']: row for row in segmentation.joint_centre_rows(anatomy)}
    assert len(rows) == 8
    for joint in ('T1_C7', 'C7_C6', 'C6_C5', 'C5_C4', 'C4_C3', 'C3_C2'):
        lower, upper = joint.split('_')
        world = anatomy.origin[upper] + [float(rows[joint][a]) for a in 'xyz']
        offset = world - anatomy.mark(lower, 'body')[1]
        np.testing.assert_allclose(offset, [anterior, 0.0, superior], atol=1e-6)
    # Chancey 2007 (from the external auditory meatus): OC-C1 centre 22.5 mm posterior and
    # 22.6 mm inferior, C1-C2 7.4 / 46.7, condylar centroid 18.4 / 31.0.
    offsets = segmentation.chancey_offsets()
    np.testing.assert_allclose(offsets['C1_skull'], [-4.1e-3, 8.4e-3], atol=1e-9)
    np.testing.assert_allclose(offsets['C2_C1'], [11.0e-3, -15.7e-3], atol=1e-9)
    seat = anatomy.mark('C1', 'sup_facet')[1]
    assert seat[1] < -0.012  # the right facet, lateral of the dens
    world = anatomy.origin['skull'] + [float(rows['C1_skull'][a]) for a in 'xyz']
    forward, up = offsets['C1_skull']
    np.testing.assert_allclose(world - seat * [1, 0, 1], [forward, 0.0, up], atol=1e-6)
    assert [float(rows['C2_C1'][a]) for a in 'xyz'] == [0.0, 0.0, 0.0]  # HYOID's


def test_thoracic_inlet_origins_sit_at_bakers_mean_distance():
    """
    The inlet (T1 endplate to sternum) is 50.3 mm in HYOID; the manubrial origins move to 66.1.

    The sternocleidomastoid's, sternohyoid's and sternothyroid's T1 points are HYOID's plus
    one shift along the inlet line; other T1 points (trapezius, scalenes) are HYOID's.
    """
    anatomy = segmentation.Anatomy()
    endplate, sternum = anatomy.inlet
    assert np.linalg.norm(sternum - endplate) == pytest.approx(0.0503, abs=5e-4)
    moved = sternum + anatomy.inlet_shift
    assert np.linalg.norm(moved - endplate) == pytest.approx(segmentation.INLET_DISTANCE)
    assert anatomy.inlet_shift[0] > 0.01 and anatomy.inlet_shift[2] < 0  # forward, down
    raw = {}
    for row in model_builder.read_table(segmentation.DATA_DIR / 'hyoid_muscle_points.csv',
                                        ['muscle', 'point', 'body', 'x', 'y', 'z']):
        raw.setdefault(row['muscle'], []).append(
            (row['body'], anatomy.origin[row['body']] + [float(row[a]) for a in 'xyz']))
    for muscle in ('stern_mast', 'cleid_mast', 'Sterno_hyoid', 'SternoThyroid'):
        for (body, point), (_, original) in zip(anatomy.hyoid_points[muscle], raw[muscle]):
            expected = original + (anatomy.inlet_shift if body == 'T1' else 0.0)
            np.testing.assert_allclose(point, expected, atol=1e-12)
    for (_, point), (_, original) in zip(anatomy.hyoid_points['trap_cl'], raw['trap_cl']):
        np.testing.assert_allclose(point, original, atol=1e-12)


def test_generator_refuses_a_missing_mesh_and_writes_nothing(tmp_path, capsys):
    """A data folder without the rib-cage mesh: exit 2, the file named, no table rewritten."""
    data = tmp_path / 'data'
    shutil.copytree(segmentation.DATA_DIR, data)
    (data / 'meshes' / 'ribcage.stl').unlink()
    before = {p.name: p.read_bytes() for p in data.iterdir() if p.is_file()}
    assert segmentation.main(['--data-dir', str(data)]) == 2
    assert 'ribcage.stl' in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in data.iterdir() if p.is_file()} == before


@pytest.mark.parametrize('edit, message', [
    ((',C5,C4,', ',C5,C9,'), r'row 4 \(C5_C4\): not a joint of the chain'),
    ((',C5,C4,0.004505,', ',C5,C4,nan_x,'), r'row 4 \(C5_C4\): x, y, z must be numbers'),
    ((',C5,C4,0.004505,', ',C5,C4,0.5,'), r'row 4 \(C5_C4\): centre .* more than 5 cm'),
])
def test_bad_joint_centre_rows_are_named(tmp_path, edit, message):
    """joint_centres.csv: a wrong body, a non-number, an absurd centre name the row."""
    data = _copy_data(tmp_path)
    _edit(data / 'joint_centres.csv', *edit)
    with pytest.raises(model_builder.ModelDataError, match=message):
        model_builder.NeckModelData(data)


def test_missing_joint_centre_is_refused(tmp_path):
    """A table without one joint's row is refused, naming the joint."""
    data = _copy_data(tmp_path)
    table = data / 'joint_centres.csv'
    table.write_text(''.join(line for line in table.read_text().splitlines(keepends=True)
                             if not line.startswith('C4_C3,')))
    with pytest.raises(model_builder.ModelDataError, match=r"no centre for \['C4_C3'\]"):
        model_builder.NeckModelData(data)
