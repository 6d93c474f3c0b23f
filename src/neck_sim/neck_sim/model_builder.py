"""
Write the MJCF of the neck from the data tables (deterministic: same tables, same bytes).

Skeleton: T1 fixed to the world, then C7, C6, C5, C4, C3, C2, C1 and the skull in a chain;
each of the 8 intervertebral joints has 6 DOF (3 slides, then 3 hinges about x, y, z of the
lower body's frame, through the centre of the joint's 6-DOF law, joint_centres.csv), so
nv = 48 (de Bruijn et al. 2016, section 1). The body frames keep HYOID's origins.
Hinges instead of a ball joint give each rotation axis a named readout and its own passive
law. Muscle paths are spatial tendons through sites fixed to the bodies.

Masses and mass centres: HYOID (neck_sim/data/hyoid_bodies.csv). Inertias: HYOID's are
placeholders that violate the triangle inequality, so each body gets the principal inertia of
a uniform solid box with its mass and the bounding box of its HYOID mesh (in the project
frame), which is physically valid by construction. The passive spine (discs, ligaments,
facets) and the Hill muscles act as generalized forces computed in neck_sim's physics core,
not as MJCF elements.
"""

import csv
import pathlib
import struct
import xml.etree.ElementTree as ElementTree

import mujoco
from neck_sim.hyoid_import import HYOID_TO_PROJECT
import numpy as np

DATA_DIR = pathlib.Path(__file__).resolve().parent / 'data'
MESH_DIR = DATA_DIR / 'meshes'
FIXTURES = ('rigid', 'vertical_free')
CHAIN = ['T1', 'C7', 'C6', 'C5', 'C4', 'C3', 'C2', 'C1', 'skull']
JOINT_NAMES = {child: f'{parent}_{child}' for parent, child in zip(CHAIN, CHAIN[1:])}
AXES = (('tx', 'slide', '1 0 0'), ('ty', 'slide', '0 1 0'), ('tz', 'slide', '0 0 1'),
        ('rx', 'hinge', '1 0 0'), ('ry', 'hinge', '0 1 0'), ('rz', 'hinge', '0 0 1'))
MESHES = {'T1': ['tlspine'], 'C7': ['rotatedcerv7'], 'C6': ['cerv6'], 'C5': ['cerv5'],
          'C4': ['cerv4'], 'C3': ['cerv3'], 'C2': ['cerv2'], 'C1': ['cerv1'],
          'skull': ['skull', 'jaw']}
HYOID_MESH_BODY = {'tlspine': 'spine', 'rotatedcerv7': 'cerv7', 'cerv6': 'cerv6',
                   'cerv5': 'cerv5', 'cerv4': 'cerv4', 'cerv3': 'cerv3', 'cerv2': 'cerv2',
                   'cerv1': 'cerv1', 'skull': 'skull', 'jaw': 'jaw'}


class ModelDataError(ValueError):
    """A model table is missing, malformed or inconsistent; the message names the row."""


def read_table(path, required):
    """Read a CSV table with '#' comment lines; check `required` columns on every row."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise ModelDataError(f'model table not found: {path}')
    with open(path, newline='') as handle:
        lines = [line for line in handle if not line.startswith('#')]
    rows = list(csv.DictReader(lines))
    if not rows:
        raise ModelDataError(f'{path}: no rows')
    missing = [c for c in required if c not in rows[0]]
    if missing:
        raise ModelDataError(f'{path}: missing columns {missing}')
    for number, row in enumerate(rows, start=1):
        empty = [c for c in required if row.get(c) in (None, '')]
        if empty:
            raise ModelDataError(f'{path}: row {number} ({row.get(required[0])}): '
                                 f'missing {empty}')
    return rows


def read_stl_vertices(path):
    """Return the vertices (n x 3) of a binary or ASCII STL file."""
    data = pathlib.Path(path).read_bytes()
    if data[:5] == b'solid' and b'facet' in data[:512]:
        return np.array([[float(v) for v in line.split()[1:4]]
                         for line in data.decode(errors='replace').splitlines()
                         if line.strip().startswith('vertex')])
    count = struct.unpack('<I', data[80:84])[0]
    facets = np.frombuffer(data[84:84 + 50 * count], dtype=np.dtype(
        [('normal', '<3f4'), ('vertices', '<9f4'), ('attribute', '<u2')]))
    return facets['vertices'].reshape(-1, 3).astype(float)


def box_inertia(mass, extent):
    """Principal inertia [kg m^2] of a uniform box of `mass` [kg] and edge lengths [m]."""
    a, b, c = extent
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


class NeckModelData:
    """The tables the builder needs, loaded and checked."""

    def __init__(self, data_dir=DATA_DIR, mesh_dir=None, joint_centres=True):
        """
        Load hyoid_bodies.csv and joint_centres.csv; `mesh_dir` (default data_dir/meshes).

        joint_centres=False skips joint_centres.csv (for its generator, neck_sim.segmentation).
        """
        self.data_dir = pathlib.Path(data_dir)
        self.mesh_dir = pathlib.Path(mesh_dir) if mesh_dir else self.data_dir / 'meshes'
        rows = read_table(self.data_dir / 'hyoid_bodies.csv',
                          ['body', 'hyoid_body', 'mass_kg', 'origin_x', 'origin_y', 'origin_z',
                           'com_x', 'com_y', 'com_z', 'hyoid_origin_x', 'hyoid_origin_y',
                           'hyoid_origin_z'])
        self.bodies = {}
        for row in rows:
            body = row['body']
            if body not in CHAIN:
                raise ModelDataError(f'hyoid_bodies.csv: unknown body {body!r}')
            mass = float(row['mass_kg'])
            if mass < 0:
                raise ModelDataError(f'hyoid_bodies.csv: negative mass for {row["hyoid_body"]}')
            entry = self.bodies.setdefault(body, {'parts': []})
            entry['origin'] = np.array([float(row[f'origin_{a}']) for a in 'xyz'])
            entry['parts'].append((row['hyoid_body'], mass,
                                   np.array([float(row[f'com_{a}']) for a in 'xyz']),
                                   np.array([float(row[f'hyoid_origin_{a}']) for a in 'xyz'])))
        for body in CHAIN:
            if body not in self.bodies:
                raise ModelDataError(f'hyoid_bodies.csv: body {body} missing')
        self.joint_centres = self._load_joint_centres() if joint_centres else None
        for meshes in MESHES.values():
            for mesh in meshes:
                if not (self.mesh_dir / f'{mesh}.stl').is_file():
                    raise ModelDataError(f'mesh file not found: {self.mesh_dir / mesh}.stl')

    def _load_joint_centres(self):
        """Return {upper body: centre of its joint's law in its own frame [m]}."""
        path = self.data_dir / 'joint_centres.csv'
        rows = read_table(path, ['joint', 'lower_body', 'upper_body', 'x', 'y', 'z'])
        centres = {}
        for number, row in enumerate(rows, start=1):
            upper = row['upper_body']
            if upper not in JOINT_NAMES or JOINT_NAMES[upper] != row['joint'] or (
                    row['lower_body'] != CHAIN[CHAIN.index(upper) - 1]):
                raise ModelDataError(f'{path}: row {number} ({row["joint"]}): not a joint of '
                                     f'the chain {"-".join(CHAIN)}')
            try:
                point = np.array([float(row[a]) for a in 'xyz'])
            except ValueError:
                raise ModelDataError(f'{path}: row {number} ({row["joint"]}): x, y, z must be '
                                     'numbers') from None
            if not np.all(np.isfinite(point)) or np.linalg.norm(point) > 0.05:
                raise ModelDataError(f'{path}: row {number} ({row["joint"]}): centre {point} m '
                                     'is not finite or lies more than 5 cm from the body frame')
            centres[upper] = point
        missing = [JOINT_NAMES[b] for b in CHAIN[1:] if b not in centres]
        if missing:
            raise ModelDataError(f'{path}: no centre for {missing}')
        return centres

    def mass_properties(self, body):
        """Return (mass [kg], com in body frame [m]) of a project body (merged parts)."""
        parts = self.bodies[body]['parts']
        mass = sum(part[1] for part in parts)
        com = sum(part[1] * part[2] for part in parts) / mass
        return mass, com

    def mesh_extent(self, body):
        """Return the bounding-box edge lengths [m] of the body's meshes in the project frame."""
        vertices = [read_stl_vertices(self.mesh_dir / f'{m}.stl') @ HYOID_TO_PROJECT.T
                    for m in MESHES[body]]
        stacked = np.vstack(vertices)
        return stacked.max(axis=0) - stacked.min(axis=0)


def _hyoid_quaternion():
    """Return the quaternion (w x y z) of HYOID_TO_PROJECT, the rotation of the mesh frames."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, HYOID_TO_PROJECT.flatten())
    return quat


def _fmt(values):
    return ' '.join(f'{v:.6g}' for v in values)


def build_mjcf(data, tables, timestep=1e-3, integrator='implicitfast', include_meshes=True,
               fixture='rigid'):
    """
    Return the MJCF text of the neck.

    data: NeckModelData (bodies, meshes); tables: ModelTables (muscle segments, ligaments,
    facets), each element a spatial tendon through sites fixed to the bodies; timestep [s].
    Every element is named; defaults classes set joint damping and visuals. The skull has a
    weld to the world ('head_fixture', anchored at the head COG) for the isometric mode of
    de Bruijn et al. 2016 section 7 (skull rigidly fixed), off unless switched on.
    """
    root = ElementTree.Element('mujoco', model='neck')
    ElementTree.SubElement(root, 'compiler', angle='radian', autolimits='true',
                           meshdir=str(data.mesh_dir))
    ElementTree.SubElement(root, 'option', timestep=f'{timestep:g}', gravity='0 0 -9.81',
                           integrator=integrator)
    default = ElementTree.SubElement(root, 'default')
    for cls, attrib in (('translation', {'type': 'slide', 'damping': '1000'}),
                        ('rotation', {'type': 'hinge', 'damping': '1.5'})):
        sub = ElementTree.SubElement(default, 'default', {'class': cls})
        ElementTree.SubElement(sub, 'joint', attrib)
    for cls, rgba, width in (('muscle_path', '0.8 0.2 0.2 1', '0.0008'),
                             ('ligament', '0.9 0.9 0.5 1', '0.0006'),
                             ('facet', '0.3 0.5 0.9 1', '0.0006')):
        sub = ElementTree.SubElement(default, 'default', {'class': cls})
        ElementTree.SubElement(sub, 'site', size='0.001', rgba=rgba, group='3')
        ElementTree.SubElement(sub, 'tendon', width=width, rgba=rgba)
    bone = ElementTree.SubElement(default, 'default', {'class': 'bone'})
    ElementTree.SubElement(bone, 'geom', type='mesh', contype='0', conaffinity='0',
                           rgba='0.9 0.87 0.78 1', group='1', mass='0')
    if include_meshes:
        asset = ElementTree.SubElement(root, 'asset')
        for body in CHAIN:
            for mesh in MESHES[body]:
                ElementTree.SubElement(asset, 'mesh', name=f'mesh_{mesh}', file=f'{mesh}.stl')
    world = ElementTree.SubElement(root, 'worldbody')
    elements = tables.tendon_elements()
    sites_by_body = {body: [] for body in CHAIN}
    for name, points, cls in elements:
        for index, (body, point) in enumerate(points):
            if body not in sites_by_body:
                raise ModelDataError(f'{name}: point {index} on unknown body {body!r}')
            sites_by_body[body].append((f'{name}_p{index}', point, cls))
    parent_element, parent_origin = world, np.zeros(3)
    for body in CHAIN:
        origin = data.bodies[body]['origin']
        element = ElementTree.SubElement(parent_element, 'body', name=body,
                                         pos=_fmt(origin - parent_origin))
        mass, com = data.mass_properties(body)
        inertia = box_inertia(mass, data.mesh_extent(body))
        ElementTree.SubElement(element, 'inertial', pos=_fmt(com), mass=f'{mass:.6g}',
                               diaginertia=_fmt(inertia))
        if body in JOINT_NAMES:
            for suffix, _, axis in AXES:
                ElementTree.SubElement(element, 'joint', name=f'{JOINT_NAMES[body]}_{suffix}',
                                       axis=axis, pos=_fmt(data.joint_centres[body]),
                                       **{'class': 'translation' if suffix[0] == 't'
                                          else 'rotation'})
        if include_meshes:
            for mesh in MESHES[body]:
                hyoid_origin = _hyoid_body_origin(data, body, mesh)
                ElementTree.SubElement(element, 'geom', name=f'geom_{mesh}', mesh=f'mesh_{mesh}',
                                       pos=_fmt(hyoid_origin), quat=_fmt(_hyoid_quaternion()),
                                       **{'class': 'bone'})
        if body == 'skull':
            ElementTree.SubElement(element, 'site', name='head_cog', pos=_fmt(com), size='0.004',
                                   rgba='0.1 0.8 0.1 1', group='2')
        for site_name, point, cls in sites_by_body[body]:
            ElementTree.SubElement(element, 'site', name=site_name, pos=_fmt(point),
                                   **{'class': cls})
        parent_element, parent_origin = element, origin
    # The head COG in the T1 (world) frame: the fixture's anchor.
    head_cog = data.bodies['skull']['origin'] + data.mass_properties('skull')[1]
    if fixture not in FIXTURES:
        raise ModelDataError(f'fixture {fixture!r}: expected one of {", ".join(FIXTURES)}')
    if fixture == 'vertical_free':
        carriage = ElementTree.SubElement(world, 'body', name='fixture_carriage',
                                          pos=_fmt(head_cog), gravcomp='1')
        ElementTree.SubElement(carriage, 'inertial', pos='0 0 0', mass='0.1',
                               diaginertia='1e-4 1e-4 1e-4')
        ElementTree.SubElement(carriage, 'joint', name='fixture_vertical', type='slide',
                               axis='0 0 1', damping='0')
    tendon = ElementTree.SubElement(root, 'tendon')
    for name, points, cls in elements:
        spatial = ElementTree.SubElement(tendon, 'spatial', name=name, **{'class': cls})
        for index in range(len(points)):
            ElementTree.SubElement(spatial, 'site', site=f'{name}_p{index}')
    equality = ElementTree.SubElement(root, 'equality')
    # A rigid fixture (de Bruijn 2016 section 7: the skull rigidly fixed): MuJoCo's default
    # weld (solref 0.02, solimp 0.9 0.95) let the skull move 10-23 mm and 3-9 deg under MVC
    # loads; a time constant of two steps with impedance 0.9999 keeps it below 0.001 mm and
    # 0.001 deg (test_fixture_is_rigid_under_mvc_loads).
    ElementTree.SubElement(equality, 'weld', name='head_fixture', body1='skull',
                           **({'body2': 'fixture_carriage'} if fixture == 'vertical_free'
                              else {}),
                           anchor='0 0 0' if fixture == 'vertical_free' else _fmt(head_cog),
                           active='false',
                           solref=f'{2 * timestep:g} 1', solimp='0.9999 0.9999 0.001 0.5 2')
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding='unicode') + '\n'


def _hyoid_body_origin(data, body, mesh):
    """Return where the HYOID body that owns `mesh` has its origin, in `body`'s frame."""
    hyoid_name = HYOID_MESH_BODY[mesh]
    for part in data.bodies[body]['parts']:
        if part[0] == hyoid_name:
            return part[3] - data.bodies[body]['origin']
    raise ModelDataError(f'mesh {mesh}: HYOID body {hyoid_name} is not part of {body}')


def mirror_point(point):
    """Mirror a point [m] in the mid-sagittal plane (y = 0) of the T1 frame."""
    return np.array([point[0], -point[1], point[2]])
