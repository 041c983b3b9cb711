"""EKF cost per call, through the public message path (`RelativeEkf.process`), on a synthetic
air -> water -> air flight with tank-profile noise: the IMU prediction and the aiding updates.

cpu_fraction_200hz: the share of one core the filter takes with a 200 Hz IMU plus the aiding
updates at the profile's rates in the busier medium (air: positioning + barometer; water: USBL +
depth), from the medians. The issue's goal is < 0.02.
"""

from __future__ import annotations

import statistics
import time

from controllers.measurements import AttitudeSample, BaroReading, DepthReading, ImuSample
from controllers.noise import profile
from huauv_stack.companion.ekf.filter import RelativeEkf
from huauv_stack.companion.ekf.params import EkfParams
from huauv_stack.companion.ekf.synthetic import synthetic_flight


def _timed_pass(messages, params) -> dict[str, list[float]]:
    ekf = RelativeEkf(params)
    times: dict[str, list[float]] = {"imu": [], "position3": [], "scalar": [], "attitude": []}
    clock = time.perf_counter
    for m in messages:
        t0 = clock()
        used = ekf.process(m)
        dt = clock() - t0
        if not used:
            continue
        if isinstance(m, ImuSample):
            times["imu"].append(dt)
        elif isinstance(m, AttitudeSample):
            times["attitude"].append(dt)
        elif isinstance(m, DepthReading | BaroReading):
            times["scalar"].append(dt)
        else:
            times["position3"].append(dt)
    return times


def run(quick: bool = False) -> dict:
    noise = profile("tank")
    params = EkfParams.from_profile(noise)
    flight = synthetic_flight(0, noise)
    msgs = flight.messages
    _timed_pass(msgs[:2000], params)  # warm up
    acc: dict[str, list[float]] = {}
    for _ in range(1 if quick else 3):
        for k, v in _timed_pass(msgs, params).items():
            acc.setdefault(k, []).extend(v)
    med = {k: statistics.median(v) * 1e6 for k, v in acc.items()}
    air_hz = noise.positioning.rate_hz + noise.baro.rate_hz
    water_hz = noise.usbl.rate_hz + noise.depth.rate_hz
    # Positioning / USBL fixes are 3-D updates, depth / baro 1-D; charge the busier medium.
    air_us = noise.positioning.rate_hz * med["position3"] + noise.baro.rate_hz * med["scalar"]
    water_us = noise.usbl.rate_hz * med["position3"] + noise.depth.rate_hz * med["scalar"]
    imu_us = med["imu"] + med["attitude"]  # one attitude sample rides with each IMU sample
    cpu = (200.0 * imu_us + max(air_us, water_us)) * 1e-6
    return {
        "predict_us": round(med["imu"], 2),
        "update_us": round(med["position3"], 2),
        "update_scalar_us": round(med["scalar"], 2),
        "attitude_us": round(med["attitude"], 2),
        "cpu_fraction_200hz": round(cpu, 5),
        "aiding_rate_hz": max(air_hz, water_hz),
        "samples": {k: len(v) for k, v in acc.items()},
    }
