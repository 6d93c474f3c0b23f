"""
The linear static model (de Bruijn et al. 2016, section 5): R, M_pas and N at the ICRs.

Seven 3D rotational joints at the ICRs of the dynamic model (T1-C7 ... C3-C2 and one C2-C0
joint), 21 DOF. With every joint locked in the neutral posture:

  * R (258 x 21): the moment [N m] of each muscle segment pulling with 1 N, about each ICR,
    on the part of the spine above the joint (axes x: right lateral bending, y: flexion,
    z: left axial rotation), from the neutral path points of the dynamic model;
  * M_pas (21): the same moments with no muscle force: gravity on the bodies above each
    joint plus the passive muscle force F_PE (zero in neutral, where l_0 < l_opt) and the
    passive spine (zero in the neutral posture of its laws);
  * N (21 x 6): joint moments of a head load [F_head; M_head] at the head COG,
    N_j = [skew(p_cog - c_j), I], so that M_des = N [F_head; M_head]   (Eq. 8).

Load sharing then requires M_des = R^T F_CE + M_pas (Eq. 9). The file written here carries
the dynamic model's hash; the allocator loads it. Regenerate with
`python -m neck_muscle_allocator.static_model`. Loading needs numpy only; building imports
mujoco and neck_sim.
"""

import dataclasses
import hashlib
import json
import pathlib
import re
import sys
import zipfile

import numpy as np

DATA_DIR = pathlib.Path(__file__).resolve().parent / 'data'
STATIC_MODEL_FILE = DATA_DIR / 'static_model.npz'
# 'paper': the seven joints of de Bruijn et al. 2016 (21 DOF, the default everywhere);
# 'atlas': C2-C1 and C1-C0 separately (24 DOF), an extension of this project.
STATIC_MODEL_FILES = {'paper': STATIC_MODEL_FILE, 'atlas': DATA_DIR / 'static_model_atlas.npz'}
# 2: the header carries content_hash, a SHA-256 of the header and every array, so that a file
# edited or damaged after it was written (reordered names, changed numbers) is refused.
FORMAT_VERSION = 2
ARRAY_NAMES = ('icr', 'pcsa', 'mass', 'max_force', 'moment_arms', 'passive_moment',
               'load_map', 'head_cog')
AXES = ('rx', 'ry', 'rz')
GRAVITY = (0.0, 0.0, -9.81)  # [m/s^2] as in the MJCF
SCAPULAR_GROUPS = ('trapezius', 'levator_scapulae', 'rhomboid_minor')


class StaticModelError(RuntimeError):
    """The static model file is missing, corrupt, or does not match the dynamic model."""


@dataclasses.dataclass
class StaticModel:
    """Everything the allocator needs, as plain arrays (SI units, T1 frame)."""

    joint_names: list  # 7
    icr: np.ndarray  # (7, 3) [m] in the T1 frame, neutral posture
    muscle_names: list  # 258
    muscle_groups: list  # 258 (muscle each segment belongs to)
    pcsa: np.ndarray  # (258,) [m^2]
    mass: np.ndarray  # (258,) [kg]
    max_force: np.ndarray  # (258,) [N] sigma_max PCSA f_L(l_0 / l_opt): F_CE at x = 1
    moment_arms: np.ndarray  # R (258, 21) [m] = [N m per N]
    passive_moment: np.ndarray  # M_pas (21,) [N m]
    load_map: np.ndarray  # N (21, 6) [m | 1]
    head_cog: np.ndarray  # (3,) [m]
    sigma_max: float  # [Pa]
    model_hash: str
    joint_set: str = 'paper'  # key of neck_sim.icr.JOINT_SETS

    @property
    def dof_names(self):
        """Names of the 21 rows: '{joint}_{rx|ry|rz}'."""
        return [f'{joint}_{axis}' for joint in self.joint_names for axis in AXES]

    def save(self, path=STATIC_MODEL_FILE):
        """Write the model as .npz with a JSON header (names, hash, format version)."""
        header = {'format_version': FORMAT_VERSION, 'model_hash': self.model_hash,
                  'joint_names': list(self.joint_names),
                  'muscle_names': list(self.muscle_names),
                  'muscle_groups': list(self.muscle_groups), 'sigma_max': self.sigma_max,
                  'joint_set': self.joint_set}
        arrays = {name: np.asarray(getattr(self, name), dtype=float) for name in ARRAY_NAMES}
        header['content_hash'] = content_hash(header, arrays)
        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        with open(path, 'wb') as handle:
            np.savez(handle, header=np.array(json.dumps(header, sort_keys=True)), **arrays)

    @classmethod
    def load(cls, path=STATIC_MODEL_FILE):
        """Read a saved model; raise StaticModelError if it is missing or inconsistent."""
        path = pathlib.Path(path)
        if not path.is_file():
            raise StaticModelError(f'static model file not found: {path} (regenerate with '
                                   'python -m neck_muscle_allocator.static_model)')
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data['header']))
                arrays = {k: data[k].astype(float) for k in ARRAY_NAMES}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            # A truncated, bit-flipped or foreign file; json.JSONDecodeError is a ValueError.
            raise StaticModelError(f'static model file {path} is corrupt: '
                                   f'{type(error).__name__}: {error}') from None
        if not isinstance(header, dict):
            raise StaticModelError(f'static model file {path} is corrupt: header is not a '
                                   'mapping')
        missing = [k for k in ('format_version', 'joint_names', 'muscle_names',
                               'muscle_groups', 'sigma_max', 'model_hash') if k not in header]
        if missing:
            raise StaticModelError(f'static model file {path} is corrupt: header lacks '
                                   f'{", ".join(missing)}')
        if header.get('format_version') != FORMAT_VERSION:
            raise StaticModelError(f'{path}: format version {header.get("format_version")}, '
                                   f'expected {FORMAT_VERSION} (regenerate with python -m '
                                   'neck_muscle_allocator.static_model)')
        stored = header.pop('content_hash', None)
        if stored != content_hash(header, arrays):
            raise StaticModelError(f'static model file {path} was changed after it was '
                                   'written (content hash mismatch: edited names or numbers, '
                                   'or damage); regenerate it')
        model = cls(header['joint_names'], arrays['icr'], header['muscle_names'],
                    header['muscle_groups'], arrays['pcsa'], arrays['mass'],
                    arrays['max_force'], arrays['moment_arms'], arrays['passive_moment'],
                    arrays['load_map'], arrays['head_cog'], header['sigma_max'],
                    header['model_hash'], header.get('joint_set', 'paper'))
        model.check()
        return model

    def check_against(self, neck_model, path='static model'):
        """Raise StaticModelError unless this model was built from `neck_model` (NeckModel)."""
        current = model_hash(neck_model)
        if self.model_hash != current:
            raise StaticModelError(f'{path} was built from another dynamic model '
                                   f'({self.model_hash[:12]}, current {current[:12]}); '
                                   'regenerate with python -m neck_muscle_allocator.static_model')
        if list(self.muscle_names) != list(neck_model.muscle_names):
            raise StaticModelError(f"{path}: muscle names differ from the dynamic model's "
                                   '(order or spelling)')

    def check(self):
        """Raise StaticModelError unless shapes agree and every number is finite."""
        n, dof = len(self.muscle_names), 3 * len(self.joint_names)
        shapes = {'icr': (len(self.joint_names), 3), 'pcsa': (n,), 'mass': (n,),
                  'max_force': (n,), 'moment_arms': (n, dof), 'passive_moment': (dof,),
                  'load_map': (dof, 6), 'head_cog': (3,)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise StaticModelError(f'static model: {name} has shape {value.shape}, '
                                       f'expected {shape}')
            if not np.all(np.isfinite(value)):
                raise StaticModelError(f'static model: {name} has non-finite entries')
        if len(self.muscle_groups) != n:
            raise StaticModelError('static model: muscle_groups and muscle_names differ')


def content_hash(header, arrays):
    """Return the SHA-256 (hex) of a header mapping and the named float arrays."""
    digest = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
    for name in ARRAY_NAMES:
        array = np.ascontiguousarray(arrays[name], dtype='<f8')
        digest.update(f'{name}{array.shape}'.encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def model_hash(neck_model):
    """Return the SHA-256 of the MJCF and the anatomy tables the dynamic model was built from."""
    # The MJCF names the mesh folder by absolute path: leave it out, so that the hash is the
    # same for the source tree and an installed package.
    digest = hashlib.sha256(re.sub(r'meshdir="[^"]*"', '', neck_model.xml).encode())
    data_dir = pathlib.Path(neck_model.options.data_dir)
    for name in ('muscle_segments.csv', 'ligaments.csv', 'facets.csv', 'hyoid_bodies.csv'):
        digest.update((data_dir / name).read_bytes())
    return digest.hexdigest()


def _skew(vector):
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def muscle_paths(neck_model, data):
    """Return [(site positions (n, 3) [m], body ids (n,))] of the muscles in model order."""
    import mujoco
    model = neck_model.model
    paths = []
    for name in neck_model.muscle_names:
        tendon = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, name)
        adr, num = model.tendon_adr[tendon], model.tendon_num[tendon]
        sites = model.wrap_objid[adr:adr + num]
        paths.append((data.site_xpos[sites].copy(), model.site_bodyid[sites].copy()))
    return paths


def above_sets(neck_model, joint_bodies):
    """Return {joint: set of body ids above it} (the upper body and everything it carries)."""
    import mujoco
    model = neck_model.model
    chain = ['T1', 'C7', 'C6', 'C5', 'C4', 'C3', 'C2', 'C1', 'skull']
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in chain]
    return {joint: set(ids[chain.index(upper):]) for joint, (_, upper) in joint_bodies.items()}


def moment_arm_matrix(paths, icr, above):
    """
    Return R (n_muscles, 3 * n_joints) [m]: moments of a unit tension about each ICR.

    Along each path segment the unit tension pulls its first point towards the second and
    the second towards the first; R sums (P - c) x F over the points fixed above the joint.
    """
    joints = list(above)
    matrix = np.zeros((len(paths), 3 * len(joints)))
    for k, (points, bodies) in enumerate(paths):
        direction = np.diff(points, axis=0)
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        # Point force on each path point: +u of the segment leaving it, -u of the arriving.
        forces = np.zeros_like(points)
        forces[:-1] += direction
        forces[1:] -= direction
        for j, joint in enumerate(joints):
            mask = np.isin(bodies, list(above[joint]))
            arms = points[mask] - icr[j]
            matrix[k, 3 * j:3 * j + 3] = np.cross(arms, forces[mask]).sum(axis=0)
    return matrix


def static_arrays(neck_model, data, icr, joint_bodies):
    """
    Return (R, M_pas, N, head COG) about the joint centres `icr` (n_joints, 3) [m].

    `data`: the dynamic model's neutral state (after mj_forward); joint_bodies: {joint:
    (lower body, upper body)} as neck_sim.icr.JOINT_SETS. R [m], M_pas [N m], N [m | 1] and
    the head COG [m] as in the StaticModel fields.
    """
    paths = muscle_paths(neck_model, data)
    above = above_sets(neck_model, joint_bodies)
    moment_arms = moment_arm_matrix(paths, icr, above)
    gravity = np.array(GRAVITY)
    passive = np.zeros(3 * len(joint_bodies))
    for j, joint in enumerate(joint_bodies):
        for body in above[joint]:
            weight = neck_model.model.body_mass[body] * gravity
            passive[3 * j:3 * j + 3] += np.cross(data.xipos[body] - icr[j], weight)
    f_pe = neck_model.muscles.forces(np.zeros(neck_model.n_muscles),
                                     data.ten_length[neck_model.muscle_slice],
                                     np.zeros(neck_model.n_muscles))[2]
    passive += moment_arms.T @ f_pe
    head_cog = data.site_xpos[neck_model.head_cog_site].copy()
    load_map = np.vstack([np.hstack([_skew(head_cog - icr[j]), np.eye(3)])
                          for j in range(len(joint_bodies))])
    return moment_arms, passive, load_map, head_cog


def build_static_model(neck_model=None, icr_result=None, joint_set='paper'):
    """
    Build the static model from the dynamic one (ICRs from neck_sim.icr unless given).

    joint_set: 'paper' (seven joints, 21 DOF) or 'atlas' (C2-C1 and C1-C0 apart, 24 DOF).
    """
    import mujoco
    from neck_sim import icr as icr_module
    from neck_sim.simulation import NeckModel
    neck_model = neck_model or NeckModel()
    joint_bodies = icr_module.JOINT_SETS[joint_set]
    icr_result = icr_result or icr_module.compute(neck_model, joints=joint_bodies)
    data = mujoco.MjData(neck_model.model)
    mujoco.mj_forward(neck_model.model, data)
    origins = {name: neck_model.data.bodies[name]['origin'] for name in neck_model.data.bodies}
    icr = np.array([origins[lower] + icr_result[joint]['icr_body_frame']
                    for joint, (lower, _) in joint_bodies.items()])
    moment_arms, passive, load_map, head_cog = static_arrays(neck_model, data, icr,
                                                             joint_bodies)
    return StaticModel(
        joint_names=list(joint_bodies), icr=icr, muscle_names=list(neck_model.muscle_names),
        muscle_groups=list(neck_model.muscle_groups), pcsa=neck_model.muscles.pcsa.copy(),
        mass=neck_model.muscle_mass.copy(),
        max_force=neck_model.muscles.isometric_neutral_force(), moment_arms=moment_arms,
        passive_moment=passive, load_map=load_map, head_cog=head_cog,
        sigma_max=neck_model.muscles.params.sigma_max, model_hash=model_hash(neck_model),
        joint_set=joint_set)


def main(argv=None):
    """Rebuild and write the static model files (or --check that they are current)."""
    import argparse
    from neck_sim.simulation import NeckModel
    parser = argparse.ArgumentParser(description='Regenerate the static model files.')
    parser.add_argument('--check', action='store_true',
                        help='fail unless the files match the current dynamic model')
    args = parser.parse_args(argv)
    neck_model = NeckModel()
    current = model_hash(neck_model)
    code = 0
    for joint_set, path in STATIC_MODEL_FILES.items():
        if args.check:
            stored = StaticModel.load(path).model_hash
            if stored != current:
                print(f'{path.name} is stale ({stored[:12]} != {current[:12]}); regenerate',
                      file=sys.stderr)
                code = 1
            continue
        model = build_static_model(neck_model, joint_set=joint_set)
        model.save(path)
        print(f'wrote {path} ({joint_set}, model {model.model_hash[:12]}); ICRs [mm]:')
        for name, point in zip(model.joint_names, model.icr):
            print(f'  {name}: {np.round(point * 1e3, 1).tolist()}')
    return code


if __name__ == '__main__':
    sys.exit(main())
