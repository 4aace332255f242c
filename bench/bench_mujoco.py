"""MuJoCo as the plant against the toolkit's: tracking with and without Coulomb friction, and the loop times.

Usage::

    python -m bench.bench_mujoco                                    # paper arm, nominal, FNN-SMC and PID
    python -m bench.bench_mujoco --robot ur5 --coulomb 2 --viscous 0.5
    python -m bench.bench_mujoco --duration 1                        # a quick run

Per controller and case (``friction``: the arm's Coulomb levels, or ``--coulomb``; ``no_coulomb``:
the viscous friction only): the RMS tracking error per joint on each plant, max |q_mujoco - q_toolkit|
per joint, and the wall time of the two sample loops side by side (the toolkit's compiled closed
loop, :func:`fnnsmc_cg.sim.simulate.simulate`; MuJoCo stepped from Python with the compiled
controller step, :func:`fnnsmc_cg.sim.mujoco_plant.simulate`).  Needs the extra ``fnnsmc-cg[mujoco]``.
"""
from __future__ import annotations

import argparse

from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.mujoco_plant import friction_comparison


def main(argv=None) -> int:
    """Print the comparison (module docstring); returns 0."""
    ap = argparse.ArgumentParser(prog="python -m bench.bench_mujoco",
                                 description="the toolkit's plant and MuJoCo's under the same controller")
    ap.add_argument("--controller", action="append", default=None, help="default: fnnsmc and pid")
    ap.add_argument("--robot", default=None, help="default: the paper arm (nominal); else the sine scenario")
    ap.add_argument("--coulomb", type=float, default=None, help="Coulomb level on every joint [N m]")
    ap.add_argument("--viscous", type=float, default=None, help="viscous coefficient on every joint [N m s/rad]")
    ap.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    args = ap.parse_args(argv)
    n = get_scenario("nominal" if args.robot is None else "sine", robot=args.robot).n
    for name in args.controller or ["fnnsmc", "pid"]:
        res = friction_comparison(name, args.robot, duration=args.duration,
                                  coulomb=None if args.coulomb is None else [args.coulomb] * n,
                                  viscous=None if args.viscous is None else [args.viscous] * n)
        for label, r in res.items():
            print(f"{name} on {args.robot or 'paper_arm'}, {label}: rms toolkit "
                  + " ".join(f"{x:.5g}" for x in r["rms_toolkit"]) + " | mujoco "
                  + " ".join(f"{x:.5g}" for x in r["rms_mujoco"]) + " | max |dq| "
                  + " ".join(f"{x:.2g}" for x in r["max_dq"])
                  + f" rad | loop toolkit {1e3 * r['loop_toolkit_s']:.1f} ms, mujoco {1e3 * r['loop_mujoco_s']:.1f} ms"
                  + f" ({r['samples']} samples)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
