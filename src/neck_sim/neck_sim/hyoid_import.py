"""
Convert the HYOID 1.2 OpenSim model once into the project's tables and frame.

Source: Mortensen, Vasavada and Merryweather, "The inclusion of hyoid muscles improve moment
generating capacity and dynamic simulations in musculoskeletal models of the head and neck",
PLOS ONE 2018, doi:10.1371/journal.pone.0199912; file HYOID_1.2_ScaledStrenght_
UpdatedInertia.osim (MIT licence, Jonathan Mortensen, University of Utah). The derived
tables carry that credit in their header and the licence is copied next to them.

What the conversion does (all in one place, so the frame change happens exactly once):
  * neutral pose: every HYOID coordinate at its default (about 0), so each body's pose is the
    chain of its joint offset frames (all HYOID cervical offsets are pure translations);
  * frame: HYOID axes are x anterior, y up, z right; the project's are x anterior, y left,
    z superior, so p_project = (x, -z, y) - origin;
  * origin: the geometric centre of T1, estimated from the HYOID tlspine mesh: the T1-C7
    joint's anterior-posterior position, and half-way between the T1 superior endplate (the
    T1-C7 joint height, y = 0.3613 m) and the inferior endplate seen in the mesh at
    y = 0.3395 m, i.e. HYOID (-0.0475, 0.3504, 0) m;
  * bodies below T1 (spine, ribcage, scapulae, clavicles) are merged into T1 and the jaw
    into the skull, as in de Bruijn et al. 2016;
  * every body frame of the project has its origin at the joint with the body below it
    (T1: the T1 centre) and axes parallel to the T1 frame in the neutral pose.

Usage: python -m neck_sim.hyoid_import OSIM_FILE OUTPUT_DIR
"""

import csv
import pathlib
import sys
import xml.etree.ElementTree as ElementTree

import numpy as np

HYOID_TO_PROJECT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
T1_CENTRE_HYOID = np.array([-0.0475, 0.3504, 0.0])
# HYOID body -> project body. None: not a body of the project.
BODY_MAP = {
    'spine': 'T1', 'ribcage': 'T1', 'rscapula': 'T1', 'lscapula': 'T1', 'rclavicle': 'T1',
    'lclavicle': 'T1', 'cerv7': 'C7', 'cerv6': 'C6', 'cerv5': 'C5', 'cerv4': 'C4',
    'cerv3': 'C3', 'cerv2': 'C2', 'cerv1': 'C1', 'skull': 'skull', 'jaw': 'skull',
}
# The joint whose child side defines each project body's origin.
BODY_JOINT = {'C7': 'auxt1jnt', 'C6': 'aux7jnt', 'C5': 'aux6jnt', 'C4': 'aux5jnt',
              'C3': 'aux4jnt', 'C2': 'aux3jnt', 'C1': 'aux2jnt', 'skull': 'aux1jnt'}
CREDIT = ('Derived from HYOID 1.2 (Mortensen, Vasavada, Merryweather, PLOS ONE 2018, '
          'doi:10.1371/journal.pone.0199912), MIT licence, (c) Jonathan Mortensen, '
          'University of Utah; converted by neck_sim.hyoid_import')


def _vector(text):
    return np.array([float(v) for v in text.split()])


def to_project(point_hyoid):
    """Map a HYOID ground point [m] to the project frame (T1 centre origin)."""
    return HYOID_TO_PROJECT @ (np.asarray(point_hyoid) - T1_CENTRE_HYOID)


class HyoidModel:
    """The parts of the .osim file the project uses, with bodies placed in the neutral pose."""

    def __init__(self, path):
        """Parse `path`; raise ValueError with the reason when it is not a usable model."""
        path = pathlib.Path(path)
        if not path.is_file():
            raise ValueError(f'HYOID model file not found: {path}')
        try:
            self.root = ElementTree.parse(path).getroot()
        except ElementTree.ParseError as error:
            raise ValueError(f'HYOID model file {path} is not valid XML: {error}') from None
        self.bodies = {}
        for body in self.root.iter('Body'):
            self.bodies[body.get('name')] = {
                'mass': float(body.find('mass').text),
                'com': _vector(body.find('mass_center').text),
                'inertia': _vector(body.find('inertia').text),
            }
        self.joints = {}
        for joint in self.root.iter():
            if joint.tag not in ('CustomJoint', 'WeldJoint'):
                continue
            frames = {}
            for frame in joint.find('frames'):
                orientation = _vector(frame.find('orientation').text)
                frames[frame.get('name')] = (frame.find('socket_parent').text.split('/')[-1],
                                             _vector(frame.find('translation').text),
                                             orientation)
            parent = frames[joint.find('socket_parent_frame').text]
            child = frames[joint.find('socket_child_frame').text]
            self.joints[joint.get('name')] = {'parent': parent, 'child': child}
        self.origin_hyoid = self._place_bodies()

    def _place_bodies(self):
        """Return {hyoid body: origin in HYOID ground} for the translation-only chain."""
        origin = {'spine': np.zeros(3)}
        pending = dict(self.joints)
        while pending:
            progressed = False
            for name, joint in list(pending.items()):
                parent_body, parent_offset, _ = joint['parent']
                child_body, child_offset, child_rot = joint['child']
                if parent_body == 'ground':
                    del pending[name]
                    progressed = True
                    continue
                if parent_body not in origin:
                    continue
                if np.any(child_rot != 0.0):
                    raise ValueError(f'joint {name}: rotated child frames are not supported')
                origin[child_body] = origin[parent_body] + parent_offset - child_offset
                del pending[name]
                progressed = True
            if not progressed:
                raise ValueError(f'joints without a placed parent: {sorted(pending)}')
        return origin

    def joint_centre(self, joint_name):
        """Return the HYOID ground position [m] of a joint (its parent-side frame origin)."""
        parent_body, parent_offset, _ = self.joints[joint_name]['parent']
        return self.origin_hyoid[parent_body] + parent_offset

    def project_body_origins(self):
        """Return {project body: origin in the project frame [m]}."""
        origins = {'T1': np.zeros(3)}
        for body, joint in BODY_JOINT.items():
            origins[body] = to_project(self.joint_centre(joint))
        return origins

    def muscles(self):
        """Yield (name, properties dict, [(hyoid body, local point)]) for every muscle."""
        for muscle in self.root.iter('Millard2012EquilibriumMuscle'):
            points = []
            for point in muscle.iter('PathPoint'):
                body = point.find('socket_parent_frame').text.split('/')[-1]
                points.append((body, _vector(point.find('location').text)))
            props = {key: float(muscle.find(key).text) for key in (
                'max_isometric_force', 'optimal_fiber_length', 'tendon_slack_length',
                'pennation_angle_at_optimal')}
            yield muscle.get('name'), props, points


def write_tables(model, output_dir):
    """Write hyoid_bodies.csv and hyoid_muscle_points.csv into `output_dir`."""
    output_dir = pathlib.Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    origins = model.project_body_origins()
    with open(output_dir / 'hyoid_bodies.csv', 'w', newline='') as handle:
        handle.write(f'# {CREDIT}\n# Frame: T1 centre origin, x anterior, y left, z superior; '
                     'm, kg. origin: body frame origin (joint with the body below) in T1; '
                     'com: HYOID mass centre in the body frame; hyoid_origin: origin of the '
                     'HYOID body (its mesh frame) in T1. HYOID inertias are not kept '
                     '(placeholders violating the triangle inequality).\n')
        writer = csv.writer(handle)
        writer.writerow(['body', 'hyoid_body', 'mass_kg', 'origin_x', 'origin_y', 'origin_z',
                         'com_x', 'com_y', 'com_z', 'hyoid_origin_x', 'hyoid_origin_y',
                         'hyoid_origin_z'])
        for hyoid_name, body in BODY_MAP.items():
            data = model.bodies[hyoid_name]
            com_project = to_project(model.origin_hyoid[hyoid_name] + data['com'])
            local = com_project - origins[body]
            hyoid_origin = to_project(model.origin_hyoid[hyoid_name])
            writer.writerow([body, hyoid_name, f'{data["mass"]:.6g}',
                             *[f'{v:.6f}' for v in origins[body]],
                             *[f'{v:.6f}' for v in local],
                             *[f'{v:.6f}' for v in hyoid_origin]])
    with open(output_dir / 'hyoid_muscle_points.csv', 'w', newline='') as handle:
        handle.write(f'# {CREDIT}\n# One row per HYOID path point, in the project frame relative '
                     'to the origin of the project body it is fixed to (m). Forces in N, '
                     'lengths in m, pennation in rad, all as in HYOID.\n')
        writer = csv.writer(handle)
        writer.writerow(['muscle', 'point', 'body', 'x', 'y', 'z', 'max_isometric_force_N',
                         'optimal_fiber_length_m', 'tendon_slack_length_m', 'pennation_rad'])
        for name, props, points in model.muscles():
            for index, (hyoid_body, local) in enumerate(points):
                body = BODY_MAP[hyoid_body]
                position = to_project(model.origin_hyoid[hyoid_body] + local) - origins[body]
                writer.writerow([name, index, body, *[f'{v:.6f}' for v in position],
                                 f'{props["max_isometric_force"]:.4f}',
                                 f'{props["optimal_fiber_length"]:.5f}',
                                 f'{props["tendon_slack_length"]:.5f}',
                                 f'{props["pennation_angle_at_optimal"]:.5f}'])


def main(argv=None):
    """Command-line entry point."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    write_tables(HyoidModel(argv[0]), argv[1])
    return 0


if __name__ == '__main__':
    sys.exit(main())
