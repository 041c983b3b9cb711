"""The fast simulator path: a C kernel (kernel.c, built by `python -m sim.fast.build`) that runs
whole sim.step() calls of control ticks, with the medium physics of sim.medium, mj_step through
libmujoco and, optionally, the geometric controller's generated C. sim.simulator uses it when it
is built and falls back to its numpy path otherwise."""

from sim.fast.hook import ControllerHook

__all__ = ["ControllerHook"]
