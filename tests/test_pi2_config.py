"""The settings of a PI^2 run and the clinician limits: validation, defaults, serialisation."""

import math

import numpy as np
import pytest

from exogait.models.pi2_config import (
    DEFAULT_KT_HIGH,
    DEFAULT_KT_LOW,
    DEFAULT_KT_SIGMA,
    DEFAULT_KT_SIGMA_DECAY,
    DEFAULT_LAMBDA,
    PI2Config,
    default_kt_config,
)


def test_config_round_trips_through_to_dict_and_is_hashable() -> None:
    cfg = default_kt_config(control_cost=np.diag([0.01, 0.02]), seed=3)
    again = PI2Config(**cfg.to_dict())
    assert again == cfg and hash(again) == hash(cfg)
    assert cfg.dim == 2
    assert (cfg.sigma, cfg.low, cfg.high) == (DEFAULT_KT_SIGMA, DEFAULT_KT_LOW, DEFAULT_KT_HIGH)
    assert cfg.sigma_decay == DEFAULT_KT_SIGMA_DECAY


def test_only_the_symmetric_part_of_the_control_cost_must_be_semi_definite() -> None:
    # [[0, 1], [-1, 0]] has no symmetric part: theta^T R theta = 0, a valid (zero) cost.
    cfg = default_kt_config(control_cost=[[0.0, 1.0], [-1.0, 0.0]])
    assert cfg.control_cost == ((0.0, 1.0), (-1.0, 0.0))


@pytest.mark.parametrize(
    ("overrides", "name"),
    [
        ({"n_rollouts": 1}, "n_rollouts"),
        ({"n_rollouts": 2.5}, "n_rollouts"),
        ({"n_steps": 0}, "n_steps"),
        ({"lam": 0.0}, "lam"),
        ({"lam": -0.1}, "lam"),
        ({"lam": math.nan}, "lam"),
        ({"sigma": (0.1, -0.01)}, "sigma"),
        ({"sigma": (0.1, math.inf)}, "sigma"),
        ({"sigma_decay": 0.0}, "sigma_decay"),
        ({"sigma_decay": 1.1}, "sigma_decay"),
        ({"low": (3.5, -0.4)}, "low"),
        ({"low": (0.5,)}, "low"),
        ({"high": (3.0, 0.5, 1.0)}, "high"),
        ({"high": (3.0, math.nan)}, "high"),
        ({"control_cost": np.eye(3)}, "control_cost"),
        ({"control_cost": -np.eye(2)}, "control_cost"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_config_names_the_argument(overrides: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        default_kt_config(**overrides)


def test_defaults_are_the_documented_ones() -> None:
    cfg = default_kt_config()
    assert (cfg.n_rollouts, cfg.n_steps, cfg.lam) == (5, 6, DEFAULT_LAMBDA) == (5, 6, 0.1)
    assert cfg.control_cost == ((0.0, 0.0), (0.0, 0.0))
    assert PI2Config(sigma=(0.1,), low=(0.0,), high=(1.0,)).sigma_decay == 1.0
