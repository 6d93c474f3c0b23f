"""The one acceptance rule for activation messages (simulator and validator)."""

from neck_sim.checks import complete_activation_vector, InputError
import numpy as np
import pytest

NAMES = ['a_r', 'a_l', 'b_r']


def test_complete_messages_are_reordered_into_model_order():
    """Names in any order, all present: the values come back in the model's order."""
    values = complete_activation_vector(['b_r', 'a_r', 'a_l'], [0.3, 0.1, 0.2], NAMES,
                                        [3.0, 1.0, 2.0])
    assert np.allclose(values, [0.1, 0.2, 0.3])


@pytest.mark.parametrize('names, activations, reason', [
    (['a_r', 'a_l'], [0.1, 0.2], '2 activations, the model has 3'),
    (['a_r', 'a_l', 'c_r'], [0.1, 0.2, 0.3], "unknown muscle segment 'c_r'"),
    (['a_r', 'a_l', 'a_l'], [0.1, 0.2, 0.3], 'appears twice'),
    (['a_r', 'a_l', 'b_r'], [0.1, np.nan, 0.3], 'non-finite'),
    (['a_r', 'a_l', 'b_r'], [0.1, 1.5, 0.3], 'outside [0, 1]'),
    (['a_r', 'a_l', 'b_r'], [0.1, 0.2], 'array lengths differ'),
])
def test_what_the_simulator_refuses(names, activations, reason):
    """Every refusal says why; the validator uses the same function, so it refuses the same."""
    with pytest.raises(InputError, match=reason.replace('[', r'\[')):
        complete_activation_vector(names, activations, NAMES)
