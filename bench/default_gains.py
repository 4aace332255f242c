"""What the default-gain rule (``fnnsmc_cg.tuning``) gives, against the paper's presets.

    python -m bench.default_gains [--robot paper] [--scenarios nominal payload disturbance]

Prints, per controller and scenario, the RMS tracking error per joint [rad], the peak torque
[N m] and the chattering index [N m/sample].  On the paper arm the paper's presets are run too.
"""
from __future__ import annotations

import argparse
import time

from fnnsmc_cg import presets, tuning
from fnnsmc_cg.sim.metrics import compute_metrics
from fnnsmc_cg.robot_formats import resolve_robot
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import simulate

RULES = {
    "pid": tuning.model_pid,
    "ct": tuning.model_ct,
    "smc": tuning.model_smc,
    "fnnsmc": tuning.model_fnnsmc,
    "fnnsmc_full": lambda m, Ts, name: tuning.model_fnnsmc(m, Ts, compensation="full", name=name),
}


def _row(label: str, ctrl, scenario) -> str:
    t0 = time.perf_counter()
    m = compute_metrics(simulate(ctrl, scenario))
    j = lambda v: " / ".join(f"{x:.4g}" for x in v)  # noqa: E731
    return (f"{label:24s} {scenario if isinstance(scenario, str) else scenario.name:12s} rms {j(m.rms_error)}  "
            f"max tau {j(m.max_torque)}  chattering {j(m.chattering_index)}  ({time.perf_counter() - t0:.1f} s)")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="paper")
    p.add_argument("--scenarios", nargs="+", default=None)
    p.add_argument("--Ts", type=float, default=presets.TS)
    a = p.parse_args(argv)
    model = resolve_robot(a.robot)
    paper = a.robot in presets.PAPER_ROBOTS
    scenarios = a.scenarios or (["nominal", "payload", "disturbance"] if paper else ["sine"])
    print(f"robot {model.name}, Ts = {a.Ts:g} s; rule: {tuning.gain_rule(model, a.Ts).to_dict()}")
    for sc in scenarios:
        scen = get_scenario(sc) if paper else get_scenario(sc, robot=a.robot)
        for name, rule in RULES.items():
            print(_row(f"{name} (rule)", rule(model, a.Ts, name=f"{model.name}_{name}_rule"), scen), flush=True)
        if paper:
            for name in ("pid", "ct", "smc", "fnnsmc"):
                print(_row(f"{name} (paper preset)", presets.get_controller(name, Ts=a.Ts), scen), flush=True)


if __name__ == "__main__":
    main()
