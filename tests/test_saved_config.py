"""A saved config read back: a field added later with a behaviour-changing default keeps the
value the run was trained with."""

from __future__ import annotations

import warnings

import pytest
from omegaconf import OmegaConf

from usv_rl import compose
from usv_rl.saved_config import read_saved_config


def saved(*overrides: str, drop: str | None = None) -> dict:
    """The resolved config a run would save, without the algo field ``drop`` (an older run)."""
    data = OmegaConf.to_container(compose(list(overrides)), resolve=True, enum_to_str=True)
    if drop is not None:
        del data["algo"][drop]
    return data


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_a_run_saved_before_the_smoothness_term_reads_back_without_it(algo):
    old = read_saved_config(saved(f"algo={algo}", drop="actor_smoothness_weight"))
    assert old.algo.actor_smoothness_weight == 0.0


def test_a_run_saved_with_the_term_keeps_its_weight():
    assert read_saved_config(saved("algo=ddpg")).algo.actor_smoothness_weight == 2.0
    chosen = saved("algo=ddpg", "algo.actor_smoothness_weight=0.5")
    assert read_saved_config(chosen).algo.actor_smoothness_weight == 0.5


def test_a_learner_without_the_field_does_not_gain_it():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # read_saved_config warns of the fields it drops
        back = read_saved_config(saved("algo=a2c"))
    assert "actor_smoothness_weight" not in back.algo
