"""Model mismatch: the plant's inertial parameters and friction off the controller's nominal values, seeded.

:func:`with_model_error` draws one relative error per parameter, uniform in ``[-r, r]``, from
``numpy.random.default_rng([seed, 7919])`` in a fixed order (body by body: mass, the three centre-of-mass
coordinates, the three principal scalings of the inertia tensor, then per joint the armature; then per
joint the Coulomb level and the viscous coefficient), and derives the model again from the changed chain::

    m' = m (1 + e_m),  c' = c * (1 + e_c) (per coordinate)
    Sigma = tr(I)/2 E - I  (the body's second moments of mass),  Sigma' = S Sigma S,  S = diag(sqrt(1 + e_I))
    I' = tr(Sigma') E - Sigma'
    armature' = armature (1 + e_a),  Fc' = Fc (1 + e_Fc),  Fv' = Fv (1 + e_Fv)

Scaling the second moments (not the inertia tensor itself) keeps the body physically consistent
(``Sigma' >= 0``, so the principal moments keep the triangle inequality ``I1 + I2 >= I3``); each
axis's second moment changes by the factor ``1 + e_I``.  The controller's model is not touched:
the mismatch is between the two.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from symbolic.errors import ModelError, check_model
from symbolic.model.chain import Body
from symbolic.model.robot import RobotModel, from_chain

__all__ = ["with_model_error"]


def _rel(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 <= v < 1:
        raise ModelError(f"{name}: expected a relative error in [0, 1), got {v!r}")
    return float(v)


def with_model_error(model: RobotModel, inertial: float = 0.0, friction: float = 0.0, seed: int = 0) -> RobotModel:
    """The arm with seeded relative errors of its inertial parameters and friction (module docstring).

    Parameters
    ----------
    model : RobotModel
        A model built from a serial chain (``model.chain``), e.g. the paper arm, a DH or URDF arm.
    inertial : float
        Largest relative error of each inertial parameter, in [0, 1).
    friction : float
        Largest relative error of each friction coefficient, in [0, 1).
    seed : int
        Seed of the draws, >= 0.

    Returns
    -------
    RobotModel
        ``model`` itself when both errors are 0; else the changed arm, same name, limits and
        friction model, ``parameters["model_error"]`` recording the draws.

    Raises
    ------
    ModelError
        A bad error or seed, or a model without a chain.
    """
    check_model("model", model)
    inertial, friction = _rel("model_error.inertial", inertial), _rel("model_error.friction", friction)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ModelError(f"model_error.seed: expected an integer >= 0, got {seed!r}")
    if inertial == 0.0 and friction == 0.0:
        return model
    if model.chain is None:
        raise ModelError(f"model: the model error needs a chain-built arm (the inertial parameters); {model.name!r} "
                         "has none")
    rng = np.random.default_rng([int(seed), 7919])
    chain = model.chain
    bodies, draws = [], []
    for b in chain.bodies:
        e = inertial * (2.0 * rng.random(7) - 1.0)
        s = np.sqrt(1.0 + e[4:7])
        inertia = np.asarray(b.inertia, float)
        sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia        # the second moments of the mass
        sigma = (s[:, None] * sigma) * s[None, :]
        inertia = np.trace(sigma) * np.eye(3) - sigma
        bodies.append(Body(b.name, b.mass * (1.0 + e[0]), tuple(np.asarray(b.com, float) * (1.0 + e[1:4])),
                           0.5 * (inertia + inertia.T)))
        draws.append(e.tolist())
    joints = []
    for j in chain.joints:
        e = inertial * (2.0 * rng.random() - 1.0)
        joints.append(replace(j, armature=j.armature * (1.0 + e)))
    fr = model.friction
    ef = friction * (2.0 * rng.random((model.n, 2)) - 1.0)
    fr2 = replace(fr, coulomb=tuple(float(c) * (1.0 + ef[i, 0]) for i, c in enumerate(fr.coulomb)),
                  viscous=tuple(float(v) * (1.0 + ef[i, 1]) for i, v in enumerate(fr.viscous)))
    params = dict(model.parameters)
    params["model_error"] = {"inertial": inertial, "friction": friction, "seed": int(seed)}
    return from_chain(replace(chain, bodies=tuple(bodies), joints=tuple(joints)), friction=fr2, name=model.name,
                      parameters=params, limits=model.limits())
