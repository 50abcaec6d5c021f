"""The record of a PI^2 run: each update read-only and exact through JSON."""

import json

import numpy as np
import pytest

from exogait.models.pi2 import PI2
from exogait.models.pi2_config import default_kt_config
from exogait.models.pi2_history import PI2Update, frozen


def one_update() -> PI2Update:
    opt = PI2(default_kt_config(seed=2), (1.5, 0.1))
    samples = opt.ask()
    opt.tell(np.outer((samples[:, 0] - 1.7) ** 2, np.arange(1.0, 7.0)))
    return opt.record_evaluation(0.25)


def test_an_update_round_trips_through_json_exactly() -> None:
    update = one_update()
    again = PI2Update.from_dict(json.loads(json.dumps(update.to_dict())))
    assert again.to_dict() == update.to_dict()
    assert again.evaluation_cost == 0.25
    for name in ("theta", "samples", "costs", "S", "P", "dtheta", "theta_new", "sigma"):
        np.testing.assert_array_equal(getattr(again, name), getattr(update, name))
        assert not getattr(again, name).flags.writeable


def test_deltas_and_rollout_costs() -> None:
    update = one_update()
    np.testing.assert_array_equal(update.deltas, update.samples - update.theta)
    np.testing.assert_array_equal(update.rollout_costs, update.costs.sum(axis=1))
    assert update.samples.shape == (5, 2) and update.costs.shape == (5, 6)


def test_frozen_is_a_read_only_float_copy() -> None:
    source = np.array([1, 2, 3])
    out = frozen(source)
    assert out.dtype == float and not out.flags.writeable
    source[0] = 9
    assert out[0] == 1.0
    with pytest.raises(ValueError):
        out[0] = 0.0
