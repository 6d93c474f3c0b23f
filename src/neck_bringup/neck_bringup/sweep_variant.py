"""
One sweep variant: build its static (and dynamic) model from the parameters, measure it.

Plain Python (numpy, mujoco, the project's cores), no Ray, no ROS: `evaluate(parameters,
outputs, dynamic)` is what a sweep task runs. Every variant builds its own arrays from the
shipped static model; the only thing kept between variants of one process is a cache of
read-only inputs (the shipped static model files, the neutral dynamic model geometry, each
strength rule's PCSA table).

Outputs (columns of the results file):
  * mvc: mvc_full.<direction>, mvc_t1c7.<direction> [N or N m] by the exact method (LP) for
    the ten MVC directions, and reduction.<direction> = 1 - full / t1c7;
  * moment_arms: ackland_rows, ackland_within_1sd, ackland_within_2sd: the variant's
    moment arms about its joint centres (R, PCSA-weighted over the segments Ackland et al.
    2011 lumps) against Ackland's means and SDs, for the joints the static model has;
  * static_dynamic: dyn_max_deviation, dyn_mean_deviation (along the request) and
    dyn_max_joint_moment_deviation [-], dyn_unstable_steps: the in-process verification of
    neck_bringup.static_dynamic on the variant's dynamic model (same PCSA, sigma_max and
    ligament slack; the ICR shifts are the static model's only) for the configured steps;
and t_static_s, t_mvc_s, t_moment_arms_s, t_dynamic_s, t_total_s [s] per stage.
"""

import dataclasses
import functools
import time

import numpy as np

DIRECTIONS = ('flexion', 'flexion_left', 'lateral_left', 'extension_left', 'extension',
              'extension_right', 'lateral_right', 'flexion_right', 'axial_rotation_left',
              'axial_rotation_right')
TIMINGS = ('t_static_s', 't_mvc_s', 't_moment_arms_s', 't_dynamic_s', 't_total_s')


def output_columns(outputs):
    """Return the result columns the given outputs fill, in file order."""
    columns = []
    if 'mvc' in outputs:
        columns += [f'{kind}.{d}' for kind in ('mvc_full', 'mvc_t1c7', 'reduction')
                    for d in DIRECTIONS]
    if 'moment_arms' in outputs:
        columns += ['ackland_rows', 'ackland_within_1sd', 'ackland_within_2sd']
    if 'static_dynamic' in outputs:
        columns += ['dyn_max_deviation', 'dyn_mean_deviation', 'dyn_max_joint_moment_deviation',
                    'dyn_unstable_steps']
    return columns + list(TIMINGS)


@functools.lru_cache(maxsize=None)
def _shipped_static_model(key):
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    return StaticModel.load(STATIC_MODEL_FILES[key] if key in STATIC_MODEL_FILES else key)


@functools.lru_cache(maxsize=1)
def _neutral_geometry():
    """Return (NeckModel, neutral MjData) of the shipped dynamic model (read-only use)."""
    import mujoco
    from neck_sim.simulation import NeckModel
    neck = NeckModel()
    data = mujoco.MjData(neck.model)
    mujoco.mj_forward(neck.model, data)
    return neck, data


@functools.lru_cache(maxsize=None)
def _rule_pcsa(rule):
    from neck_muscle_allocator.strength_rules import rule_pcsa
    return rule_pcsa(rule)


def _scaled(model, factor):
    """Return `model` with PCSA, F_max and mass multiplied per segment by `factor`."""
    return dataclasses.replace(model, pcsa=model.pcsa * factor,
                               max_force=model.max_force * factor, mass=model.mass * factor)


def static_model_variant(parameters):
    """Return the variant's StaticModel (a new object; the shipped ones are not changed)."""
    from neck_muscle_allocator.static_model import model_hash, static_arrays
    from neck_muscle_allocator.strength_rules import with_pcsa
    model = _shipped_static_model(parameters.get('static_model', 'paper'))
    model = dataclasses.replace(model)  # never write into the cached object
    rule = parameters.get('strength_rule', 'hyoid')
    if rule != 'hyoid':
        model = with_pcsa(model, _rule_pcsa(rule))
    groups = np.array(model.muscle_groups)
    factor = np.ones(len(groups))
    for name, value in parameters.items():
        if name.startswith('pcsa_scale.'):
            group = name.split('.', 1)[1]
            if group != 'all' and group not in groups:
                raise ValueError(f'{name}: the static model has no muscle group {group!r}')
            factor[groups == group if group != 'all' else slice(None)] *= value
    model = _scaled(model, factor)
    sigma_max = parameters.get('sigma_max', model.sigma_max)
    if sigma_max != model.sigma_max:
        model = dataclasses.replace(model, sigma_max=sigma_max,
                                    max_force=model.max_force * sigma_max / model.sigma_max)
    shifts = {name.split('.', 1)[1]: value for name, value in parameters.items()
              if name.startswith('icr_shift_ap.') and value != 0.0}
    if shifts:
        from neck_sim import icr as icr_module
        neck, data = _neutral_geometry()
        if model.model_hash != model_hash(neck):
            raise ValueError('icr_shift_ap needs a static model of the shipped dynamic model '
                             f'(hash {model.model_hash[:12]} != {model_hash(neck)[:12]})')
        icr = model.icr.copy()
        for joint, shift in shifts.items():
            if joint != 'all' and joint not in model.joint_names:
                raise ValueError(f'icr_shift_ap.{joint}: the {model.joint_set} static model '
                                 f'has joints {", ".join(model.joint_names)}')
            rows = (slice(None) if joint == 'all' else model.joint_names.index(joint))
            icr[rows, 0] += shift
        joint_bodies = icr_module.JOINT_SETS[model.joint_set]
        moment_arms, passive, load_map, head_cog = static_arrays(neck, data, icr, joint_bodies)
        # F_PE enters M_pas through R; it is zero in neutral, so PCSA scaling does not matter.
        model = dataclasses.replace(model, icr=icr, moment_arms=moment_arms,
                                    passive_moment=passive, load_map=load_map,
                                    head_cog=head_cog)
    model.check()
    return model


def mvc_figures(model):
    """Return {mvc_full.d, mvc_t1c7.d, reduction.d} for the ten directions [N, N m, -]."""
    from neck_muscle_allocator.allocator import MuscleAllocator
    full = MuscleAllocator(model, 'full')
    simple = MuscleAllocator(model, 't1c7')
    figures = {}
    for direction in DIRECTIONS:
        strong, weak = full.mvc(direction)[0], simple.mvc(direction)[0]
        figures[f'mvc_full.{direction}'] = strong
        figures[f'mvc_t1c7.{direction}'] = weak
        figures[f'reduction.{direction}'] = 1.0 - strong / weak if weak > 0 else float('nan')
    return figures


def moment_arm_figures(model):
    """Return the count of Ackland 2011 rows the variant meets within 1 and 2 SD."""
    from neck_muscle_allocator.report import ackland_comparison
    from neck_sim.model_builder import DATA_DIR
    index = {name: i for i, name in enumerate(model.muscle_names)}
    joints = {name.replace('skull', 'C0'): j for j, name in enumerate(model.joint_names)}

    def static_arm(indices, joint, axis):
        joint = joint.replace('-', '_')  # Ackland's 'C4-C3' is the static 'C4_C3'
        if joint not in joints:
            return None
        return model.moment_arms[indices, 3 * joints[joint] + ('rx', 'ry').index(axis)]
    rows = ackland_comparison(DATA_DIR / 'validation', index, model.pcsa, static_arm)
    return {'ackland_rows': len(rows),
            'ackland_within_1sd': int(sum(r['within_1sd'] for r in rows)),
            'ackland_within_2sd': int(sum(r['within_2sd'] for r in rows))}


def dynamic_figures(model, parameters, options):
    """Run the in-process static-vs-dynamic check of the variant; return its figures."""
    from neck_bringup import static_dynamic
    from neck_bringup.experiment import Protocol, Step
    from neck_sim.hill import MuscleSet
    from neck_sim.simulation import ModelOptions, NeckModel
    fixture = parameters.get('fixture', 'rigid')
    neck = NeckModel(ModelOptions(fixture=fixture))
    if list(neck.muscle_names) != list(model.muscle_names):
        raise ValueError("the static model does not list the dynamic model's muscles in order")
    params = dataclasses.replace(neck.muscles.params, sigma_max=model.sigma_max)
    neck.muscles = MuscleSet(model.pcsa, neck.muscles.neutral_length, params)
    neck.ligament_slack = neck.ligament_slack * parameters.get('ligament_slack_scale', 1.0)
    steps = [Step(f'{d}_{round(100 * options["fraction"])}', options['hold'], direction=d,
                  fraction=options['fraction']) for d in options['steps']]
    protocol = Protocol('sweep', 'full', options['settle'], steps)
    results, _ = static_dynamic.run_protocol(protocol, model, progress=None, fixture=fixture,
                                             neck_model=neck)
    along = [r['figures']['relative_deviation'] for r in results]
    joint = [static_dynamic.joint_moment_deviation(model.load_map, r['static'], r['dynamic'])
             for r in results]
    return {'dyn_max_deviation': float(np.nanmax(along)),
            'dyn_mean_deviation': float(np.nanmean(along)),
            'dyn_max_joint_moment_deviation': float(np.max(joint)),
            'dyn_unstable_steps': int(sum(r['unstable_modes'] > 0 for r in results))}


def evaluate(parameters, outputs, dynamic=None):
    """
    Return {column: value} of one variant (raises on a variant that cannot be built).

    parameters: {name: value} as neck_bringup.sweep_spec.variants gives them; outputs: a
    subset of ('mvc', 'moment_arms', 'static_dynamic'); dynamic: the sweep's static_dynamic
    options (steps, fraction, hold, settle).
    """
    started = time.perf_counter()
    figures = dict.fromkeys(TIMINGS, 0.0)
    model = static_model_variant(parameters)
    figures['t_static_s'] = time.perf_counter() - started
    for output, stage, function in (('mvc', 't_mvc_s', mvc_figures),
                                    ('moment_arms', 't_moment_arms_s', moment_arm_figures)):
        if output in outputs:
            mark = time.perf_counter()
            figures.update(function(model))
            figures[stage] = time.perf_counter() - mark
    if 'static_dynamic' in outputs:
        mark = time.perf_counter()
        figures.update(dynamic_figures(model, parameters, dynamic))
        figures['t_dynamic_s'] = time.perf_counter() - mark
    figures['t_total_s'] = time.perf_counter() - started
    return figures
