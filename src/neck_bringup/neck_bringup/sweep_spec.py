"""
Sweep descriptions (config/sweeps/*.yaml): parameters, sampling, outputs; checked and sampled.

Plain Python (PyYAML, numpy, scipy.stats for the normal quantiles), no Ray, no ROS. A file:

    name: one_at_a_time              # used for the default results path
    description: free text
    sampling:
      method: one_at_a_time          # one_at_a_time | grid | monte_carlo | latin_hypercube
      count: 200                     # monte_carlo / latin_hypercube only
      seed: 1                        # monte_carlo / latin_hypercube only
    parameters:
      sigma_max: {nominal: 7.0e5, low: 5.6e5, high: 8.4e5}        # one_at_a_time
      icr_shift_ap.all: {values: [-0.004, 0.0, 0.004]}             # grid
      pcsa_scale.trapezius: {distribution: normal, mean: 1, sd: 0.25}  # monte_carlo / LHS
      strength_rule: {nominal: hyoid, values: [hyoid_plus60, vivaplus]}
    outputs: [mvc, moment_arms, static_dynamic]
    static_dynamic: {steps: [flexion, extension], fraction: 0.5, hold: 1.0}   # optional

Parameters (units SI):

  * sigma_max [Pa] (> 0): the maximal isometric stress of every muscle;
  * pcsa_scale.<muscle group> or pcsa_scale.all [-] (> 0): PCSA (and F_max, mass) factor;
  * icr_shift_ap.<static joint> or icr_shift_ap.all [m] (|x| <= 0.02): antero-posterior shift
    of the static model's joint centres (x, anterior positive);
  * ligament_slack_scale [-] (>= 0): factor on every ligament's slack strain (dynamic model);
  * strength_rule: hyoid | hyoid_plus60 | vivaplus (the PCSA source, neck_sim.segmentation);
  * static_model: paper | atlas | a path to a static model file;
  * fixture: rigid | vertical_free (the dynamic check's head fixture).

Sampling: one_at_a_time gives the nominal variant plus, per parameter, its low and high (or
each of its other `values`) with all others nominal; grid the Cartesian product of every
parameter's `values`; monte_carlo draws `count` independent samples, latin_hypercube one
sample per stratum of each parameter (uniform on [low, high], normal by mean and sd, or
one of `values`), both from `seed`. Every error names the file and the field.
"""

import dataclasses
import hashlib
import itertools
import json
import pathlib

import numpy as np
import yaml

METHODS = ('one_at_a_time', 'grid', 'monte_carlo', 'latin_hypercube')
OUTPUTS = ('mvc', 'moment_arms', 'static_dynamic')
CATEGORICAL = {'strength_rule': ('hyoid', 'hyoid_plus60', 'vivaplus'),
               'static_model': None,  # 'paper', 'atlas' or a file path
               'fixture': ('rigid', 'vertical_free')}
NUMERIC = {'sigma_max': (0.0, None, False), 'pcsa_scale': (0.0, None, False),
           'icr_shift_ap': (-0.02, 0.02, True), 'ligament_slack_scale': (0.0, None, True)}
NOMINAL = {'sigma_max': 7.0e5, 'pcsa_scale': 1.0, 'icr_shift_ap': 0.0,
           'ligament_slack_scale': 1.0, 'strength_rule': 'hyoid', 'static_model': 'paper',
           'fixture': 'rigid'}
STATIC_JOINTS = ('T1_C7', 'C7_C6', 'C6_C5', 'C5_C4', 'C4_C3', 'C3_C2', 'C2_C0', 'C2_C1',
                 'C1_C0')
DYNAMIC_DEFAULTS = {'steps': ['flexion', 'extension', 'lateral_left', 'axial_rotation_left'],
                    'fraction': 0.5, 'hold': 1.0, 'settle': 0.2}


class SweepError(ValueError):
    """A sweep description that cannot be run; the message names the file and the field."""


@dataclasses.dataclass
class Sweep:
    """A checked sweep description."""

    name: str
    description: str
    method: str
    parameters: dict  # name -> spec dict (checked)
    outputs: list
    count: int = 0
    seed: int = 0
    static_dynamic: dict = dataclasses.field(default_factory=dict)
    path: str = ''


def parameter_kind(name):
    """Return the kind of a parameter name ('sigma_max', 'pcsa_scale', ...) or None."""
    kind = name.split('.', 1)[0]
    if kind in ('pcsa_scale', 'icr_shift_ap'):
        return kind if '.' in name and name.split('.', 1)[1] else None
    return kind if kind in NUMERIC or kind in CATEGORICAL else None


def nominal_value(name):
    """Return the model's own value of parameter `name`."""
    return NOMINAL[parameter_kind(name)]


def _fail(path, field, message):
    raise SweepError(f'{path}: {field}: {message}')


def _number(path, field, value):
    if isinstance(value, str):  # PyYAML reads 7.0e5 (no exponent sign) as a string
        try:
            value = float(value)
        except ValueError:
            _fail(path, field, f'expected a finite number, got {value!r}')
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        _fail(path, field, f'expected a finite number, got {value!r}')
    return float(value)


def _check_value(path, field, name, value):
    """Check one value of parameter `name`; return it (float or str)."""
    kind = parameter_kind(name)
    if kind in CATEGORICAL:
        if not isinstance(value, str) or not value:
            _fail(path, field, f'expected a name, got {value!r}')
        choices = CATEGORICAL[kind]
        if choices is not None and value not in choices:
            _fail(path, field, f'{value!r} is not one of {", ".join(choices)}')
        if kind == 'static_model' and value not in ('paper', 'atlas'):
            if not pathlib.Path(value).is_file():
                _fail(path, field, f'static model file {value} does not exist')
        return value
    number = _number(path, field, value)
    low, high, inclusive = NUMERIC[kind]
    if (number < low or (number == low and not inclusive)
            or (high is not None and number > high)):
        bound = f'{"[" if inclusive else "("}{low}, {high if high is not None else "inf"}]'
        _fail(path, field, f'{number:g} is outside {bound}')
    return number


def _check_parameter(path, name, spec, method, muscle_groups):
    field = f'parameters.{name}'
    kind = parameter_kind(name)
    if kind is None:
        _fail(path, field, 'unknown parameter; use sigma_max, pcsa_scale.<group>, '
              'icr_shift_ap.<joint>, ligament_slack_scale, strength_rule, static_model, '
              'fixture')
    target = name.split('.', 1)[1] if '.' in name else None
    if kind == 'pcsa_scale' and target != 'all' and muscle_groups is not None \
            and target not in muscle_groups:
        _fail(path, field, f'unknown muscle group {target!r}')
    if kind == 'icr_shift_ap' and target != 'all' and target not in STATIC_JOINTS:
        _fail(path, field, f'unknown joint {target!r}; one of all, {", ".join(STATIC_JOINTS)}')
    if not isinstance(spec, dict):
        _fail(path, field, f'expected a mapping, got {spec!r}')
    allowed = {'nominal', 'low', 'high', 'values', 'distribution', 'mean', 'sd'}
    extra = sorted(set(spec) - allowed)
    if extra:
        _fail(path, f'{field}.{extra[0]}', f'unknown key; allowed: {", ".join(sorted(allowed))}')
    checked = {}
    checked['nominal'] = _check_value(path, f'{field}.nominal', name,
                                      spec.get('nominal', nominal_value(name)))
    if 'values' in spec:
        values = spec['values']
        if not isinstance(values, list) or not values:
            _fail(path, f'{field}.values', 'expected a non-empty list')
        checked['values'] = [_check_value(path, f'{field}.values[{i}]', name, v)
                             for i, v in enumerate(values)]
    for key in ('low', 'high'):
        if key in spec:
            checked[key] = _check_value(path, f'{field}.{key}', name, spec[key])
    if 'low' in checked and 'high' in checked and not checked['low'] < checked['high']:
        _fail(path, field, f'low {checked["low"]} must be below high {checked["high"]}')
    if 'distribution' in spec:
        distribution = spec['distribution']
        if distribution not in ('uniform', 'normal'):
            _fail(path, f'{field}.distribution', f'{distribution!r} is not uniform or normal')
        checked['distribution'] = distribution
        if distribution == 'normal':
            for key in ('mean', 'sd'):
                if key not in spec:
                    _fail(path, f'{field}.{key}', 'required by distribution: normal')
                checked[key] = _number(path, f'{field}.{key}', spec[key])
            if checked['sd'] <= 0:
                _fail(path, f'{field}.sd', 'must be > 0')
            _check_value(path, f'{field}.mean', name, checked['mean'])
    if method == 'one_at_a_time' and 'values' not in checked and not (
            'low' in checked and 'high' in checked):
        _fail(path, field, 'one_at_a_time needs low and high, or values')
    if method == 'grid' and 'values' not in checked:
        _fail(path, field, 'grid needs values')
    if method in ('monte_carlo', 'latin_hypercube'):
        if 'distribution' not in checked and 'values' not in checked:
            if 'low' in checked and 'high' in checked:
                checked['distribution'] = 'uniform'
            else:
                _fail(path, field, f'{method} needs a distribution (uniform low/high or '
                      'normal mean/sd) or values')
        if checked.get('distribution') == 'uniform' and not ('low' in checked
                                                             and 'high' in checked):
            _fail(path, field, 'distribution uniform needs low and high')
        if kind in CATEGORICAL and 'values' not in checked:
            _fail(path, field, f'{kind} is sampled from values')
    return checked


def load_sweep(path, muscle_groups=None):
    """
    Read and check the sweep description at `path`; return a Sweep or raise SweepError.

    muscle_groups: the static model's group names, to check pcsa_scale.<group> (optional).
    """
    path = pathlib.Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as error:
        raise SweepError(f'{path}: cannot read: {error.strerror or error}') from None
    except yaml.YAMLError as error:
        raise SweepError(f'{path}: not valid YAML: {error}') from None
    if not isinstance(document, dict):
        _fail(path, '(top level)', 'expected a mapping')
    known = {'name', 'description', 'sampling', 'parameters', 'outputs', 'static_dynamic'}
    extra = sorted(set(document) - known)
    if extra:
        _fail(path, extra[0], f'unknown key; allowed: {", ".join(sorted(known))}')
    name = document.get('name')
    if not isinstance(name, str) or not name.replace('_', '').replace('-', '').isalnum():
        _fail(path, 'name', f'expected a name of letters, digits, _ and -, got {name!r}')
    sampling = document.get('sampling')
    if not isinstance(sampling, dict):
        _fail(path, 'sampling', 'expected a mapping with method')
    method = sampling.get('method')
    if method not in METHODS:
        _fail(path, 'sampling.method', f'{method!r} is not one of {", ".join(METHODS)}')
    count = seed = 0
    if method in ('monte_carlo', 'latin_hypercube'):
        count = sampling.get('count')
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 10 ** 6:
            _fail(path, 'sampling.count', f'expected an integer in [1, 1e6], got {count!r}')
        seed = sampling.get('seed')
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            _fail(path, 'sampling.seed', f'expected an integer >= 0, got {seed!r}')
    extra = sorted(set(sampling) - {'method', 'count', 'seed'})
    if extra:
        _fail(path, f'sampling.{extra[0]}', 'unknown key; allowed: method, count, seed')
    parameters = document.get('parameters')
    if not isinstance(parameters, dict) or not parameters:
        _fail(path, 'parameters', 'expected a non-empty mapping')
    checked = {str(n): _check_parameter(path, str(n), s, method, muscle_groups)
               for n, s in parameters.items()}
    outputs = document.get('outputs', ['mvc'])
    if not isinstance(outputs, list) or not outputs:
        _fail(path, 'outputs', f'expected a non-empty list of {", ".join(OUTPUTS)}')
    for i, output in enumerate(outputs):
        if output not in OUTPUTS:
            _fail(path, f'outputs[{i}]', f'{output!r} is not one of {", ".join(OUTPUTS)}')
    dynamic = dict(DYNAMIC_DEFAULTS)
    given = document.get('static_dynamic', {}) or {}
    if not isinstance(given, dict):
        _fail(path, 'static_dynamic', 'expected a mapping')
    for key, value in given.items():
        if key not in DYNAMIC_DEFAULTS:
            _fail(path, f'static_dynamic.{key}', 'unknown key; allowed: '
                  + ', '.join(DYNAMIC_DEFAULTS))
        dynamic[key] = value
    from neck_muscle_allocator.allocator import MVC_DIRECTIONS
    if not isinstance(dynamic['steps'], list) or not dynamic['steps']:
        _fail(path, 'static_dynamic.steps', 'expected a non-empty list of MVC directions')
    for i, step in enumerate(dynamic['steps']):
        if step not in MVC_DIRECTIONS:
            _fail(path, f'static_dynamic.steps[{i}]', f'unknown direction {step!r}')
    for key, low, high in (('fraction', 0.0, 1.0), ('hold', 0.1, 60.0), ('settle', 0.0, 60.0)):
        value = _number(path, f'static_dynamic.{key}', dynamic[key])
        if not (low < value <= high or (key == 'settle' and value == 0.0)):
            _fail(path, f'static_dynamic.{key}', f'{value:g} is outside ({low}, {high}]')
        dynamic[key] = value
    return Sweep(name, str(document.get('description', '')), method, checked, list(outputs),
                 count, seed, dynamic, str(path))


def _draw(spec, unit):
    """Map `unit` in (0, 1) to a value of a parameter spec (inverse CDF or a category)."""
    if 'values' in spec and 'distribution' not in spec:
        values = spec['values']
        return values[min(int(unit * len(values)), len(values) - 1)]
    if spec['distribution'] == 'uniform':
        return spec['low'] + unit * (spec['high'] - spec['low'])
    from scipy.stats import norm
    value = spec['mean'] + spec['sd'] * float(norm.ppf(unit))
    for key, bound in (('low', max), ('high', min)):
        if key in spec:
            value = bound(value, spec[key])
    return value


def variants(sweep):
    """
    Return the sweep's variants: [{parameter: value}] with every parameter set.

    one_at_a_time: the nominal variant first, then low/high (or each other value) of each
    parameter in file order; grid: the product in file order; monte_carlo/latin_hypercube:
    `count` samples from `seed` (numbers outside a bound given as low/high are clipped).
    """
    names = list(sweep.parameters)
    nominal = {n: sweep.parameters[n]['nominal'] for n in names}
    if sweep.method == 'one_at_a_time':
        result = [dict(nominal)]
        for name in names:
            spec = sweep.parameters[name]
            values = spec['values'] if 'values' in spec else [spec['low'], spec['high']]
            for value in values:
                if value != nominal[name]:
                    result.append({**nominal, name: value})
        return result
    if sweep.method == 'grid':
        grids = [sweep.parameters[n]['values'] for n in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*grids)]
    rng = np.random.default_rng(sweep.seed)
    if sweep.method == 'monte_carlo':
        units = rng.random((sweep.count, len(names)))
    else:  # latin hypercube: one sample in each of `count` strata per parameter
        strata = np.array([rng.permutation(sweep.count) for _ in names]).T
        units = (strata + rng.random((sweep.count, len(names)))) / sweep.count
    units = np.clip(units, 1e-12, 1.0 - 1e-12)
    return [{n: _draw(sweep.parameters[n], float(u)) for n, u in zip(names, row)}
            for row in units]


def variant_id(parameters):
    """Return a stable 12-hex-digit id of a variant's parameters (order-independent)."""
    text = json.dumps({k: parameters[k] for k in sorted(parameters)}, sort_keys=True,
                      default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:12]
