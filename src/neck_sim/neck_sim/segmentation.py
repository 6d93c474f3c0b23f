"""
Generate the model's anatomy tables: landmarks, 258 muscle segments, ligaments, facets.

This is the one place where the project's own anatomical choices are written down. It reads
only the HYOID-derived tables and meshes (neck_sim/data) and writes, deterministically:

  * vertebra_landmarks.csv: per body, named bony landmarks in the body frame [m];
  * muscle_segments.csv: 129 right-side segments of 34 muscles, one row per path point,
    with PCSA, mass and the source of every number; the left side is mirrored by the loader;
  * ligaments.csv: tension-only line elements between adjacent bodies;
  * facets.csv: compression-only facet contacts (point, normal, lever length);
  * joint_centres.csv: the centre of each joint's 6-DOF law (the point its three hinges
    share), see `joint_centre_rows`.

Rules (de Bruijn, van der Helm and Happee 2016, Multibody Syst Dyn 36:339, section 3; the
34 x 129 list is the reconstruction of ../shared/spec/neck-model.md section 3):

  * where HYOID (Mortensen et al. 2018, PLOS ONE 13:e0199912, MIT) has a muscle, its path
    points are used as they are, and a HYOID line that the project splits into n segments
    shares its maximal force equally: F_seg = F_HYOID / n;
  * PCSA = F_seg / sigma_max with sigma_max = 70 N/cm^2 (de Bruijn 2016, Table 2), i.e. the
    HYOID strength is kept as sigma_max * PCSA. HYOID's flexor and extensor strengths were
    already scaled to static experimental strength by Mortensen et al. 2018 (abstract), so
    the paper's +60 % for the upper flexors, a correction of Borst's weak PMHS values, is not
    applied again (rule 'hyoid'; 'hyoid_plus60' keeps it for comparison, see
    neck_muscle_allocator.strength_rules);
  * where HYOID lacks a muscle, the attachments are placed on the vertebra landmarks below;
    the PCSA is the VIVA+ element area (vivaplus_neck_muscle_areas.csv, John et al. 2022,
    LGPL numbers) for the segments it covers, mapped level by level, and a project estimate
    (marked 'estimate' in the source column) where VIVA+ has none (rotatores, spinalis,
    thyrohyoid, the C7-T1 level of interspinales and intertransversarii);
  * hyoid muscles attach to the skull (the hyoid bone is not modelled); the thyroid
    cartilage end of thyrohyoid is fixed to C5, the vertebra at its height in HYOID;
  * segment mass m = rho * PCSA * l_0 with rho = 1060 kg/m^3 (Mendez and Keys 1960,
    Metabolism 9:184) and l_0 the neutral path length (tendon not subtracted).

Landmarks are derived from the HYOID vertebra meshes by fixed vertex rules (see
`mesh_landmarks`); T1 and T2 landmarks, which the merged thoracic mesh does not separate,
are C7's shifted down by one and two C7-C6 level spacings.

Usage: python -m neck_sim.segmentation [--check]   (writes the tables into neck_sim/data)
"""

import argparse
import csv
import io
import pathlib
import sys

from neck_sim.hyoid_import import HYOID_TO_PROJECT
from neck_sim.model_builder import (CHAIN, DATA_DIR, HYOID_MESH_BODY, MESHES, ModelDataError,
                                    NeckModelData, read_stl_vertices, read_table)
import numpy as np

SIGMA_MAX = 70.0e4  # [Pa] de Bruijn et al. 2016, Table 2
# de Bruijn et al. 2016, section 2.3: +60 % for the upper flexors, because Borst's PMHS
# values were about 40 % weaker than the literature. Not applied by default: HYOID's forces
# are not Borst's and were already scaled to experimental strength (rule 'hyoid_plus60').
FLEXOR_PCSA_FACTOR = 1.6
ENLARGED_MUSCLES = ('longus_capitis', 'omohyoid', 'sternohyoid', 'thyrohyoid',
                    'sternocleidomastoid')
# 'hyoid': HYOID 1.2 strengths as they are (the model's rule); 'hyoid_plus60': with the
# paper's +60 % on top; 'vivaplus': the VIVA+ areas wherever VIVA+ has the muscle.
STRENGTH_RULES = ('hyoid', 'hyoid_plus60', 'vivaplus')
DEFAULT_STRENGTH_RULE = 'hyoid'
VIVAPLUS_TABLE = DATA_DIR / 'vivaplus_neck_muscle_areas.csv'
VIVAPLUS_SOURCE = 'VIVA+ 0.2.5 area (John et al. 2022, LGPL)'
# Project muscle -> VIVA+ muscle name(s), for the muscles both models have.
VIVAPLUS_MUSCLES = {
    'sternocleidomastoid': ('sternocleidomastoid',),
    'trapezius': ('trapezius (descending)', 'trapezius (transverse)'),
    'levator_scapulae': ('levator scapulae',), 'splenius_capitis': ('splenius capitis',),
    'splenius_cervicis': ('splenius cervicis',),
    'semispinalis_capitis': ('semispinalis capitis',),
    'semispinalis_cervicis': ('semispinalis cervicis',),
    'longissimus_capitis': ('longissimus capitis',),
    'longissimus_cervicis': ('longissimus cervicis',),
    'iliocostalis_cervicis': ('iliocostalis cervicis',),
    'rectus_capitis_posterior_major': ('rectus capitis posterior major',),
    'rectus_capitis_posterior_minor': ('rectus capitis posterior minor',),
    'obliquus_capitis_superior': ('obliquus capitis superior',),
    'obliquus_capitis_inferior': ('obliquus capitis inferior',),
    'longus_capitis': ('longus capitis',), 'longus_colli': ('longus colli',),
    'scalenus_anterior': ('scalenus anterior',), 'scalenus_medius': ('scalenus medius',),
    'scalenus_posterior': ('scalenus posterior',), 'sternohyoid': ('sternohyoid',),
    'sternothyroid': ('sternothyroid',), 'omohyoid': ('omohyoid',),
}
# VIVA+ elements that cross no cervical joint (T1 carries the ribs here).
VIVAPLUS_NOT_CERVICAL = {('serratus posterior superior', 'T1-R4')}
MUSCLE_DENSITY = 1060.0  # [kg/m^3] Mendez and Keys 1960
SIDE_OFFSET = 0.003  # [m] right of the midline for paired muscles on a spinous process
TUBERCLE_OFFSET = 0.004  # [m] anterior/posterior tubercle from the transverse process tip
# [m] (posterior, lateral) of a muscle belly's centre line from the transverse-process tip it
# runs along (levator scapulae, splenius cervicis): bellies about 1 cm thick lying against
# the posterior tubercles (estimate from the layer order of anatomy texts).
TUBERCLE_BELLY = (0.005, 0.005)
PATH_NOTES = {
    muscle: 'via points 5 mm posterior and lateral of the posterior tubercles of the vertebrae '
            f'it passes (down to {lowest}), fixed to them: belly along the tubercles (anatomy '
            'texts; placement estimated)'
    for muscle, lowest in (('levator_scapulae', 'C5'), ('splenius_cervicis', 'C6'))}
PATH_NOTES['semispinalis_cervicis'] = (
    'via points in the vertebral groove (midway between articular pillar and lamina) of the '
    'vertebrae it passes, down to C7, fixed to them: the muscle lies on multifidus in that '
    "groove (Standring, Gray's Anatomy, 41st ed.; placement estimated)")
PATH_NOTES['splenius_capitis'] = (
    "insertion halfway between HYOID's superior-nuchal-line point and the mastoid (HYOID "
    "sternocleidomastoid insertion): the muscle inserts on both (Standring, Gray's Anatomy, "
    '41st ed.)')
FOLLOWER_NOTE = ('curved path: via points where the neutral line crosses the mid-height of '
                 'the vertebrae it spans, fixed to them (de Bruijn 2016 section 3; Suderman and '
                 'Vasavada 2012, J Biomech 45:400)')
# The thoracic inlet: Baker 2021 (Global Spine J 13(3):705, doi:10.1177/21925682211005730),
# CT of 65 adults: thoracic inlet distance (centre of the T1 upper endplate to the upper end
# of the sternum) 66.1 mm, SD 6.6. HYOID's (Anatomy._thoracic_inlet) is 50.3 mm, 2.4 SD short:
# its manubrium sits too close to the spine, and with it the origins of the muscles on the
# manubrium and the medial clavicle (which moves with the manubrium at the sternoclavicular
# joint). Those origins are moved along the inlet line to Baker's mean.
INLET_DISTANCE = 0.0661  # [m] Baker 2021, mean
INLET_MUSCLES = ('stern_mast', 'cleid_mast', 'cleid_occ', 'Sterno_hyoid', 'SternoThyroid')
INLET_NOTE = ('origin on the manubrium or medial clavicle moved {shift:.1f} mm along the '
              "thoracic inlet line: HYOID's inlet distance {hyoid:.1f} mm, Baker 2021 (Global "
              'Spine J 13:705, CT of 65 adults) 66.1 mm')
LEVEL_BODIES = ['C1', 'C2', 'C3', 'C4', 'C5', 'C6', 'C7', 'T1', 'T2']
HYOID_SOURCE = 'HYOID 1.2 (Mortensen et al. 2018, MIT)'
LANDMARK_SOURCE = 'landmarks from the HYOID meshes (vertebra_landmarks.csv)'
CREDIT = ('Generated by neck_sim.segmentation from HYOID 1.2 (Mortensen, Vasavada, '
          'Merryweather, PLOS ONE 2018, doi:10.1371/journal.pone.0199912; MIT licence, '
          '(c) Jonathan Mortensen, University of Utah) and the project rules in its docstring')


def mesh_landmarks(vertices):
    """
    Return named landmarks [m] of one cervical vertebra from its mesh vertices (body frame).

    Rules: sp = most posterior vertex within 3 mm of the midline (spinous tip); ant = most
    anterior midline vertex (anterior body); tp = most right vertex (transverse process tip);
    ap = mean of the vertices 12-24 mm right of the midline and 5-25 mm posterior of the
    frame origin (articular pillar); lam = mean of the vertices 4-12 mm right and more than
    25 mm posterior (lamina); body = mean of the vertices within 8 mm of the midline and
    anterior of x = -2 mm (vertebral body centre); pw = body centre moved back to the most
    posterior such vertex (posterior wall).
    """
    v = np.unique(np.round(vertices, 6), axis=0)
    midline = v[np.abs(v[:, 1]) < 0.003]
    pillar = v[(v[:, 1] > -0.024) & (v[:, 1] < -0.012) & (v[:, 0] < -0.005) & (v[:, 0] > -0.025)]
    lamina = v[(v[:, 1] > -0.012) & (v[:, 1] < -0.004) & (v[:, 0] < -0.025)]
    body = v[(np.abs(v[:, 1]) < 0.008) & (v[:, 0] > -0.002)]
    centre = body.mean(axis=0)
    marks = {
        'sp': midline[midline[:, 0].argmin()] * [1, 0, 1],
        'ant': midline[midline[:, 0].argmax()] * [1, 0, 1],
        'tp': v[v[:, 1].argmin()],
        'ap': pillar.mean(axis=0),
        'lam': lamina.mean(axis=0),
        'body': centre * [1, 0, 1],
        'pw': np.array([body[:, 0].min(), 0.0, centre[2]]),
    }
    marks['tp_ant'] = marks['tp'] + [TUBERCLE_OFFSET, 0, 0]
    marks['tp_post'] = marks['tp'] - [TUBERCLE_OFFSET, 0, 0]
    marks['sp_r'] = marks['sp'] - [0, SIDE_OFFSET, 0]
    marks['groove'] = 0.5 * (marks['ap'] + marks['lam'])
    return marks


def atlas_superior_facet(vertices):
    """
    Return the centre [m] of the atlas's right superior articular facet (C1 body frame).

    Rule: the mean of the vertices 12-28 mm right of the midline within 4 mm of the highest
    of them: the facet that receives the occipital condyle. On HYOID's C1 it spans 25 mm
    antero-posteriorly, the condylar length of Chancey et al. 2007 (25.4 +- 3.2 mm).
    """
    v = np.unique(np.round(vertices, 6), axis=0)
    band = v[(v[:, 1] < -0.012) & (v[:, 1] > -0.028)]
    return band[band[:, 2] > band[:, 2].max() - 0.004].mean(axis=0)


class Anatomy:
    """Landmarks and HYOID points in the T1 frame (neutral pose), fixed to project bodies."""

    def __init__(self, data_dir=DATA_DIR):
        """Load the HYOID tables of `data_dir` and derive the landmarks."""
        self.model_data = NeckModelData(data_dir, joint_centres=False)
        self.origin = {b: self.model_data.bodies[b]['origin'] for b in CHAIN}
        rows = read_table(pathlib.Path(data_dir) / 'hyoid_muscle_points.csv',
                          ['muscle', 'point', 'body', 'x', 'y', 'z', 'max_isometric_force_N'])
        self.hyoid_points = {}
        self.hyoid_force = {}
        for row in rows:
            world = self.origin[row['body']] + [float(row[a]) for a in 'xyz']
            self.hyoid_points.setdefault(row['muscle'], []).append((row['body'], world))
            self.hyoid_force[row['muscle']] = float(row['max_isometric_force_N'])
        self.inlet = self._thoracic_inlet()
        endplate, sternum = self.inlet
        length = np.linalg.norm(sternum - endplate)
        self.inlet_shift = (INLET_DISTANCE - length) * (sternum - endplate) / length
        for muscle, points in self.hyoid_points.items():
            if muscle.removesuffix('_L') in INLET_MUSCLES:
                self.hyoid_points[muscle] = [
                    (body, point + self.inlet_shift if body == 'T1' else point)
                    for body, point in points]
        self.landmarks = {}  # (body, name) -> world position; body is the one it is fixed to
        for body in CHAIN[1:8]:
            mesh = MESHES[body][0]
            hyoid_origin = self._mesh_origin(body, mesh)
            vertices = (read_stl_vertices(self.model_data.mesh_dir / f'{mesh}.stl')
                        @ HYOID_TO_PROJECT.T + hyoid_origin)
            for name, point in mesh_landmarks(vertices).items():
                self.landmarks[(body, name)] = self.origin[body] + point
            if body == 'C1':
                facet = atlas_superior_facet(vertices)
                self.landmarks[('C1', 'sup_facet')] = self.origin['C1'] + facet
        spacing = self.origin['C7'] - self.origin['C6']
        for level, body in ((1, 'T1'), (2, 'T2')):
            for (owner, name), point in list(self.landmarks.items()):
                if owner == 'C7':
                    self.landmarks[(body, name)] = point + level * spacing
        self._skull_landmarks()

    def _thoracic_inlet(self):
        """
        Return (T1 upper endplate centre, upper end of the sternum) [m] of HYOID's meshes.

        Mid-sagittal (|y| < 8 mm; 6 mm for the sternum) vertices: the endplate centre is
        halfway between the highest vertex of the T1 body's front (8-16 mm anterior of the T1
        origin) and of its back (-4 to 2 mm); the sternum's upper end is the highest vertex of
        the rib cage more than 20 mm anterior.
        """
        parts = {part[0]: part[3] for part in self.model_data.bodies['T1']['parts']}

        def vertices(mesh, part):
            stl = read_stl_vertices(self.model_data.mesh_dir / f'{mesh}.stl')
            return np.unique(np.round(stl @ HYOID_TO_PROJECT.T + parts[part], 6), axis=0)

        def highest(v, front, back, half_width=0.008):
            band = v[(np.abs(v[:, 1]) < half_width) & (v[:, 0] > front) & (v[:, 0] < back)
                     & (v[:, 2] < 0.02)]
            return band[band[:, 2].argmax()] * [1.0, 0.0, 1.0]

        spine, ribs = vertices('tlspine', 'spine'), vertices('ribcage', 'ribcage')
        endplate = 0.5 * (highest(spine, 0.008, 0.016) + highest(spine, -0.004, 0.002))
        return endplate, highest(ribs, 0.02, 1.0, half_width=0.006)

    def _mesh_origin(self, body, mesh):
        for part in self.model_data.bodies[body]['parts']:
            if part[0] == HYOID_MESH_BODY[mesh]:
                return part[3] - self.model_data.bodies[body]['origin']
        raise KeyError(mesh)

    def _skull_landmarks(self):
        """Skull landmarks not in HYOID, placed relative to C1 (stated offsets, metres)."""
        c1 = {name: self.landmarks[('C1', name)] for name in ('ap', 'ant', 'tp', 'lam', 'sp')}
        longus_insertion = self.hyoid_points['long_cap_sklc4'][-1][1]
        self.landmarks[('skull', 'condyle')] = c1['ap'] + [0, 0, 0.008]
        self.landmarks[('skull', 'basion')] = c1['ant'] + [-0.006, 0, 0.012]
        self.landmarks[('skull', 'opisthion')] = c1['sp'] * [1, 0, 1] + [0.008, 0, 0.014]
        self.landmarks[('skull', 'jugular_process')] = c1['tp'] + [0, 0.005, 0.012]
        self.landmarks[('skull', 'basilar_rca')] = 0.5 * (longus_insertion
                                                          + self.landmarks[('skull',
                                                                            'condyle')])
        self.landmarks[('C1', 'ant_lm')] = c1['ap'] + [0.012, 0, 0]
        self.landmarks[('C2', 'dens_tip')] = (self.landmarks[('C2', 'body')] * [1, 0, 0]
                                              + [0, 0, self.origin['C1'][2] + 0.012])
        self.landmarks[('C2', 'dens_front')] = self.landmarks[('C2', 'dens_tip')] + [
            0.005, 0, -0.008]
        self.landmarks[('C2', 'dens_back')] = self.landmarks[('C2', 'dens_tip')] + [
            -0.005, 0, -0.008]
        scapula = self.hyoid_points['levator_scap'][0][1]
        self.landmarks[('T1', 'scapula_root')] = scapula + [0.0, 0.017, -0.031]
        rib = self.hyoid_points['iliocost_cerv_c5rib'][0][1]
        self.landmarks[('T1', 'rib_posterior')] = rib + [0.0, 0.0, -0.02]

    def mark(self, body, name, fixed_to=None):
        """Return (body it is fixed to, world point [m]) of landmark `name` of `body`."""
        point = self.landmarks[(body, name)]
        owner = fixed_to or ('T1' if body == 'T2' else body)
        return owner, point

    def beside(self, body, name, posterior, lateral):
        """Return (body, world point [m]) `posterior` and `lateral` [m] (right) of a landmark."""
        owner, point = self.mark(body, name)
        return owner, point + [-posterior, -lateral, 0.0]

    def hyoid(self, muscle, index, fixed_to=None):
        """Return (body, world point [m]) of HYOID path point `index` of `muscle`."""
        body, point = self.hyoid_points[muscle][index]
        return fixed_to or body, point

    def hyoid_path(self, muscle, indices=None):
        """Return the HYOID path of `muscle` (optionally only the given point indices)."""
        points = self.hyoid_points[muscle]
        indices = range(len(points)) if indices is None else indices
        return [points[i] for i in indices]


def _segments(anatomy):
    """
    Yield (muscle, segment, points, force rule) for the 129 right-side segments.

    force rule: ('hyoid', muscle, n) = F_HYOID(muscle) / n; ('hyoid_pair', (a, b), n);
    ('vivaplus', VIVA+ muscle, labels, n, note) = VIVA+ area of the labels / n;
    ('estimate', pcsa_cm2, why).
    """
    a = anatomy
    mk, hy, path = a.mark, a.hyoid, a.hyoid_path
    # sternocleidomastoid: HYOID's three heads as they are.
    for seg, src in (('sternal', 'stern_mast'), ('cleidomastoid', 'cleid_mast'),
                     ('cleidooccipital', 'cleid_occ')):
        yield 'sternocleidomastoid', seg, path(src), ('hyoid', src, 1)
    # trapezius: the clavicular line shared by the occipital and upper nuchal slips, the
    # acromial line by the lower nuchal slips and the C7 slip.
    clavicle, acromion = hy('trap_cl', 0), hy('trap_acr', 0)
    yield 'trapezius', 'occipital', path('trap_cl'), ('hyoid', 'trap_cl', 3)
    yield 'trapezius', 'nuchal_c2', [clavicle, mk('C2', 'sp')], ('hyoid', 'trap_cl', 3)
    yield 'trapezius', 'nuchal_c4', [clavicle, mk('C4', 'sp')], ('hyoid', 'trap_cl', 3)
    yield 'trapezius', 'nuchal_c5', [acromion, mk('C5', 'sp')], ('hyoid', 'trap_acr', 3)
    yield 'trapezius', 'nuchal_c6', [acromion, mk('C6', 'sp')], ('hyoid', 'trap_acr', 3)
    yield 'trapezius', 'c7', path('trap_acr'), ('hyoid', 'trap_acr', 3)
    # levator scapulae: slips to the transverse processes of C1-C4. Below its insertion each
    # slip runs down the posterior tubercles of the next vertebrae to C5, where the muscle
    # leaves the spine for the scapula (via points fixed to those vertebrae, so the path
    # stays curved in motion); a straight line from the scapula passed 2-3x too far behind
    # the lower joints.
    scapula = hy('levator_scap', 0)
    for level in ('C1', 'C2', 'C3', 'C4'):
        mark = 'tp' if level == 'C1' else 'tp_post'
        top = hy('levator_scap', 1) if level == 'C2' else mk(level, mark)
        vias = [a.beside(via, 'tp_post', *TUBERCLE_BELLY)
                for via in reversed(LEVEL_BODIES[LEVEL_BODIES.index(level) + 1:5])]
        yield ('levator_scapulae', level.lower(), [scapula, *vias, top],
               ('hyoid', 'levator_scap', 4))
    # rhomboid minor: VIVA+'s two elements (from C6 and C7) in one segment.
    yield ('rhomboid_minor', 'c7', [mk('T1', 'scapula_root'), mk('C7', 'sp_r')],
           ('vivaplus', 'rhomboid minor', 'C6-Scap + C7-Scap', 1, ''))
    # serratus posterior superior: VIVA+'s elements by spinous level (C6-R1; C7-R3 + C7-R4);
    # its T1-R4 element crosses no cervical joint (T1 carries the ribs) and is left out.
    for level, labels in (('C6', 'C6-R1'), ('C7', 'C7-R3 + C7-R4')):
        yield ('serratus_posterior_superior', level.lower(),
               [mk('T1', 'rib_posterior'), mk(level, 'sp_r')],
               ('vivaplus', 'serratus posterior superior', labels, 1, ''))
    # splenius capitis: nuchal-ligament origins C4-C6 to HYOID's upper insertion, C7-T2 to
    # its lower one. The muscle inserts on the mastoid process and on the occipital bone
    # below the lateral third of the superior nuchal line (Standring, Gray's Anatomy, 41st
    # ed., ch. 43); HYOID's insertions lie on the nuchal line only, 35-57 mm behind the
    # mastoid. One line of action per segment takes the middle of that footprint: halfway
    # between HYOID's point and the mastoid (HYOID's sternocleidomastoid insertion).
    mastoid = hy('stern_mast', 1)[1]
    for level in ('C4', 'C5', 'C6', 'C7', 'T1', 'T2'):
        if level == 'C6':
            origin = hy('splen_cap_sklc6', 0)
        elif level == 'T1':
            origin = hy('splen_cap_sklthx', 0)
        else:
            origin = mk(level, 'sp_r')
        nuchal_line = hy('splen_cap_sklc6' if level in ('C4', 'C5', 'C6')
                         else 'splen_cap_sklthx', 1)
        insertion = ('skull', 0.5 * (nuchal_line[1] + mastoid))
        yield ('splenius_capitis', level.lower(), [origin, insertion],
               ('hyoid_pair', ('splen_cap_sklc6', 'splen_cap_sklthx'), 6))
    # splenius cervicis: from the upper thoracic spinous processes up the posterior tubercles
    # of C6-C4 to its slips on C1-C3 (via points as for levator scapulae).
    thorax = hy('splen_cerv_c3thx', 0)
    for level in ('C1', 'C2', 'C3'):
        mark = 'tp' if level == 'C1' else 'tp_post'
        top = hy('splen_cerv_c3thx', 1) if level == 'C3' else mk(level, mark)
        vias = [a.beside(via, 'tp_post', *TUBERCLE_BELLY)
                for via in reversed(LEVEL_BODIES[LEVEL_BODIES.index(level) + 1:6])]
        yield ('splenius_cervicis', level.lower(), [thorax, *vias, top],
               ('hyoid', 'splen_cerv_c3thx', 3))
    # semispinalis capitis: articular-process origins C4-C6, transverse origins C7-T2.
    for level in ('C4', 'C5', 'C6', 'C7', 'T1', 'T2'):
        if level == 'C5':
            origin = hy('semi_cap_sklc5', 0)
        elif level == 'T1':
            origin = hy('semi_cap_sklthx', 0)
        elif level == 'T2':
            origin = ('T1', hy('semi_cap_sklthx', 0)[1]
                      - (a.origin['C6'] - a.origin['C7']))
        else:
            origin = mk(level, 'ap' if level in ('C4', 'C6') else 'tp')
        insertion = hy('semi_cap_sklc5' if level in ('C4', 'C5', 'C6') else 'semi_cap_sklthx', 1)
        yield ('semispinalis_capitis', level.lower(), [origin, insertion],
               ('hyoid_pair', ('semi_cap_sklc5', 'semi_cap_sklthx'), 6))
    # semispinalis cervicis: from the upper thoracic transverse processes to the spinous
    # processes of C2-C6, lying on multifidus in the vertebral groove between the spinous and
    # articular processes of the vertebrae it passes (via points there, fixed to them); a
    # straight line from T1 to the spinous tip passed behind the groove, over the tips.
    thorax = hy('semi_cerv_c3thx', 0)
    for level in ('C2', 'C3', 'C4', 'C5', 'C6'):
        top = hy('semi_cerv_c3thx', 1) if level == 'C3' else mk(level, 'sp_r')
        vias = [mk(via, 'groove')
                for via in reversed(LEVEL_BODIES[LEVEL_BODIES.index(level) + 1:7])]
        yield ('semispinalis_cervicis', level.lower(), [thorax, *vias, top],
               ('hyoid', 'semi_cerv_c3thx', 5))
    # multifidus cervicis: articular process of the lower vertebra to the spinous process
    # 2 and 3 levels up (one 4-level fascicle T1-C4). PCSA: VIVA+'s multifidus area at each
    # insertion level, shared by the project's fascicles inserting there.
    fascicles = (('C4', 'C2'), ('C5', 'C3'), ('C5', 'C2'), ('C6', 'C4'), ('C6', 'C3'),
                 ('C7', 'C5'), ('C7', 'C4'), ('T1', 'C6'), ('T1', 'C5'), ('T1', 'C4'),
                 ('T2', 'C7'), ('T2', 'C6'))
    for lower, upper in fascicles:
        sharing = sum(1 for _, top in fascicles if top == upper)
        yield ('multifidus_cervicis', f'{lower}_{upper}'.lower(),
               [mk(lower, 'ap'), mk(upper, 'sp_r')],
               ('vivaplus', 'multifidus cervicis', f'insertion {upper}', sharing, ''))
    levels = ['C2', 'C3', 'C4', 'C5', 'C6', 'C7', 'T1']
    for lower, upper in zip(levels[1:], levels):
        yield ('rotatores_breves', f'{lower}_{upper}'.lower(), [mk(lower, 'ap'), mk(upper, 'lam')],
               ('estimate', 0.1, 'short fascicle between adjacent laminae'))
    for lower, upper in zip(levels[2:], levels):
        yield ('rotatores_longi', f'{lower}_{upper}'.lower(), [mk(lower, 'ap'), mk(upper, 'lam')],
               ('estimate', 0.1, 'fascicle spanning two levels'))
    for lower, upper in (('T1', 'C2'), ('T2', 'C3')):
        yield ('spinalis_cervicis', f'{lower}_{upper}'.lower(),
               [mk(lower, 'sp_r'), mk(upper, 'sp_r')],
               ('estimate', 0.25, 'thin, often absent muscle'))
    for lower, upper in zip(levels[1:], levels):
        yield ('interspinalis_cervicis', f'{lower}_{upper}'.lower(),
               [mk(lower, 'sp_r'), mk(upper, 'sp_r')],
               ('vivaplus', 'interspinales cervicis', *_viva_level(upper, lower)))
    chain_levels = ['C1'] + levels
    for part, mark in (('intertransversarii_anteriores', 'tp_ant'),
                       ('intertransversarii_posteriores', 'tp_post')):
        for lower, upper in zip(chain_levels[1:], chain_levels):
            top = mk(upper, 'tp') if upper == 'C1' else mk(upper, mark)
            yield (part, f'{lower}_{upper}'.lower(), [mk(lower, mark), top],
                   ('vivaplus', f'{part.replace("_", " ")} cervicis',
                    *_viva_level(upper, lower)))
    # longissimus capitis (C4-C7 articular processes to the mastoid) and cervicis.
    mastoid = hy('longissi_cap_sklc6', 1)
    for level in ('C4', 'C5', 'C6', 'C7'):
        origin = hy('longissi_cap_sklc6', 0) if level == 'C6' else mk(level, 'ap')
        yield ('longissimus_capitis', level.lower(), [origin, mastoid],
               ('hyoid', 'longissi_cap_sklc6', 4))
    thoracic = path('longissi_cerv_c4thx', [0, 1, 2, 3])
    for level in ('C2', 'C3', 'C4', 'C5', 'C6'):
        top = hy('longissi_cerv_c4thx', 4) if level == 'C4' else mk(level, 'tp_post')
        yield ('longissimus_cervicis', level.lower(), thoracic + [top],
               ('hyoid', 'longissi_cerv_c4thx', 5))
    ribs = path('iliocost_cerv_c5rib', [0, 1])
    for level in ('C4', 'C5', 'C6'):
        top = hy('iliocost_cerv_c5rib', 2) if level == 'C5' else mk(level, 'tp_post')
        yield ('iliocostalis_cervicis', level.lower(), ribs + [top],
               ('hyoid', 'iliocost_cerv_c5rib', 3))
    for muscle, src in (('rectus_capitis_posterior_major', 'rectcap_post_maj'),
                        ('rectus_capitis_posterior_minor', 'rectcap_post_min'),
                        ('obliquus_capitis_superior', 'obl_cap_sup'),
                        ('obliquus_capitis_inferior', 'obl_cap_inf')):
        yield muscle, 'all', path(src), ('hyoid', src, 1)
    # VIVA+ gives rectus capitis anterior 8.0 mm^2, a tenth of its lateralis (78.3): used as
    # it is (no open source to overrule it); its effect on strength is reported by
    # neck_muscle_allocator.strength_rules (variant with RCA = RCL).
    yield ('rectus_capitis_anterior', 'all', [mk('C1', 'ant_lm'), mk('skull', 'basilar_rca')],
           ('vivaplus', 'rectus capitis anterior', 'S-C1', 1, ''))
    yield ('rectus_capitis_lateralis', 'all', [mk('C1', 'tp'), mk('skull', 'jugular_process')],
           ('vivaplus', 'rectus capitis lateralis', 'S-C1', 1, ''))
    # longus capitis: anterior tubercles C3-C6 along HYOID's path to the basilar occiput.
    capitis = path('long_cap_sklc4')
    for level in ('C3', 'C4', 'C5', 'C6'):
        if level == 'C3':
            points = capitis[1:]
        elif level == 'C4':
            points = capitis
        elif level == 'C5':
            points = [mk('C5', 'tp_ant')] + capitis
        else:
            points = [mk('C6', 'tp_ant'), mk('C5', 'tp_ant')] + capitis
        yield 'longus_capitis', level.lower(), points, ('hyoid', 'long_cap_sklc4', 4)
    # longus colli: each HYOID line shared by three segments of its part.
    vertical = path('long_col_c1thx')
    for name, points in (('vertical_t1_c2', vertical[:7]), ('vertical_t1_c3', vertical[:6]),
                         ('vertical_c7_c4', vertical[1:5])):
        yield 'longus_colli', name, points, ('hyoid', 'long_col_c1thx', 3)
    inferior = path('long_col_c5thx')
    for name, end in (('inferior_oblique_c7', 6), ('inferior_oblique_c6', 7),
                      ('inferior_oblique_c5', 8)):
        yield 'longus_colli', name, inferior[:end], ('hyoid', 'long_col_c5thx', 3)
    superior = path('long_col_c1c5')
    for name, points in (('superior_oblique_c5', superior),
                         ('superior_oblique_c4', superior[1:]),
                         ('superior_oblique_c3', [mk('C3', 'tp_ant')] + superior[2:])):
        yield 'longus_colli', name, points, ('hyoid', 'long_col_c1c5', 3)
    # scaleni: HYOID's rib attachment to the tubercles of their levels.
    for muscle, src, mark, tops in (('scalenus_anterior', 'scalenus_ant', 'tp_ant',
                                     ('C3', 'C4', 'C5', 'C6')),
                                    ('scalenus_medius', 'scalenus_med', 'tp_post',
                                     ('C2', 'C3', 'C4', 'C5', 'C6', 'C7')),
                                    ('scalenus_posterior', 'scalenus_post', 'tp_post',
                                     ('C5', 'C6', 'C7'))):
        rib = hy(src, 0)
        hyoid_top_body = a.hyoid_points[src][1][0]
        for level in tops:
            top = hy(src, 1) if level == hyoid_top_body else mk(level, mark)
            yield muscle, level.lower(), [rib, top], ('hyoid', src, len(tops))
    # hyoid muscles, attached to the skull.
    for muscle, src in (('sternohyoid', 'Sterno_hyoid'), ('sternothyroid', 'SternoThyroid'),
                        ('omohyoid', 'Omo_hyoid')):
        yield muscle, 'all', [hy(src, 1), hy(src, 0, fixed_to='skull')], ('hyoid', src, 1)
    yield ('thyrohyoid', 'all', [hy('SternoThyroid', 0, fixed_to='C5'),
                                 hy('Sterno_hyoid', 0, fixed_to='skull')],
           ('estimate', 0.5, 'small strap muscle, about a third of sternothyroid; not in VIVA+; '
            'Pearson et al. 2012 (Dysphagia 27:445) give 0.49 cm^2 for its superior unit force '
            'vector, a lower bound'))


def _viva_level(upper, lower):
    """Return (VIVA+ segment label, sharing, note) of a one-level element upper-lower."""
    if lower == 'T1':
        return 'C6-C7', 1, 'estimate: VIVA+ has no C7-T1 element; area of its C6-C7'
    return f'{upper}-{lower}', 1, ''


def read_vivaplus(path=VIVAPLUS_TABLE):
    """Return {(VIVA+ muscle, segment label): area [m^2]} of the right side."""
    rows = read_table(path, ['muscle', 'segment', 'side', 'area_mm2'])
    return {(row['muscle'], row['segment']): float(row['area_mm2']) * 1e-6
            for row in rows if row['side'] == 'R'}


def vivaplus_area(table, muscle, labels):
    """
    Return the summed VIVA+ area [m^2] of `labels` ('C1-C2 + C2-C3', or 'insertion C4').

    'insertion L' sums every element of the muscle whose label starts at level L.
    """
    if labels.startswith('insertion '):
        level = labels.split()[1]
        keys = [key for key in table if key[0] == muscle and key[1].startswith(f'{level}-')]
    else:
        keys = [(muscle, label) for label in labels.split(' + ')]
    missing = [key for key in keys if key not in table]
    if not keys or missing:
        raise ModelDataError(f'{VIVAPLUS_TABLE.name}: no element {missing or labels!r} of '
                             f'{muscle!r}')
    return sum(table[key] for key in keys)


def segment_pcsa(anatomy, strength_rule=DEFAULT_STRENGTH_RULE):
    """
    Return [(muscle, segment, points, PCSA [m^2], source)] of the 129 right-side segments.

    strength_rule (see STRENGTH_RULES): 'hyoid' (the model's), 'hyoid_plus60' (the +60 %
    of de Bruijn 2016 on top of HYOID's scaled strengths), 'vivaplus' (every muscle VIVA+
    has from VIVA+, its total area shared equally by the project's segments of the muscle;
    the rest as in 'hyoid').
    """
    if strength_rule not in STRENGTH_RULES:
        raise ValueError(f'unknown strength rule {strength_rule!r}; one of {STRENGTH_RULES}')
    viva = read_vivaplus()
    segments = list(_segments(anatomy))
    counts = {}
    for muscle, *_ in segments:
        counts[muscle] = counts.get(muscle, 0) + 1
    result = []
    for muscle, segment, points, rule in segments:
        if rule[0] == 'hyoid':
            force = anatomy.hyoid_force[rule[1]] / rule[2]
            pcsa = force / SIGMA_MAX
            source = (f'{HYOID_SOURCE} {rule[1]}: F = {anatomy.hyoid_force[rule[1]]:.4g} N '
                      f'shared by {rule[2]}')
        elif rule[0] == 'hyoid_pair':
            total = sum(anatomy.hyoid_force[m] for m in rule[1])
            pcsa = total / rule[2] / SIGMA_MAX
            source = f'{HYOID_SOURCE} {" + ".join(rule[1])}: F = {total:.4g} N shared by {rule[2]}'
        elif rule[0] == 'vivaplus':
            _, viva_muscle, labels, sharing, note = rule
            pcsa = vivaplus_area(viva, viva_muscle, labels) / sharing
            source = (f'{note + "; " if note else ""}{VIVAPLUS_SOURCE} {viva_muscle} {labels}'
                      + (f' shared by {sharing}' if sharing > 1 else ''))
        else:
            pcsa = rule[1] * 1e-4
            source = f'estimate: {rule[2]}'
        if strength_rule == 'hyoid_plus60' and muscle in ENLARGED_MUSCLES:
            pcsa *= FLEXOR_PCSA_FACTOR
            source += '; PCSA +60 % (de Bruijn 2016)'
        if strength_rule == 'vivaplus' and muscle in VIVAPLUS_MUSCLES and rule[0] != 'vivaplus':
            names = VIVAPLUS_MUSCLES[muscle]
            total = sum(area for (name, label), area in viva.items() if name in names
                        and (name, label) not in VIVAPLUS_NOT_CERVICAL)
            pcsa = total / counts[muscle]
            source = f'{VIVAPLUS_SOURCE} {" + ".join(names)}: total shared by {counts[muscle]}'
        if muscle in PATH_NOTES:
            source += f'; {PATH_NOTES[muscle]}'
        if rule[0] == 'hyoid' and rule[1] in INLET_MUSCLES:
            endplate, sternum = anatomy.inlet
            source += '; ' + INLET_NOTE.format(
                shift=1e3 * np.linalg.norm(anatomy.inlet_shift),
                hyoid=1e3 * np.linalg.norm(sternum - endplate))
        result.append((muscle, segment, points, pcsa, source))
    return result


def follower_path(points, anatomy):
    """
    Return `points` [(body, world point [m])] with a via point on every vertebra it spans.

    Each straight piece between consecutive points on bodies a and b of CHAIN gets, for every
    body strictly between them, the point where the piece crosses that vertebra's mid-height
    (halfway between its own joint and the next one up), fixed to that vertebra. In neutral
    the points lie on the line, so lengths and moment arms do not change; under motion the
    path follows the spine (de Bruijn 2016 section 3: via points fixed to intermediate
    vertebrae, so that paths stay curved; Suderman and Vasavada 2012). Without them a muscle
    spanning several joints pulls along a fixed chord, a compression the soft ligamentous
    spine cannot carry (it buckles under about 10 N in vitro, Panjabi et al. 1998, Clin
    Biomech 13:11); a path through the vertebrae acts as a follower load, which the spine
    carries (Patwardhan et al. 2000, Spine 25:1548). Pieces that do not cross a mid-height
    (running below or above it) get no point there.
    """
    index = {body: i for i, body in enumerate(CHAIN)}
    mid_height = {body: 0.5 * (anatomy.origin[body][2] + anatomy.origin[above][2])
                  for body, above in zip(CHAIN[1:-1], CHAIN[2:])}
    path = [points[0]]
    for (body_a, start), (body_b, end) in zip(points, points[1:]):
        low, high = sorted((index[body_a], index[body_b]))
        vias = []
        for body in CHAIN[low + 1:high]:
            rise = end[2] - start[2]
            t = (mid_height[body] - start[2]) / rise if abs(rise) > 1e-9 else -1.0
            if 0.0 < t < 1.0:
                vias.append((t, body, start + t * (end - start)))
        path += [(body, point) for _, body, point in sorted(vias, key=lambda v: v[0])]
        path.append((body_b, end))
    return path


def segment_rows(anatomy, strength_rule=DEFAULT_STRENGTH_RULE):
    """Return the muscle_segments.csv rows (dicts), one per path point, right side only."""
    rows = []
    for muscle, segment, points, pcsa, source in segment_pcsa(anatomy, strength_rule):
        curved = follower_path(points, anatomy)
        if len(curved) > len(points):
            source += f'; {FOLLOWER_NOTE}'
        points = curved
        name = f'{muscle}_{segment}'
        world = np.array([p[1] for p in points])
        length = float(np.linalg.norm(np.diff(world, axis=0), axis=1).sum())
        mass = MUSCLE_DENSITY * pcsa * length
        for index, (body, point) in enumerate(points):
            local = point - anatomy.origin[body]
            rows.append({'segment': name, 'muscle': muscle, 'point': index, 'body': body,
                         'x': f'{local[0]:.6f}', 'y': f'{local[1]:.6f}',
                         'z': f'{local[2]:.6f}', 'pcsa_m2': f'{pcsa:.6e}',
                         'mass_kg': f'{mass:.6e}', 'source': source})
    return rows


# Ligament types: axial rigidity EA [N] below and beyond the transition strain, and the
# transition strain; EA = elastic modulus x cross-sectional area of a cervical FE model, which
# a line element reproduces whatever its length.
#  * ALL, PLL, LF, ISL: bilinear moduli, areas and transition strains of BMC Musculoskeletal
#    Disorders 2010, 11:151 (doi:10.1186/1471-2474-11-151), Table 3 (compiled there from
#    cadaver tests): ALL 7.8 / 20 MPa, 53 mm^2, 12 %; PLL 10 / 50 MPa, 16 mm^2, 11 %;
#    LF 15 / 19.5 MPa, 67 mm^2, 6.2 %; ISL 10 / 11.6 MPa, 26 mm^2, 14 %.
#  * CL (joint capsule; not in that table): one modulus 32.9 MPa and 60 mm^2 from Journal of
#    Orthopaedic Surgery and Research 2021 (doi:10.1186/s13018-021-02237-4), Table 1.
#  * The upper-cervical membranes, tectorial membrane and alar ligaments have no source here:
#    they take the law of their lower-cervical counterpart (estimate, named in the source).
# The slack strain is the tuned parameter (see passive.py and the Panjabi verification).
_BMC_2010 = 'BMC Musculoskelet Disord 2010 11:151 Table 3'
_JOSR_2021 = 'J Orthop Surg Res 2021 doi:10.1186/s13018-021-02237-4 Table 1'
_ALL_LAW = (7.8 * 53.0, 20.0 * 53.0, 0.12)
_PLL_LAW = (10.0 * 16.0, 50.0 * 16.0, 0.11)
_ISL_LAW = (10.0 * 26.0, 11.6 * 26.0, 0.14)
_CL_LAW = (32.9 * 60.0, 32.9 * 60.0, 0.10)  # one modulus: the transition is immaterial
LIGAMENT_TYPES = {
    'ALL': (*_ALL_LAW, f'{_BMC_2010} (ALL)'),
    'PLL': (*_PLL_LAW, f'{_BMC_2010} (PLL)'),
    'LF': (15.0 * 67.0, 19.5 * 67.0, 0.062, f'{_BMC_2010} (ligamentum flavum)'),
    'ISL': (*_ISL_LAW, f'{_BMC_2010} (interspinous)'),
    'CL': (*_CL_LAW, f'{_JOSR_2021} (capsular ligament)'),
    'AAOM': (*_ALL_LAW, 'estimate: as ALL'),
    'PAOM': (*_ISL_LAW, 'estimate: as ISL'),
    'AAAL': (*_ALL_LAW, 'estimate: as ALL'),
    'PAAL': (*_ISL_LAW, 'estimate: as ISL'),
    'TM': (*_PLL_LAW, 'estimate: as PLL (tectorial membrane continues the PLL)'),
    'ALAR': (*_CL_LAW, 'estimate: as the joint capsules'),
}
SLACK_STRAIN = 0.10  # tuned: ligaments engage beyond the Panjabi 1 N m range (passive.py)
# Tuned for the upper ligaments once the C2-C1 and C1-C0 laws bear compression (passive.py):
# a joint that can no longer sink under its ligaments stretches them further, and with the
# C2-C1 slack at 25 % (the value before) the capsules held C1-C2 axial rotation to 46.1 deg
# left+right against Panjabi's 56.7 (SD 4.8); 35 % gave 50.2, 50 % gives 55.4. With 10 % at
# C1-C0, C0-C1 flexion-extension reached 21.4 deg against 27.4 (3.7); 20 % gave 26.5 about
# HYOID's C1-C0 centre. About Chancey's centre (8.5 mm further back, 3 mm higher: see
# upper_joint_centres) the anterior membrane is further from the axis and 20 % held
# extension to 13.9 deg (21.1 in all); 35 % gives 17.8 (25.0), 60 % 18.1 (25.3). The
# atlanto-axial capsules are the laxest of the spine (about 40 deg of rotation each way).
ATLANTOAXIAL_SLACK_STRAIN = 0.5
OCCIPITAL_SLACK_STRAIN = 0.35
FACET_ANGLE = np.radians(45.0)  # inclination of C2-T1 facets to the transverse plane
FACET_LEVER = 0.01  # [m] strut length along the facet normal
# [m] clearance of the C2-T1 facets before contact (estimate: with no clearance the 45 deg
# facets would stop extension at once; 0.5 mm lets them engage near the end of the Panjabi
# 1 N m range). The load-bearing C0-C1 and C1-C2 joints have none.
FACET_GAP = 0.0005
ANDERST_TABLE = DATA_DIR / 'validation' / 'icr_anderst2013.csv'
CHANCEY_TABLE = DATA_DIR / 'validation' / 'icr_anderst2013_chancey2007_long.csv'
ANDERST_LEVELS = {'T1_C7': None, 'C7_C6': 'C7-C6', 'C6_C5': 'C6-C5', 'C5_C4': 'C5-C4',
                  'C4_C3': 'C4-C3', 'C3_C2': 'C3-C2'}


def anderst_mean_offset(path=ANDERST_TABLE):
    """
    Return Anderst et al. 2013's ICR averaged over C7-C6 ... C3-C2 [m] (anterior, superior).

    The offset is relative to the geometric centre of the lower vertebral body, in its
    mid-sagittal plane (Anderst's frame). One vector for all five levels.
    """
    rows = read_table(path, ['joint', 'superior_mean_mm', 'anterior_mean_mm'])
    levels = [row for row in rows if row['joint'] in ANDERST_LEVELS.values()]
    if len(levels) != 5:
        raise ValueError(f'{path}: expected the five levels C7-C6 ... C3-C2')
    anterior = np.mean([float(row['anterior_mean_mm']) for row in levels])
    superior = np.mean([float(row['superior_mean_mm']) for row in levels])
    return 1e-3 * anterior, 1e-3 * superior


def chancey_offsets(path=CHANCEY_TABLE):
    """
    Return {joint: (anterior, superior) [m]} of Chancey et al. 2007's centres of rotation.

    C1_skull (OC-C1) and C2_C1 (C1-C2): the mean in vitro sagittal-plane centre of rotation
    relative to the centroid of the occipital condylar surface (both given from the external
    auditory meatus in that study, so their difference is frame-free up to the head's
    pitch).
    """
    # Not read_table: the table's area and length rows have no direction.
    with open(path, newline='') as handle:
        values = {(row['level'], row['direction']): float(row['value'])
                  for row in csv.DictReader(handle)
                  if row['study'] == 'Chancey2007' and row['direction']}
    offsets = {}
    for joint, level in (('C1_skull', 'C0-C1 (OC-C1)'), ('C2_C1', 'C1-C2')):
        try:
            offsets[joint] = tuple(
                1e-3 * (values[(level, axis)] - values[('occipital condyle', axis)])
                for axis in ('anterior', 'superior'))
        except KeyError as missing:
            raise ValueError(f'{path}: Chancey2007 row {missing} is missing') from None
    return offsets


def upper_joint_centres(anatomy, offsets=None):
    """
    Return {'C2_C1': point, 'C1_skull': point} [m, T1 frame]: the upper joints' centres.

    C1-C0: the centre of the atlas's superior facet (the condyles' seat, in the mid-sagittal
    plane) plus Chancey et al. 2007's offset of the OC-C1 centre of rotation from the
    condylar centroid. C2-C1: HYOID's (the C1 frame origin). Chancey's C1-C2 centre, placed
    the same way, lies in the C2 body 14 mm below the dens's contact with the anterior arch
    of C1: rotating about it drives the arch into the dens (the dens struts then stop
    flexion at 2.6 deg at 1 N m against Panjabi's 12.3), so it is not used.
    """
    seat = anatomy.mark('C1', 'sup_facet')[1] * [1.0, 0.0, 1.0]
    forward, up = (offsets or chancey_offsets())['C1_skull']
    return {'C2_C1': anatomy.origin['C1'], 'C1_skull': seat + [forward, 0.0, up]}


def joint_centre_rows(anatomy):
    """
    Return the joint_centres.csv rows: the centre of each joint's 6-DOF law.

    In this model the flexion-extension ICR of a lower joint sits where its 6-DOF law is
    centred (the point about which the three hinges rotate): moving that point moves the ICR
    by the same amount to within 0.5 mm, and the facets (0.5 mm clearance) and ligaments
    (10 % slack) do not engage in the ICR protocol. HYOID's joint centres, the body frame
    origins, lie 5-9 mm posterior of the lower body's centre at C6-C3 (near its posterior
    wall), which put the model's ICRs 3-6 mm posterior of Anderst 2013's in vivo ICRs.
    Rule: every disc joint (T1-C7 ... C3-C2) is centred at the lower body's centre plus one
    offset, Anderst's ICR averaged over the five levels (a calibration of two numbers on ten;
    the level-to-level differences stay a test). C1-C0 is centred at Chancey et al. 2007's
    in vitro centre of rotation, placed from the condyles' seat (upper_joint_centres).
    HYOID's centre, the skull frame origin, lies 8.5 mm anterior and 3 mm inferior of it,
    which lengthened every extensor's moment arm at C1-C0 and shortened every flexor's
    (Ackland 2011's rows there were 7-15 mm shorter behind the joint and 8 mm longer in
    front). C2-C1 keeps HYOID's centre (see upper_joint_centres).
    Points are given in the upper body's frame (where MuJoCo places the hinges).
    """
    anterior, superior = anderst_mean_offset()
    upper_offsets = chancey_offsets()
    upper_centres = upper_joint_centres(anatomy, upper_offsets)
    rows = []
    for lower, upper in zip(CHAIN, CHAIN[1:]):
        joint = f'{lower}_{upper}'
        if joint in ANDERST_LEVELS:
            centre = anatomy.mark(lower, 'body')[1] + [anterior, 0.0, superior]
            source = ('lower body centre + Anderst 2013 ICR averaged over C7-C6 ... C3-C2 '
                      f'({anterior * 1e3:.2f} mm anterior, {superior * 1e3:.2f} mm superior)')
        elif joint == 'C2_C1':
            centre = upper_centres[joint]
            source = f'{HYOID_SOURCE} joint centre'
        else:
            forward, up = upper_offsets[joint]
            centre = upper_centres[joint]
            source = ('atlas superior facet centre (condyle seat) + Chancey 2007 centre of '
                      f'rotation from the condylar centroid ({forward * 1e3:.1f} mm anterior, '
                      f'{up * 1e3:.1f} mm superior)')
        rows.append({'joint': joint, 'lower_body': lower, 'upper_body': upper,
                     **_xyz('', centre - anatomy.origin[upper]), 'source': source})
    return rows


def ligament_rows(anatomy):
    """Return the ligaments.csv rows: (name, type, lower body, upper body, points)."""
    mk = anatomy.mark
    rows = []

    def add(name, kind, lower, upper, side=True):
        toe_rigidity, rigidity, transition, source = LIGAMENT_TYPES[kind]
        slack = {'C2_C1_': ATLANTOAXIAL_SLACK_STRAIN, 'C1_C0_': OCCIPITAL_SLACK_STRAIN}.get(
            name[:6], SLACK_STRAIN)
        rows.append({'ligament': name, 'type': kind, 'paired': int(side),
                     'lower_body': lower[0], 'upper_body': upper[0],
                     **_xyz('lower', lower[1] - anatomy.origin[lower[0]]),
                     **_xyz('upper', upper[1] - anatomy.origin[upper[0]]),
                     'toe_rigidity_N': f'{toe_rigidity:.6g}', 'rigidity_N': f'{rigidity:.6g}',
                     'transition_strain': f'{transition:.3g}',
                     'slack_strain': f'{slack:.3g}', 'source': source})

    for lower, upper in zip(['T1', 'C7', 'C6', 'C5', 'C4', 'C3'],
                            ['C7', 'C6', 'C5', 'C4', 'C3', 'C2']):
        joint = f'{lower}_{upper}'
        add(f'{joint}_all', 'ALL', mk(lower, 'ant'), mk(upper, 'ant'), side=False)
        add(f'{joint}_pll', 'PLL', mk(lower, 'pw'), mk(upper, 'pw'), side=False)
        add(f'{joint}_isl', 'ISL', mk(lower, 'sp'), mk(upper, 'sp'), side=False)
        add(f'{joint}_lf', 'LF', mk(lower, 'lam'), mk(upper, 'lam'))
        add(f'{joint}_cl', 'CL', mk(lower, 'ap'), mk(upper, 'ap'))
    add('C2_C1_aaal', 'AAAL', mk('C2', 'ant'), mk('C1', 'ant'), side=False)
    add('C2_C1_paal', 'PAAL', mk('C2', 'lam'), mk('C1', 'lam'))
    add('C2_C1_cl', 'CL', mk('C2', 'ap'), mk('C1', 'ap'))
    add('C2_C0_tectorial', 'TM', mk('C2', 'pw'), mk('skull', 'basion'), side=False)
    add('C2_C0_alar', 'ALAR', mk('C2', 'dens_tip'), mk('skull', 'condyle'))
    add('C1_C0_aaom', 'AAOM', mk('C1', 'ant'), mk('skull', 'basion'), side=False)
    add('C1_C0_paom', 'PAOM', mk('C1', 'lam'), mk('skull', 'opisthion'))
    add('C1_C0_cl', 'CL', mk('C1', 'ap'), mk('skull', 'condyle'))
    return rows


def facet_rows(anatomy):
    """Return the facets.csv rows: contact point on the lower body, normal, lever."""
    mk = anatomy.mark
    rows = []
    tilt = np.array([-np.sin(FACET_ANGLE), 0.0, np.cos(FACET_ANGLE)])

    def add(name, lower, upper, point, normal, source, paired=True, gap=FACET_GAP):
        rows.append({'facet': name, 'paired': int(paired), 'lower_body': lower,
                     'upper_body': upper,
                     **_xyz('point', point - anatomy.origin[lower]),
                     **_xyz('normal', normal / np.linalg.norm(normal)),
                     'lever_m': f'{FACET_LEVER:.4g}', 'gap_m': f'{gap:.4g}', 'source': source})

    for lower, upper in zip(['T1', 'C7', 'C6', 'C5', 'C4', 'C3'],
                            ['C7', 'C6', 'C5', 'C4', 'C3', 'C2']):
        point = 0.5 * (mk(lower, 'ap')[1] + mk(upper, 'ap')[1])
        add(f'{lower}_{upper}_facet', lower, upper, point, tilt,
            'between the articular pillars; 45 deg facet inclination (estimate)')
    # Upper joints: the struts point at the joint centre (the centre of the condyles' cup),
    # so that rotation about it slides the surfaces instead of prying them apart.
    centres = upper_joint_centres(anatomy)
    condyle = mk('skull', 'condyle')[1]
    for part, shift in (('anterior', 0.008), ('posterior', -0.008)):
        point = condyle + [shift, 0, -0.004]
        add(f'C1_C0_condyle_{part}', 'C1', 'skull', point, centres['C1_skull'] - point,
            'lateral mass of C1 under the occipital condyle; normal towards the C1-C0 centre',
            gap=0.0)
    point = mk('C1', 'ap')[1] + [0, 0, -0.006]
    add('C2_C1_lateral', 'C2', 'C1', point, centres['C2_C1'] - point,
        'lateral atlanto-axial joint under the C1 lateral mass; normal towards the C2-C1 centre',
        gap=0.0)
    add('C2_C1_dens_anterior', 'C2', 'C1', mk('C2', 'dens_front')[1],
        np.array([1.0, 0.0, 0.0]), 'dens against the anterior arch of C1 (median joint)',
        paired=False)
    add('C2_C1_dens_posterior', 'C2', 'C1', mk('C2', 'dens_back')[1],
        np.array([-1.0, 0.0, 0.0]), 'dens against the transverse ligament of C1',
        paired=False)
    return rows


def landmark_rows(anatomy):
    """Return the vertebra_landmarks.csv rows (landmark in the frame of its body)."""
    rows = []
    for (body, name), point in sorted(anatomy.landmarks.items()):
        owner = 'T1' if body == 'T2' else body
        local = point - anatomy.origin[owner]
        rows.append({'body': owner, 'vertebra': body, 'landmark': name, **_xyz('', local)})
    return rows


def _xyz(prefix, vector):
    key = f'{prefix}_' if prefix else ''
    return {f'{key}{axis}': f'{value:.6f}' for axis, value in zip('xyz', vector)}


def _render(rows, comment):
    out = io.StringIO()
    out.write(f'# {CREDIT}\n# {comment}\n')
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator='\n')
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def segmentation_markdown(anatomy):
    """Return the segmentation table of the model README (one row per segment)."""
    lines = ['# Muscle segmentation (generated by neck_sim.segmentation: do not edit)', '',
             'Right side; the left side mirrors it. 34 muscles, 129 segments per side. '
             'Attachments: body of each path point, origin first. Strength rule '
             f'{DEFAULT_STRENGTH_RULE!r}.',
             '', '| muscle | segment | path (bodies) | PCSA (cm^2) | F_max (N) | mass (g) | '
             'source |', '|---|---|---|---|---|---|---|']
    rows = segment_rows(anatomy)
    segments = {}
    for row in rows:
        segments.setdefault(row['segment'], []).append(row)
    muscles = []
    for name, points in segments.items():
        first = points[0]
        if first['muscle'] not in muscles:
            muscles.append(first['muscle'])
        pcsa = float(first['pcsa_m2'])
        lines.append(f'| {first["muscle"]} | {name[len(first["muscle"]) + 1:]} | '
                     f'{" - ".join(p["body"] for p in points)} | {pcsa * 1e4:.3f} | '
                     f'{pcsa * SIGMA_MAX:.1f} | {float(first["mass_kg"]) * 1e3:.2f} | '
                     f'{first["source"]} |')
    lines += ['', f'{len(muscles)} muscles, {len(segments)} segments per side.', '']
    return '\n'.join(lines)


def render_tables(data_dir=DATA_DIR):
    """Return {file name: text} of the generated tables."""
    anatomy = Anatomy(data_dir)
    frame = 'Frame: body frame (axes of T1: x anterior, y left, z superior), metres. '
    return {
        'vertebra_landmarks.csv': _render(landmark_rows(anatomy), frame + 'Right-side '
                                          'landmarks; T2 is fixed to T1.'),
        'muscle_segments.csv': _render(segment_rows(anatomy), frame + 'Right side; the '
                                       'left side is the mirror image (y -> -y). PCSA m^2, '
                                       'mass kg.'),
        'ligaments.csv': _render(ligament_rows(anatomy), frame + 'paired = 1: mirrored to '
                                 'the left. Force: bilinear in strain (passive.py).'),
        'facets.csv': _render(facet_rows(anatomy), frame + 'Compression-only contact at '
                              'twice the disc compression stiffness; right side, mirrored.'),
        'joint_centres.csv': _render(joint_centre_rows(anatomy), frame + 'x, y, z: centre '
                                     "of the joint's 6-DOF law (its hinges' point) in the "
                                     'upper body frame.'),
        'SEGMENTATION.md': segmentation_markdown(anatomy),
    }


def main(argv=None):
    """Write (or with --check, compare) the generated tables in neck_sim/data."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--check', action='store_true', help='fail if a table is stale')
    parser.add_argument('--data-dir', default=str(DATA_DIR))
    args = parser.parse_args(argv)
    stale = []
    try:  # every table is rendered before any is written: an error leaves them all as they are
        tables = render_tables(args.data_dir)
    except (ModelDataError, OSError, ValueError) as error:
        print(f'segmentation: {error}', file=sys.stderr)
        return 2
    for name, text in tables.items():
        path = pathlib.Path(args.data_dir) / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(name)
        else:
            path.write_text(text)
            print(f'wrote {path}')
    if stale:
        print(f'stale tables: {stale}; run python -m neck_sim.segmentation', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
