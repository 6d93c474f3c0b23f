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


def _vector(value, where, name):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ProtocolError(f'{where}: {name} must be a list of 3 numbers')
    try:
        return [float(v) for v in value]
    except (TypeError, ValueError):
        raise ProtocolError(f'{where}: {name} must be numbers, got {value!r}') from None


def _step(entry, index):
    where = f'step {index + 1}'
    if not isinstance(entry, dict):
        raise ProtocolError(f'{where}: expected a mapping')
    label = str(entry.get('label', f'step_{index + 1}'))
    where = f'step {index + 1} ({label})'
    try:
        hold = float(entry.get('hold', 1.0))
    except (TypeError, ValueError):
        raise ProtocolError(f'{where}: hold must be a number') from None
    if not (hold > 0 and math.isfinite(hold)):
        raise ProtocolError(f'{where}: hold must be > 0 s')
    step = Step(label, hold, burst=int(entry.get('burst', 1)),
                bad_activations=int(entry.get('bad_activations', 0)))
    if step.burst < 1:
        raise ProtocolError(f'{where}: burst must be >= 1')
    if 'direction' in entry:
        step.direction = str(entry['direction'])
        step.fraction = float(entry.get('fraction', 1.0))
        if not 0.0 <= step.fraction <= 10.0:
            raise ProtocolError(f'{where}: fraction must be in [0, 10]')
    elif 'force' in entry or 'moment' in entry:
        step.load = (_vector(entry.get('force', [0, 0, 0]), where, 'force')
                     + _vector(entry.get('moment', [0, 0, 0]), where, 'moment'))
    elif not step.bad_activations:
        raise ProtocolError(f'{where}: needs a direction, a force/moment or bad_activations')
    return step


def load_protocol(path):
    """Read and check a protocol file; return a Protocol."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise ProtocolError(f'protocol file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ProtocolError(f'protocol {path} is not valid YAML: {error}') from None
    if not isinstance(data, dict):
        raise ProtocolError(f'protocol {path}: expected a mapping')
    entries = list(data.get('steps') or [])
    expand = data.get('expand')
    if expand:
        for direction in expand.get('directions', []):
            for fraction in expand.get('fractions', [1.0]):
                entries.append({'label': f'{direction}_{round(100 * fraction)}',
                                'direction': direction, 'fraction': fraction,
                                'hold': expand.get('hold', 1.2)})
    if not entries:
        raise ProtocolError(f'protocol {path}: no steps')
    steps = [_step(entry, i) for i, entry in enumerate(entries)]
    return Protocol(str(data.get('protocol', path.stem)), str(data.get('variant', 'full')),
                    float(data.get('settle', 0.5)), steps)
