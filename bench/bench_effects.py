"""Size of each sensing, actuation and model-error effect: RMS tracking error and chattering with and without it.

For each arm (the paper arm in ``nominal``, and a 6-joint arm in ``sine``) and controller, every
effect alone and all of them together, a 10 s run (compiled loop); the table gives the largest
over the joints of the RMS error [rad] and of the chattering index (mean ``|tau_k - tau_{k-1}|``
per sample [N m]), with the joint, and the largest torque.  The same runs as::

    fnnsmc-cg simulate --controller fnnsmc [--robot ur5] --encoder 4096 --velocity difference ...

Usage (from the repository root)::

    python -m bench.bench_effects [--robots paper ur5] [--controllers fnnsmc] [--duration 10]
"""
from __future__ import annotations

import argparse
import warnings

import numpy as np

from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.metrics import compute_metrics
from fnnsmc_cg.sim.simulate import simulate

F5 = dict(velocity="filter", velocity_time_constant=0.005)
#: The effects: label -> (CLI options, simulate() keyword arguments).
EFFECTS = {
    "ideal": ("", {}),
    "encoder 12 bit, exact velocity": ("--encoder 4096", dict(sensing=dict(encoder=4096))),
    "encoder 12 bit + backward difference": ("--encoder 4096 --velocity difference",
                                             dict(sensing=dict(encoder=4096, velocity="difference"))),
    "encoder 12 bit + filter 5 ms": ("--encoder 4096 --velocity filter --velocity-time-constant 0.005",
                                     dict(sensing=dict(encoder=4096, **F5))),
    "encoder 12 bit + observer 200 rad/s": ("--encoder 4096 --velocity observer --velocity-bandwidth 200",
                                            dict(sensing=dict(encoder=4096, velocity="observer",
                                                              velocity_bandwidth=200.0))),
    "encoder 16 bit + backward difference": ("--encoder 65536 --velocity difference",
                                             dict(sensing=dict(encoder=65536, velocity="difference"))),
    "noise 1e-4 rad + filter 5 ms": ("--noise 1e-4 --velocity filter --velocity-time-constant 0.005",
                                     dict(sensing=dict(noise=1e-4, **F5))),
    "measurement delay 2 samples": ("--delay 2", dict(sensing=dict(delay=2))),
    "actuator lag 2 ms": ("--actuator-lag 0.002", dict(actuation=dict(lag=0.002))),
    "actuator delay 1 sample": ("--actuator-delay 1", dict(actuation=dict(delay=1))),
    "torque step 0.1 N m": ("--torque-step 0.1", dict(actuation=dict(torque_step=0.1))),
    "model error 10 % inertial, 20 % friction": ("--model-error 0.1:0.2",
                                                 dict(model_error=dict(inertial=0.1, friction=0.2))),
    "all (12 bit, 1e-4 noise, delay 1, filter 5 ms, lag 2 ms, delay 1, 0.01 N m)": (
        "--encoder 4096 --noise 1e-4 --delay 1 --velocity filter --velocity-time-constant 0.005 "
        "--actuator-lag 0.002 --actuator-delay 1 --torque-step 0.01",
        dict(sensing=dict(encoder=4096, noise=1e-4, delay=1, **F5),
             actuation=dict(lag=0.002, delay=1, torque_step=0.01))),
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["paper", "ur5"])
    p.add_argument("--controllers", nargs="+", default=["fnnsmc"])
    p.add_argument("--duration", type=float, default=10.0)
    a = p.parse_args(argv)
    warnings.simplefilter("ignore", FutureWarning)
    print("| arm | controller | effect | RMS error, worst joint [rad] | chattering, worst joint [N m/sample] | "
          "max torque [N m] | diverged | CLI options |")
    print("|---|---|---|---|---|---|---|---|")
    for robot in a.robots:
        rb = None if robot == "paper" else robot
        sc = get_scenario("nominal" if rb is None else "sine", robot=rb)
        for name in a.controllers:
            ctrl = controller_for(name, rb)
            for label, (opts, kw) in EFFECTS.items():
                r = simulate(ctrl, sc, duration=a.duration, **kw)
                m = compute_metrics(r)
                je, jc = int(np.argmax(m.rms_error)), int(np.argmax(m.chattering_index))
                div = "" if r.diverged is None else f"at {r.diverged['t']:g} s"
                print(f"| {sc.robot_name} | {name} | {label} | {m.rms_error[je]:.4g} (joint {je + 1}) | "
                      f"{m.chattering_index[jc]:.4g} (joint {jc + 1}) | {max(m.max_torque):.4g} | {div} | "
                      f"`{opts}` |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
