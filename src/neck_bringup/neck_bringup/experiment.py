"""
Topic-based experiment protocols: a YAML list of head loads and hold times.

A protocol file:

    protocol: paper_mvc            # name
    variant: full                  # equilibrium variant for MVC look-ups
    settle: 0.5                    # [s] simulated time at zero load before the first step
    steps:                         # played in order
      - label: flexion_mvc         # any step: label and hold [s] (simulated time)
        direction: flexion         # a named MVC direction (neck_muscle_allocator) ...
        fraction: 1.0              # ... at this fraction of its MVC, or
        hold: 1.2
      - label: push
        force: [20, 0, 0]          # an explicit load [N] and moment [N m] at the head COG
        moment: [0, 0, 0]
        hold: 1.0
        burst: 1000                # optional: send the load this many times over the hold
      - label: bad_activations     # optional fault injection: a MuscleActivations message
        bad_activations: 257       #   of this (wrong) length, sent once
        hold: 0.5
    expand:                        # optional: append direction x fraction steps
      directions: [flexion, extension]
      fractions: [1.0, 0.5]
      hold: 1.2

Loads are what the head applies to the environment, T1 axes. `.nan` in YAML is a NaN load
(fault injection). Errors name the step.
"""

import dataclasses
import math
import pathlib

import yaml


class ProtocolError(ValueError):
    """The protocol file is missing or malformed; the message names the step."""


@dataclasses.dataclass
class Step:
    """One protocol step; `load` is resolved (MVC look-up) before playing."""

    label: str
    hold: float
    direction: str = ''
    fraction: float = 0.0
    load: list = None  # [fx, fy, fz, mx, my, mz]
    burst: int = 1
    bad_activations: int = 0


@dataclasses.dataclass
class Protocol:
    """A named list of steps."""

    name: str
    variant: str
    settle: float
    steps: list


MAX_LABEL_CHARS = 80
MAX_HOLD_S = 600.0
MAX_BURST = 100_000
STEP_KEYS = {'label', 'hold', 'direction', 'fraction', 'force', 'moment', 'burst',
             'bad_activations'}
TOP_KEYS = {'protocol', 'variant', 'settle', 'steps', 'expand'}
EXPAND_KEYS = {'directions', 'fractions', 'hold'}


# [s] the largest forward step of /clock a run accepts between two messages: the simulator
# publishes every 10 ms of simulated time, so anything near this is not the simulator.
MAX_CLOCK_JUMP_S = 10.0


def clock_jump(previous_s, now_s, max_forward_s=MAX_CLOCK_JUMP_S):
    """
    Return why a /clock reading `now_s` [s] cannot follow `previous_s` [s], or ''.

    Refused: non-finite, backwards, or further forward than `max_forward_s`.
    """
    if not math.isfinite(now_s):
        return f'/clock {now_s!r} is not finite'
    if previous_s is None:
        return ''
    if now_s < previous_s:
        return f'/clock went backwards from {previous_s:.6f} s to {now_s:.6f} s'
    if now_s - previous_s > max_forward_s:
        return (f'/clock jumped forward by {now_s - previous_s:.6g} s (more than '
                f'{max_forward_s:g} s) from {previous_s:.6f} s')
    return ''


def _vector(value, where, name):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ProtocolError(f'{where}: {name} must be a list of 3 numbers')
    try:
        return [float(v) for v in value]
    except (TypeError, ValueError):
        raise ProtocolError(f'{where}: {name} must be numbers, got {value!r}') from None


def _number(entry, key, default, where, low, high):
    """Return entry[key] as a float in [low, high] (NaN refused), or raise ProtocolError."""
    value = entry.get(key, default)
    if isinstance(value, bool):
        raise ProtocolError(f'{where}: {key} must be a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ProtocolError(f'{where}: {key} must be a number, got {value!r}') from None
    if not low <= number <= high:  # also False for NaN
        raise ProtocolError(f'{where}: {key} must be in [{low:g}, {high:g}], got {value!r}')
    return number


def _integer(entry, key, default, where, low, high):
    number = _number(entry, key, default, where, low, high)
    if number != int(number):
        raise ProtocolError(f'{where}: {key} must be a whole number, got {entry.get(key)!r}')
    return int(number)


def _step(entry, index, directions):
    where = f'step {index + 1}'
    if not isinstance(entry, dict):
        raise ProtocolError(f'{where}: expected a mapping, got {type(entry).__name__}')
    label = entry.get('label', f'step_{index + 1}')
    if not isinstance(label, (str, int, float)) or isinstance(label, bool):
        raise ProtocolError(f'{where}: label must be text')
    label = str(label)
    if not label or len(label) > MAX_LABEL_CHARS or not label.isprintable():
        raise ProtocolError(f'{where}: label must be 1 to {MAX_LABEL_CHARS} printable '
                            'characters')
    where = f'step {index + 1} ({label})'
    unknown = sorted(set(entry) - STEP_KEYS)
    if unknown:
        raise ProtocolError(f'{where}: unknown field(s) {", ".join(map(str, unknown))}; '
                            f'known: {", ".join(sorted(STEP_KEYS))}')
    hold = _number(entry, 'hold', 1.0, where, 1e-3, MAX_HOLD_S)
    step = Step(label, hold, burst=_integer(entry, 'burst', 1, where, 1, MAX_BURST),
                bad_activations=_integer(entry, 'bad_activations', 0, where, 0, 100_000))
    has_load = 'force' in entry or 'moment' in entry
    if 'direction' in entry and has_load:
        raise ProtocolError(f'{where}: give either a direction or a force/moment, not both')
    if 'direction' in entry:
        step.direction = str(entry['direction'])
        if step.direction not in directions:
            raise ProtocolError(f'{where}: unknown direction {step.direction!r}; use one of '
                                f'{", ".join(directions)}')
        step.fraction = _number(entry, 'fraction', 1.0, where, 0.0, 10.0)
    elif 'force' in entry or 'moment' in entry:
        step.load = (_vector(entry.get('force', [0, 0, 0]), where, 'force')
                     + _vector(entry.get('moment', [0, 0, 0]), where, 'moment'))
    elif not step.bad_activations:
        raise ProtocolError(f'{where}: needs a direction, a force/moment or bad_activations')
    elif 'fraction' in entry:
        raise ProtocolError(f'{where}: fraction without a direction')
    return step


def _expanded(expand, path):
    """Return the step entries of an `expand:` block."""
    where = f'protocol {path}: expand'
    if not isinstance(expand, dict):
        raise ProtocolError(f'{where} must be a mapping')
    unknown = sorted(set(expand) - EXPAND_KEYS)
    if unknown:
        raise ProtocolError(f'{where}: unknown field(s) {", ".join(map(str, unknown))}')
    directions, fractions = expand.get('directions', []), expand.get('fractions', [1.0])
    if not isinstance(directions, list) or not isinstance(fractions, list):
        raise ProtocolError(f'{where}: directions and fractions must be lists')
    entries = []
    for direction in directions:
        for fraction in fractions:
            if isinstance(fraction, bool) or not isinstance(fraction, (int, float)):
                raise ProtocolError(f'{where}: fraction {fraction!r} is not a number')
            label = f'{direction}_{round(100 * fraction)}' if math.isfinite(fraction) else 'x'
            entries.append({'label': label, 'direction': direction, 'fraction': fraction,
                            'hold': expand.get('hold', 1.2)})
    return entries


def load_protocol(path):
    """
    Read and check a protocol file completely; return a Protocol.

    Every step is checked before anything runs (numbers finite and in range, directions
    known, no unknown fields); a ProtocolError names the file, the step and the field.
    """
    from neck_muscle_allocator.allocator import MVC_DIRECTIONS, VARIANTS
    path = pathlib.Path(path)
    if not path.is_file():
        raise ProtocolError(f'protocol file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ProtocolError(f'protocol {path} is not valid YAML: {error}') from None
    if not isinstance(data, dict):
        raise ProtocolError(f'protocol {path}: expected a mapping')
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ProtocolError(f'protocol {path}: unknown field(s) {", ".join(map(str, unknown))}')
    steps = data.get('steps') or []
    if not isinstance(steps, list):
        raise ProtocolError(f'protocol {path}: steps must be a list')
    entries = list(steps)
    if data.get('expand'):
        entries += _expanded(data['expand'], path)
    if not entries:
        raise ProtocolError(f'protocol {path}: no steps')
    variant = str(data.get('variant', 'full'))
    if variant not in VARIANTS:
        raise ProtocolError(f'protocol {path}: unknown variant {variant!r}; use one of '
                            f'{", ".join(VARIANTS)}')
    directions = list(MVC_DIRECTIONS)
    steps = [_step(entry, i, directions) for i, entry in enumerate(entries)]
    settle = _number(data, 'settle', 0.5, f'protocol {path}', 0.0, MAX_HOLD_S)
    name = str(data.get('protocol', path.stem))[:MAX_LABEL_CHARS]
    return Protocol(name, variant, settle, steps)
