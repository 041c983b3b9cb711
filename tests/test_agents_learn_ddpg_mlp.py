"""DDPG-MLP learns the tiny 2-D reach in the real env well above chance within a CPU
minute (the task and the settings: tests/test_agents_learn_common.py)."""

import pytest
from test_agents_learn_common import check_learns

pytestmark = pytest.mark.slow


def test_ddpg_mlp_learns_tiny_reach_within_a_cpu_minute(tmp_path):
    check_learns(tmp_path, "ddpg-mlp")


def test_ddpg_mlp_learns_tiny_reach_in_bf16(tmp_path):
    check_learns(tmp_path, "ddpg-mlp", precision="bf16")
