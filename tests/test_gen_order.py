"""`--order 1` gives the first-order model exactly; the default adds the second-order terms."""

from __future__ import annotations

import numpy as np
from test_gen_common import machine, python_module, random_inputs, scaled_values

from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.exact import ExactModel


def test_order_1_is_the_first_order_model_and_order_2_is_closer_to_the_exact_chain():
    m = machine("trt_gear5")
    rng = np.random.default_rng(4)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 300)
    first = python_module(m, values=values, order=1).error(**inputs)
    second = python_module(m, values=values).error(**inputs)
    assert np.abs(first - FirstOrderModel(m).error(inputs, values)).max() < 1e-9
    truth = ExactModel(m).error(inputs, values)
    assert np.abs(second - truth).max() < 1e-3 < np.abs(first - truth).max()
