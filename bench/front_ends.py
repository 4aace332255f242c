"""The robot front ends against independent rigid-body libraries: the largest error per quantity.

    python -m bench.front_ends

For each front end of ``tests/test_pinocchio.py`` (the URDFs of ``tests/data`` through
``from_urdf``; the chain and DH front ends through a URDF written from the chain) it evaluates
M, C qdot, G and the inverse dynamics at ``POINTS`` random points against Pinocchio, and the DH
front end against Robotics Toolbox's own models when ``roboticstoolbox-python`` is installed.
Prints a Markdown table of the largest absolute errors.
"""
from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np

from symbolic.model import robot
from symbolic.model.urdf import from_urdf

_TESTS = Path(__file__).resolve().parents[1] / "tests" / "test_pinocchio.py"


def _load_test_module():
    spec = importlib.util.spec_from_file_location("fnnsmc_front_end_oracles", _TESTS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    warnings.simplefilter("ignore")
    T = _load_test_module()
    rows = []
    for spec in T.URDFS.values():
        m = from_urdf(T.DATA / spec["file"], gravity=spec["gravity"], tip=spec.get("tip"), friction=None)
        pm = T._pin_from_file(T.DATA / spec["file"], spec["gravity"], spec.get("lock", ()))
        rows.append((f"from_urdf {spec['file']}", "Pinocchio", T.max_errors(m, pm)))
    for key, make in T.FRONT_ENDS.items():
        m = make()
        rows.append((key, "Pinocchio (URDF from the chain)", T.max_errors(m, T._pin_from_chain(m))))
    if importlib.util.find_spec("roboticstoolbox") is not None:
        import roboticstoolbox as rtb

        for name in ("Puma560", "Stanford", "Panda"):
            r = getattr(rtb.models.DH, name)().nofriction(coulomb=True, viscous=True)
            m = T._from_rtb(r, name.lower())
            rng, e = np.random.default_rng(1), dict(M=0.0, Cqdot=0.0, G=0.0, inverse=0.0)
            for _ in range(T.POINTS):
                q, v, a = rng.uniform(-1.5, 1.5, r.n), rng.uniform(-2, 2, r.n), rng.uniform(-2, 2, r.n)
                if name == "Stanford":
                    q[2] = rng.uniform(0.1, 0.5)
                e["M"] = max(e["M"], abs(m.eval_M(q) - r.inertia(q)).max())
                e["Cqdot"] = max(e["Cqdot"], abs(m.eval_C(q, v) @ v - r.coriolis(q, v) @ v).max())
                e["G"] = max(e["G"], abs(m.eval_G(q) - r.gravload(q)).max())
                e["inverse"] = max(e["inverse"], abs(m.eval_inverse(q, v, a) - r.rne(q, v, a)).max())
            kind = "modified" if r.mdh else "standard"
            rows.append((f"dh_arm of RTB's {name} ({kind} DH, {''.join('P' if l.isprismatic else 'R' for l in r.links)})",
                         "Robotics Toolbox", e))
    else:
        print("(roboticstoolbox-python is not installed: the RTB rows are left out)")
    print("| front end | oracle | M | C qdot | G | inverse dynamics |\n|---|---|---|---|---|---|")
    for k, o, e in rows:
        print(f"| {k} | {o} | " + " | ".join(f"{e[x]:.1e}" for x in ("M", "Cqdot", "G", "inverse")) + " |")


if __name__ == "__main__":
    main()
