"""The static model file: current, R against finite differences, N, and file errors."""

import mujoco
from neck_muscle_allocator import static_model
from neck_muscle_allocator.static_model import StaticModel, StaticModelError
from neck_sim.icr import JOINT_SETS
from neck_sim.simulation import NeckModel
import numpy as np
import pytest


@pytest.fixture(scope='module', params=sorted(static_model.STATIC_MODEL_FILES))
def stored(request):
    """Load each shipped static model (the paper's 21 DOF, and the 24-DOF atlas variant)."""
    return StaticModel.load(static_model.STATIC_MODEL_FILES[request.param])


@pytest.fixture(scope='module')
def neck():
    """Build the dynamic model it was derived from."""
    return NeckModel()


def test_shipped_file_matches_the_dynamic_model(stored, neck):
    """The file's hash is the current model's: regenerate it when the model changes."""
    assert stored.model_hash == static_model.model_hash(neck)
    dof = {'paper': 21, 'atlas': 24}[stored.joint_set]
    assert stored.moment_arms.shape == (258, dof)
    assert len(stored.dof_names) == dof


def _path_lengths(paths, rotated_sites):
    return np.array([np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
                     for points in rotated_sites])


def test_moment_arms_match_finite_differences_of_length(stored, neck):
    """
    R[k, j] = -dL_k / d(theta_j): rotate the bodies above joint j about its ICR.

    An independent computation (path lengths only, no forces or cross products); agreement
    to 1e-7 m.
    """
    data = mujoco.MjData(neck.model)
    mujoco.mj_forward(neck.model, data)
    paths = static_model.muscle_paths(neck, data)
    above = static_model.above_sets(neck, JOINT_SETS[stored.joint_set])
    delta = 1e-6
    for j, joint in enumerate(stored.joint_names):
        for axis in range(3):
            lengths = []
            for sign in (1.0, -1.0):
                quat = np.zeros(4)
                mujoco.mju_axisAngle2Quat(quat, np.eye(3)[axis], sign * delta)
                rotation = np.zeros(9)
                mujoco.mju_quat2Mat(rotation, quat)
                rotation = rotation.reshape(3, 3)
                moved = []
                for points, bodies in paths:
                    mask = np.isin(bodies, list(above[joint]))
                    new = points.copy()
                    new[mask] = (points[mask] - stored.icr[j]) @ rotation.T + stored.icr[j]
                    moved.append(new)
                lengths.append(_path_lengths(paths, moved))
            numeric = -(lengths[0] - lengths[1]) / (2 * delta)
            np.testing.assert_allclose(stored.moment_arms[:, 3 * j + axis], numeric, atol=1e-7,
                                       err_msg=f'{joint} axis {axis}')


def test_load_map_is_moment_transport(stored):
    """N [0; M] = M at every joint; N [F; 0] = (p_cog - c_j) x F."""
    moment = np.array([0.3, -1.2, 2.0])
    joints = len(stored.joint_names)
    np.testing.assert_allclose(stored.load_map @ np.r_[0, 0, 0, moment], np.tile(moment, joints))
    force = np.array([10.0, -5.0, 3.0])
    expected = np.concatenate([np.cross(stored.head_cog - c, force) for c in stored.icr])
    np.testing.assert_allclose(stored.load_map @ np.r_[force, 0, 0, 0], expected)


def test_gravity_flexes_every_joint(stored):
    """M_pas: the head and neck weigh anterior of every ICR (positive flexion moments)."""
    flexion = stored.passive_moment[1::3]
    assert np.all(flexion > 0)
    np.testing.assert_allclose(stored.passive_moment[0::3], 0.0, atol=1e-9)


def test_round_trip_and_bad_files(stored, tmp_path):
    """Saved and loaded again it is equal; missing or corrupt files give clear errors."""
    path = tmp_path / 'model.npz'
    stored.save(path)
    again = StaticModel.load(path)
    np.testing.assert_array_equal(again.moment_arms, stored.moment_arms)
    assert again.muscle_names == stored.muscle_names
    with pytest.raises(StaticModelError, match='not found'):
        StaticModel.load(tmp_path / 'missing.npz')
    (tmp_path / 'corrupt.npz').write_bytes(b'not a zip file')
    with pytest.raises(StaticModelError, match='corrupt'):
        StaticModel.load(tmp_path / 'corrupt.npz')


def test_corrupt_files_are_refused_with_the_path(tmp_path):
    """Truncated, empty, bit-flipped or header-less files: StaticModelError naming the path."""
    import json

    import numpy as np
    from neck_muscle_allocator.static_model import (STATIC_MODEL_FILE, StaticModel,
                                                    StaticModelError)
    import pytest
    original = STATIC_MODEL_FILE.read_bytes()
    flipped = bytearray(original)
    flipped[len(flipped) // 2] ^= 0xFF
    with np.load(STATIC_MODEL_FILE) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays['header']))
    del header['muscle_names']
    arrays['header'] = np.array(json.dumps(header))
    for name, content in (('truncated', original[:len(original) // 3]), ('empty', b''),
                          ('flipped', bytes(flipped))):
        path = tmp_path / f'{name}.npz'
        path.write_bytes(content)
        with pytest.raises(StaticModelError, match=str(path)):
            StaticModel.load(path)
    keyless = tmp_path / 'keyless.npz'
    np.savez(keyless, **arrays)
    with pytest.raises(StaticModelError, match='lacks muscle_names'):
        StaticModel.load(keyless)


@pytest.mark.parametrize('edit', ['reordered_names', 'scaled_arms', 'other_hash'])
def test_edited_files_are_refused(stored, neck, tmp_path, edit):
    """Names reordered or numbers changed after writing: refused by the content hash."""
    import json
    path = tmp_path / 'model.npz'
    stored.save(path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays['header']))
    if edit == 'reordered_names':
        header['muscle_names'] = header['muscle_names'][::-1]
    elif edit == 'scaled_arms':
        arrays['moment_arms'] = arrays['moment_arms'] * 1.01
    else:
        header['model_hash'] = '0' * 64
    arrays['header'] = np.array(json.dumps(header))
    np.savez(path, **arrays)
    with pytest.raises(StaticModelError, match='changed after it was written'):
        StaticModel.load(path)


def test_a_model_of_another_dynamic_model_is_refused(stored, neck, tmp_path):
    """check_against: a consistent file built from a different model (hash or names)."""
    import dataclasses
    stored.check_against(neck)
    other = dataclasses.replace(stored, model_hash='f' * 64)
    with pytest.raises(StaticModelError, match='another dynamic model'):
        other.check_against(neck)
    swapped = dataclasses.replace(stored, muscle_names=stored.muscle_names[::-1])
    with pytest.raises(StaticModelError, match='muscle names differ'):
        swapped.check_against(neck)
