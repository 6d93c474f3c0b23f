"""
Validation of the numbers that arrive from outside (messages, files) before they are used.

Every check raises InputError with a reason a person can act on; callers log the reason and
drop the input, so that a bad message never reaches the simulation or the solver.
"""

import numpy as np


class InputError(ValueError):
    """An input was refused; str(error) says why."""


def finite_vector(values, length, what):
    """
    Return `values` as a float array of `length`, or raise InputError.

    values: sequence of numbers; length: expected number of elements; what: name for the
    message (e.g. 'activation').
    """
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise InputError(f'{what}: expected a flat array, got shape {array.shape}')
    if array.shape[0] != length:
        raise InputError(f'{what}: expected {length} elements, got {array.shape[0]}')
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise InputError(f'{what}: non-finite value {float(array[bad[0]])} at index {bad[0]}'
                         f' ({bad.size} in all)')
    return array


def activation_vector(names, activations, known_names, forces=None):
    """
    Check a named activation message and return activations in the model's order.

    names: segment names as received; activations: values [-] in [0, 1]; known_names: the
    model's segment names in model order; forces: optional parallel array [N] that must have
    the same length. Names may come in any order but must be known and unique. Returns a
    float array of len(known_names) with zeros for segments the message does not name.
    """
    names = list(names)
    count = len(names)
    acts = np.asarray(activations, dtype=float)
    if acts.ndim != 1 or acts.shape[0] != count:
        raise InputError(f'array lengths differ: {count} names, {acts.size} activations')
    if forces is not None and len(forces) not in (0, count):
        raise InputError(f'array lengths differ: {count} names, {len(forces)} forces')
    finite_vector(acts, count, 'activation')
    if forces is not None and len(forces):
        finite_vector(forces, count, 'force')
    out_of_range = np.flatnonzero((acts < 0.0) | (acts > 1.0))
    if out_of_range.size:
        i = out_of_range[0]
        raise InputError(f'activation of {names[i]!r} is {acts[i]:g}, outside [0, 1]')
    if names == list(known_names):
        # The model's own order, as the allocator sends it (one list comparison instead of
        # a lookup per segment, on every message).
        return acts.copy()
    index = {name: i for i, name in enumerate(known_names)}
    order = np.empty(count, dtype=int)
    seen = set()
    for k, name in enumerate(names):
        if name in seen:
            raise InputError(f'segment name {name!r} appears twice')
        seen.add(name)
        try:
            order[k] = index[name]
        except KeyError:
            raise InputError(f'unknown muscle segment {name!r}') from None
    result = np.zeros(len(known_names))
    result[order] = acts
    return result


def complete_activation_vector(names, activations, known_names, forces=None):
    """
    Return the activations in model order if the simulator would apply them, else raise.

    The one acceptance rule for activation messages, shared by the simulator (which applies
    them) and the validator (which must compare only what the simulator applied):
    activation_vector's checks and every one of the model's segments named.
    """
    values = activation_vector(names, activations, known_names, forces)
    if len(names) != len(known_names):
        raise InputError(f'{len(names)} activations, the model has {len(known_names)}')
    return values


def wrench_vector(force, torque, what='wrench'):
    """Return a 6-vector [fx, fy, fz, mx, my, mz] (N, N m) from two 3-sequences, or raise."""
    values = np.concatenate([np.asarray(force, dtype=float).ravel(),
                             np.asarray(torque, dtype=float).ravel()])
    return finite_vector(values, 6, what)
