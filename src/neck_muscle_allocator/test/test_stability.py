"""The held neck under the static model's activations: curved paths keep it from buckling."""

from neck_muscle_allocator.allocator import MuscleAllocator
from neck_muscle_allocator.static_model import StaticModel
from neck_sim.simulation import NeckModel
from neck_sim.stability import held_stability
import numpy as np


def test_extension_and_twist_at_half_strength_do_not_buckle():
    """
    50 % MVC extension and axial rotation: no unstable mode with the weld.

    With straight lines between attachments (no via points on the vertebrae spanned) the
    same activations gave 7 and 6 negative eigenvalues (issue 10 note).
    """
    neck = NeckModel()
    allocator = MuscleAllocator(StaticModel.load(), 'full')
    for direction in ('extension', 'axial_rotation_left'):
        load = 0.5 * allocator.mvc(direction)[0] * allocator.unit_direction(direction)
        activation = allocator.allocate(load[:3], load[3:]).activation
        assert np.any(activation > 0.05)
        result = held_stability(neck, activation, 'rigid')
        assert result.unstable_modes == 0, (direction, result.eigenvalues[:3])
