"""The bundled td3-lstm of session 21 (squeeze + rotate recipe) crosses env2 water-to-air, where
the sessions 14-20 student hovered in front of the half wall until its step limit (26 time-outs
in 100; docs/agents.md, "Why td3-lstm hovers" and "Bundled: squeeze + rotate for all four
agents"). Real env, real policy, the EKF in the loop, the Table I row's first trials."""

from huauv_stack.learn.evaluation import run_row


def test_the_bundled_td3_lstm_crosses_env2_water_to_air_without_hovering():
    row, _ = run_row("bundled:td3-lstm", "env2", "water-air", trials=3, seed=0, localization="ekf",
                     progress=False)
    assert row["timeouts"] == 0, row["misses"]
    assert row["successes"] == 3, row["misses"]
    # no stall on the way: the Table I row (100 trials) has 49.12 +- 1.46 s in air, the sessions
    # 14-20 student's arrivals 59.02 +- 15.59 s
    assert row["t_air_mean"] < 55.0
