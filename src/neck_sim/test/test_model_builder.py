"""The generated MJCF compiles without warnings; counts, symmetry and inertias are checked."""

import mujoco
from neck_sim import model_builder
import numpy as np
import pytest


@pytest.fixture(scope='module')
def compiled():
    """Compile the skeleton with HYOID's muscles (right side mirrored to the left)."""
    data = model_builder.NeckModelData()
    muscles = model_builder.hyoid_right_muscles()
    xml = model_builder.build_mjcf(data, muscles, include_meshes=True)
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model), xml, muscles


def test_counts_read_from_the_compiled_model(compiled):
    """9 bodies besides the world, 8 joints x 6 DOF = 48, one tendon per muscle path."""
    model, _, _, muscles = compiled
    assert model.nbody == 10
    assert model.nv == 48
    assert model.njnt == 48
    assert model.ntendon == len(muscles)


def test_builder_is_deterministic(compiled):
    """Two builds from the same tables give the same bytes."""
    _, _, xml, muscles = compiled
    data = model_builder.NeckModelData()
    again = model_builder.build_mjcf(data, muscles, include_meshes=True)
    assert again == xml


def test_inertias_are_physically_valid(compiled):
    """Positive masses; principal moments positive and satisfying the triangle inequality."""
    model, _, _, _ = compiled
    for body in range(1, model.nbody):
        inertia = model.body_inertia[body]
        assert model.body_mass[body] > 0
        assert np.all(inertia > 0)
        a, b, c = inertia
        assert a + b >= c and a + c >= b and b + c >= a


def test_left_right_symmetry_of_muscle_lengths(compiled):
    """Every _r tendon has a mirrored _l twin of equal neutral length (to 1e-9 m)."""
    model, data, _, _ = compiled
    mujoco.mj_forward(model, data)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, i)
             for i in range(model.ntendon)]
    lengths = dict(zip(names, data.ten_length))
    for name, length in lengths.items():
        if name.endswith('_r'):
            assert abs(length - lengths[name[:-2] + '_l']) < 1e-9, name


def test_step_without_warnings(compiled):
    """Stepping the unloaded skeleton raises no MuJoCo warning and stays finite."""
    model, data, _, _ = compiled
    mujoco.mj_resetData(model, data)
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]


def test_point_on_unknown_body_is_refused():
    """A muscle point on a body the model lacks gives an error naming the muscle."""
    data = model_builder.NeckModelData()
    with pytest.raises(model_builder.ModelDataError, match='bogus_r: point 1 on unknown'):
        model_builder.build_mjcf(data, [('bogus_r', [('T1', np.zeros(3)),
                                                     ('C9', np.ones(3))])],
                                 include_meshes=False)


def test_missing_table_is_refused(tmp_path):
    """A data folder without the body table gives a clear error."""
    with pytest.raises(model_builder.ModelDataError, match='model table not found'):
        model_builder.NeckModelData(data_dir=tmp_path)
