"""
The passive spine: intervertebral laws, ligaments and facet contact, vectorized.

Every law here is a plain numpy function of joint coordinates or tendon lengths, evaluated for
all elements at once each step (no loop per element).

Intervertebral laws (one 6-DOF law per joint, coordinates of the child body relative to the
parent: tx anterior, ty left, tz superior [m]; rx right lateral bending, ry flexion, rz left
axial rotation [rad]):

  * discs T1-C7 ... C3-C2, de Bruijn et al. 2016 Table 1: shear 62 N/mm anterior, 50 N/mm
    posterior, 73 N/mm lateral [35]; tension 68 N/mm [73]; compression nonlinear from 822 to
    2931 N/mm [9, 36], here a stiffness rising linearly with compression from 822 N/mm at
    0 to 2931 N/mm at 1 mm, constant beyond (the shape is the project's choice: it passes
    1490 N/mm at 0.32 mm, inside the 822-1490 N/mm working range the paper quotes);
  * rotations: below 1 N m an exponential curve M = M1 (exp(b|th|) - 1) / (exp(b th1) - 1)
    through the Panjabi et al. 2001 rotation at M1 = 1 N m (one side: half of the published
    left+right or flexion+extension total, except C0-C1 and C1-C2 flexion/extension, which the
    abstract gives per direction), continued linearly above 1 N m with slope K, which is
    Table 1's 18.91 N m/rad (lateral bending) and 24.06 N m/rad (axial rotation) [35] and
    3 M1/th1 for flexion-extension (stiffening law, [8] is not open); where the Table 1
    slope is below the secant M1/th1 (exponential curve impossible) the slope is 1.05 M1/th1.
    The curve's b follows from the slope K at th1 (C1 continuity);
  * C2-C1 and C1-C0 have no disc. The spec gives them ligaments and facets only; this model
    also gives them a lumped ligament-capsule law of the same form (Panjabi rotations, with
    K = 2 M1/th1, and Table 1's shear, tension and compression stiffness), because its
    ligament and facet geometry is estimated, not measured (a stated deviation, see the model
    README). The compression term makes them load-bearing, as the lateral atlanto-axial and
    atlanto-occipital joints are (they carry the head's weight and the muscles' compression
    to the spine): with the nearly horizontal facet struts alone, 100 N on the skull
    shortened C2-C1 by 12.8 mm and 300 N by 23 mm, against 0.2 mm per disc below. Their
    compression stiffness is not measured; the disc law is an estimate of the right order
    (articular cartilage joints of about the disc's area). Their shear is Table 1's too,
    although it is not a disc's: the occipital condyles sit in the concave superior facets
    of the atlas, and the dens is held against the atlas's anterior arch by the transverse
    ligament and lies between its lateral masses. With Table 1's shear (50-73 N/mm) C1-C0
    slides 3.6 mm forward under the extension MVC, carrying 223 N. The study option
    upper_shear='contact' gives them the project's cartilage-contact stiffness instead, that
    of the facets (FACET_FACTOR x Table 1's initial compression stiffness, 1644 N/mm,
    UPPER_SHEAR), in both shear directions: see the model README for what it changes and
    why it is not the default;
  * T1-C7 (not tested by Panjabi) takes the C6-C7 values.

Ligaments (tension-only, bilinear elastic as in the cervical FE literature): strain
e = L / Ls - 1 relative to the slack length Ls = L0 (1 + slack), L0 the neutral length; force
EA_toe e for 0 < e < e_t, EA_toe e_t + EA (e - e_t) beyond, with the axial rigidities EA_toe and
EA [N] (small- and large-strain modulus times cross-sectional area) of ligaments.csv.
Facets (compression-only struts along the facet normal): penetration d = L0 - L - gap; force
twice the disc compression law (de Bruijn et al. 2016: facet stiffness twice the disc's).
"""

import csv
import dataclasses

from neck_sim.model_builder import DATA_DIR
import numpy as np

JOINTS = ['T1_C7', 'C7_C6', 'C6_C5', 'C5_C4', 'C4_C3', 'C3_C2', 'C2_C1', 'C1_C0']
DISC_JOINTS = JOINTS[:6]
# Panjabi level of each joint (T1-C7 takes C6-C7: not tested by Panjabi).
PANJABI_LEVEL = {'T1_C7': 'C6-C7', 'C7_C6': 'C6-C7', 'C6_C5': 'C5-C6', 'C5_C4': 'C4-C5',
                 'C4_C3': 'C3-C4', 'C3_C2': 'C2-C3', 'C2_C1': 'C1-C2', 'C1_C0': 'C0-C1'}
SHEAR_ANTERIOR = 62.0e3  # [N/m] Table 1 [35]
SHEAR_POSTERIOR = 50.0e3
SHEAR_LATERAL = 73.0e3
TENSION = 68.0e3  # [N/m] Table 1 [73]
COMPRESSION_INITIAL = 822.0e3  # [N/m] Table 1 [9, 36]
COMPRESSION_FINAL = 2931.0e3
COMPRESSION_RANGE = 1.0e-3  # [m] over which the stiffness rises (project choice)
LATERAL_BENDING_SLOPE = 18.91  # [N m/rad] Table 1 [35], above 1 N m
AXIAL_ROTATION_SLOPE = 24.06  # [N m/rad] Table 1 [35], above 1 N m
FLEXION_SLOPE_RATIO = 3.0  # K th1 / M1 for flexion-extension (project choice)
UPPER_SLOPE_RATIO = 2.0  # K th1 / M1 for the lumped C2-C1 and C1-C0 laws (project choice)
MIN_SLOPE_RATIO = 1.05
REFERENCE_MOMENT = 1.0  # [N m]
FACET_FACTOR = 2.0  # facet stiffness / disc compression stiffness (de Bruijn 2016)
# [N/m] shear of the synovial C2-C1 and C1-C0 joints as cartilage contact, as the facets
# (study option upper_shear='contact')
UPPER_SHEAR = FACET_FACTOR * COMPRESSION_INITIAL
UPPER_SHEAR_MODES = ('disc', 'contact')
# Stiffening of motion segments under axial compressive preload: the diagonal stiffness terms
# of intact motion segments rose on average 2.2 and 2.9 times with 200 and 400 N (Gardner-Morse
# and Stokes 2003, J Orthop Res 21:547; porcine lumbar segments, small displacements). Used
# only in sensitivity studies (IntervertebralLaws preload=...), held at 2.9 beyond 400 N. Table
# 1's shear stiffnesses come from Moroney et al. 1988 (J Biomech 21:769), tested with at most
# 73.6 N of compression.
PRELOAD_FORCES = (0.0, 200.0, 400.0)  # [N]
PRELOAD_FACTORS = (1.0, 2.2, 2.9)
PRELOAD_MODES = (None, 'shear', 'all')


def compression_stiffness(depth):
    """Return d(compression_force)/d(depth) [N/m] (0 in tension) at `depth` [m] (array)."""
    return compression_force_and_stiffness(depth)[1]


def compression_force(depth):
    """Return the disc compressive force [N] (>= 0) at compression `depth` [m] (array)."""
    return compression_force_and_stiffness(depth)[0]


def compression_force_and_stiffness(depth):
    """Return compression_force(depth) [N] and compression_stiffness(depth) [N/m] at once."""
    k0, k1, d1 = COMPRESSION_INITIAL, COMPRESSION_FINAL, COMPRESSION_RANGE
    inside = np.minimum(np.maximum(depth, 0.0), d1)  # the depth within the quadratic range
    force = inside * (k0 + 0.5 * (k1 - k0) / d1 * inside) + k1 * np.maximum(depth - d1, 0.0)
    return force, (k0 + (k1 - k0) / d1 * inside) * (depth > 0.0)


def _exponent(ratio):
    """Solve u e^u / (e^u - 1) = ratio (> 1) for u > 0 by Newton's method (array)."""
    ratio = np.asarray(ratio, dtype=float)
    u = 2.0 * (ratio - 1.0) + 1e-9
    for _ in range(60):
        e = np.exp(u)
        g = u * e / (e - 1.0) - ratio
        dg = (e * (e - 1.0 - u)) / (e - 1.0) ** 2
        u = np.maximum(u - g / dg, 1e-9)
    return u


@dataclasses.dataclass
class RotationLaw:
    """Arrays (per rotational DOF) of the one-sided curves, positive and negative side."""

    theta1: np.ndarray  # [rad] rotation at the reference moment, shape (n, 2): (+, -)
    slope: np.ndarray  # [N m/rad] slope beyond theta1, shape (n, 2)

    def __post_init__(self):
        """Precompute the exponent b of each curve from C1 continuity at theta1."""
        ratio = np.maximum(self.slope * self.theta1 / REFERENCE_MOMENT, MIN_SLOPE_RATIO)
        self.slope = ratio * REFERENCE_MOMENT / self.theta1
        self.b = _exponent(ratio) / self.theta1
        self.scale = REFERENCE_MOMENT / np.expm1(self.b * self.theta1)

    def stiffness(self, angle):
        """Return -d(moment)/d(angle) [N m/rad] (>= 0) at `angle` [rad], shape (n,)."""
        side = (angle < 0).astype(int)
        rows = np.arange(angle.shape[0])
        magnitude = np.abs(angle)
        b = self.b[rows, side]
        inside = self.scale[rows, side] * b * np.exp(b * magnitude)
        return np.where(magnitude <= self.theta1[rows, side], inside, self.slope[rows, side])

    def moment(self, angle):
        """Return the resisting moment [N m] (sign opposite to `angle` [rad]), shape (n,)."""
        side = (angle < 0).astype(int)
        rows = np.arange(angle.shape[0])
        theta1 = self.theta1[rows, side]
        magnitude = np.abs(angle)
        inside = self.scale[rows, side] * np.expm1(self.b[rows, side]
                                                   * np.minimum(magnitude, theta1))
        beyond = self.slope[rows, side] * np.maximum(magnitude - theta1, 0.0)
        return -np.sign(angle) * (inside + beyond)


def read_panjabi(path=DATA_DIR / 'validation' / 'panjabi2001_rotation.csv'):
    """Return {(level, motion): (mean_deg, sd_deg or nan)} from the Panjabi 2001 table."""
    table = {}
    with open(path, newline='') as handle:
        for row in csv.DictReader(line for line in handle if not line.startswith('#')):
            sd = float(row['sd_deg']) if row['sd_deg'] else float('nan')
            table[(row['level'], row['motion'])] = (float(row['mean_deg']), sd)
    return table


def one_sided_rotations(panjabi):
    """
    Return {joint: {(axis, sign): theta1 [rad]}} from Panjabi 2001 at 1 N m.

    axis: 'rx' lateral bending, 'ry' flexion(+)/extension(-), 'rz' axial rotation.
    """
    result = {}
    for joint, level in PANJABI_LEVEL.items():
        flexion_total = panjabi[(level, 'flexion+extension')][0]
        if (level, 'flexion') in panjabi and (level, 'extension') in panjabi:
            flexion = panjabi[(level, 'flexion')][0]
            extension = panjabi[(level, 'extension')][0]
        else:
            flexion = extension = flexion_total / 2.0
        bending = panjabi[(level, 'lateral_bending_left+right')][0] / 2.0
        rotation = panjabi[(level, 'axial_rotation_left+right')][0] / 2.0
        result[joint] = {('ry', 1): flexion, ('ry', -1): extension, ('rx', 1): bending,
                         ('rx', -1): bending, ('rz', 1): rotation, ('rz', -1): rotation}
        result[joint] = {k: np.radians(v) for k, v in result[joint].items()}
    return result


class IntervertebralLaws:
    """The 8 joints' 6-DOF laws; `generalized_force(q)` gives the 48 joint forces."""

    def __init__(self, panjabi=None, shear_scale=1.0, preload=None, upper_shear='disc',
                 compression_scale=1.0):
        """
        Build the rotation laws from Panjabi 2001 (the shipped table by default).

        For sensitivity studies only (neck_bringup.design_tradeoff; the model uses the
        defaults): shear_scale multiplies the discs' Table 1 shear stiffnesses;
        compression_scale every joint's compression law (force and stiffness); preload
        'shear' or 'all' multiplies the disc joints' shear (or shear and rotation) laws by
        the preload factor of their own compressive force (PRELOAD_FORCES, PRELOAD_FACTORS);
        upper_shear 'contact' gives C2-C1 and C1-C0 the shear stiffness UPPER_SHEAR instead
        of Table 1's ('disc').
        """
        for name, value in (('shear_scale', shear_scale),
                            ('compression_scale', compression_scale)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be positive, got {value}')
        if preload not in PRELOAD_MODES:
            raise ValueError(f'preload must be one of {PRELOAD_MODES}, got {preload!r}')
        if upper_shear not in UPPER_SHEAR_MODES:
            raise ValueError(f'upper_shear must be one of {UPPER_SHEAR_MODES}, got '
                             f'{upper_shear!r}')
        self.shear_scale = float(shear_scale)
        self.preload = preload
        rotations = one_sided_rotations(panjabi or read_panjabi())
        theta1 = np.zeros((len(JOINTS), 3, 2))
        slope = np.zeros((len(JOINTS), 3, 2))
        for j, joint in enumerate(JOINTS):
            for a, axis in enumerate(('rx', 'ry', 'rz')):
                for s, sign in enumerate((1, -1)):
                    th1 = rotations[joint][(axis, sign)]
                    theta1[j, a, s] = th1
                    if joint not in DISC_JOINTS:
                        slope[j, a, s] = UPPER_SLOPE_RATIO * REFERENCE_MOMENT / th1
                    elif axis == 'rx':
                        slope[j, a, s] = LATERAL_BENDING_SLOPE
                    elif axis == 'rz':
                        slope[j, a, s] = AXIAL_ROTATION_SLOPE
                    else:
                        slope[j, a, s] = FLEXION_SLOPE_RATIO * REFERENCE_MOMENT / th1
        self.rotation = RotationLaw(theta1.reshape(-1, 2), slope.reshape(-1, 2))
        self.has_disc = np.array([joint in DISC_JOINTS for joint in JOINTS])
        # Shear stiffness [N/m] per joint: Table 1's (the discs' times shear_scale), or
        # UPPER_SHEAR for the synovial upper joints with upper_shear='contact'.
        self.upper_shear = upper_shear
        disc = self.has_disc
        table1 = np.array([SHEAR_ANTERIOR, SHEAR_POSTERIOR, SHEAR_LATERAL])
        upper = np.full(3, UPPER_SHEAR) if upper_shear == 'contact' else table1
        laws = np.where(disc[:, None], shear_scale * table1, upper)
        # Every DOF's law as one table (curve parameters, DOF, side), the rotation law's form
        # for all 48: b [1/rad], scale, theta1 [rad], slope (beyond theta1). Translations are
        # linear (theta1 = 0): shear with Table 1's anterior/posterior and lateral
        # stiffnesses, the axial DOF with TENSION when stretched; disc compression is added
        # to the axial DOF by its own law.
        curves = np.zeros((4, len(JOINTS), 6, 2))
        curves[3, :, 0] = laws[:, :2]
        curves[3, :, 1] = laws[:, [2, 2]]
        curves[3, :, 2, 0] = TENSION
        curves[:, :, 3:] = np.stack([self.rotation.b, self.rotation.scale, self.rotation.theta1,
                                     self.rotation.slope]).reshape(4, len(JOINTS), 3, 2)
        self._curves = curves.reshape(4, 6 * len(JOINTS), 2)
        self._dofs = np.arange(6 * len(JOINTS))
        # A coordinate takes its negative side's curve below this: 0 for rotations, the
        # smallest positive double for translations (so that exactly 0 counts as negative:
        # posterior shear, axial compression, as the translational laws are written).
        split = np.zeros((len(JOINTS), 6))
        split[:, :3] = np.nextafter(0.0, 1.0)
        self._negative_below = split.reshape(-1)
        # Every joint bears compression (the upper ones through their lumped law: see above),
        # with the law times compression_scale (1 but in studies).
        self.bears_compression = np.full(len(JOINTS), float(compression_scale))

    @property
    def shear_anterior(self):
        """Shear stiffness [N/m] per joint for anterior translation (a view)."""
        return self._curves[3, 0::6, 0]

    @property
    def shear_posterior(self):
        """Shear stiffness [N/m] per joint for posterior translation (a view)."""
        return self._curves[3, 0::6, 1]

    @property
    def shear_lateral(self):
        """Lateral shear stiffness [N/m] per joint, left side (a view; the right is equal)."""
        return self._curves[3, 1::6, 0]

    def stiffness(self, qpos):
        """Return the 48 local stiffnesses -dQ_i/dq_i [N/m, N m/rad] (>= 0) at `qpos`."""
        return self.force_and_stiffness(qpos)[1]

    def generalized_force(self, qpos):
        """Return the 48 generalized passive forces [N, N m] at joint coordinates `qpos`."""
        return self.force_and_stiffness(qpos)[0]

    def force_and_stiffness(self, qpos):
        """
        Return the 48 generalized forces [N, N m] and local stiffnesses [N/m, N m/rad].

        One evaluation of every law at joint coordinates `qpos` (the simulation's hot path).
        """
        qpos = np.asarray(qpos, dtype=float)
        side = (qpos < self._negative_below).view(np.int8)
        b, scale, theta1, slope = self._curves[:, self._dofs, side]
        magnitude = np.abs(qpos)
        growth = np.expm1(b * np.minimum(magnitude, theta1))
        force = -np.sign(qpos) * (scale * growth + slope * np.maximum(magnitude - theta1, 0.0))
        stiffness = np.where(magnitude < theta1, scale * b * (growth + 1.0), slope)
        tz = qpos[2::6]
        compression, compression_slope = compression_force_and_stiffness(-tz)
        force[2::6] += compression * self.bears_compression
        stiffness[2::6] += compression_slope * self.bears_compression
        if self.preload is not None:
            factor = self._preload_factor(tz).reshape(-1)
            force *= factor
            stiffness *= factor
        return force, stiffness

    def _preload_factor(self, tz):
        """Return the (8, 6) factors of the preload mode at axial coordinates `tz` [m], or 1."""
        if self.preload is None:
            return 1.0
        factor = np.ones((len(JOINTS), 6))
        preload = np.interp(compression_force(-tz), PRELOAD_FORCES, PRELOAD_FACTORS)
        columns = [0, 1] if self.preload == 'shear' else [0, 1, 3, 4, 5]
        factor[:, columns] = np.where(self.has_disc, preload, 1.0)[:, None]
        return factor


def ligament_stiffness(length, neutral_length, toe_rigidity, rigidity, transition_strain,
                       slack_strain):
    """
    Return d(tension)/d(length) [N/m] (>= 0) of the ligaments (arrays of one shape).

    Lengths in m, rigidities in N, strains dimensionless (see the module docstring).
    """
    return ligament_tension_and_stiffness(length, neutral_length, toe_rigidity, rigidity,
                                          transition_strain, slack_strain)[1]


def facet_stiffness(length, rest_length, gap):
    """Return d(push)/d(shortening) [N/m] (>= 0) of the facet struts."""
    return facet_compression_and_stiffness(length, rest_length, gap)[1]


def ligament_tension(length, neutral_length, toe_rigidity, rigidity, transition_strain,
                     slack_strain):
    """
    Return ligament tensions [N] (>= 0) for tendon lengths [m] (arrays of one shape).

    Bilinear: toe rigidity [N] up to `transition_strain`, `rigidity` [N] beyond.
    """
    return ligament_tension_and_stiffness(length, neutral_length, toe_rigidity, rigidity,
                                          transition_strain, slack_strain)[0]


def ligament_tension_and_stiffness(length, neutral_length, toe_rigidity, rigidity,
                                   transition_strain, slack_strain):
    """Return ligament_tension(...) [N] and ligament_stiffness(...) [N/m] at once."""
    slack_length = neutral_length * (1.0 + slack_strain)
    strain = length / slack_length - 1.0
    taut = np.maximum(strain, 0.0)
    toe = np.minimum(taut, transition_strain)
    tension = toe_rigidity * toe + rigidity * (taut - toe)
    tangent = np.where(strain < transition_strain, toe_rigidity, rigidity)
    return tension, np.where(strain > 0.0, tangent / slack_length, 0.0)


def facet_compression_and_stiffness(length, rest_length, gap):
    """Return facet_compression(...) [N] and facet_stiffness(...) [N/m] at once."""
    force, stiffness = compression_force_and_stiffness(rest_length - length - gap)
    return FACET_FACTOR * force, FACET_FACTOR * stiffness


def facet_compression(length, rest_length, gap):
    """Return facet contact forces [N] (>= 0, pushing the strut ends apart)."""
    return facet_compression_and_stiffness(length, rest_length, gap)[0]
