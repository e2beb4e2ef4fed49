#!/usr/bin/env python3
"""Why the Exudyn engine drives its bodies along a curved route by the large-mass method
(mbsrail/engines/_exudyn_route.py), measured on a small model with a closed-form check.

    python tools/dev.py exec python tools/exudyn_drive_check.py

A point mass m on a radial spring (k, c, rest length r0) hangs from a revolute joint whose angle
is prescribed, psi(t) = w t + 0.3 sin 2t (an ObjectKinematicTree: RevoluteZ, then PrismaticX).
The radius obeys m (r'' - r psi'^2) = -k (r - r0) - c r', integrated by scipy to 1e-12 as the
reference. Two ways to prescribe psi under Exudyn's explicit RK44:
- a CoordinateConstraint with an offset user function: does the joint follow psi at all?
- the large-mass method: the joint's link carries an inertia M, driven by M (psi'' + w_d^2 e +
  2 w_d e') (the drive of _exudyn_route.py and its w_d): the error of r at t = 2 s for
  three steps (the convergence order) and for M = 1e10 and 1e14 (no loss to rounding).
Prints the machine and the date.
"""
from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

with contextlib.redirect_stdout(io.StringIO()):
    import exudyn as exu
import numpy as np
from exudyn import itemInterface as ei
from exudyn.solver import SolveDynamic
from scipy.integrate import solve_ivp

from mbsrail.engines._exudyn_route import DRIVE

W_DRIVE = float(DRIVE[1])

m, k, c, r0, w, T = 2.0, 800.0, 5.0, 1.0, 3.0, 2.0


def psi(t):
    return w * t + 0.3 * np.sin(2 * t), w + 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t)


def reference_radius() -> float:
    sol = solve_ivp(lambda t, x: [x[1], (-k * (x[0] - r0) - c * x[1]) / m + x[0] * psi(t)[1] ** 2], [0, T],
                    [r0, 0.0], rtol=1e-12, atol=1e-14)
    return float(sol.y[0, -1])


def exudyn_run(h: float, big: float | None) -> tuple[float, float]:
    """(r, psi) at T: the large-mass drive with inertia ``big``, or (None) a constraint with an offset function."""
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    J = exu.JointType
    node = mbs.AddNode(ei.NodeGenericODE2(referenceCoordinates=[0, 0], initialCoordinates=[0, r0],
                                          initialCoordinates_t=[psi(0)[1], 0], numberOfODE2Coordinates=2))

    def force(mbs, t, itemNumber, q, qt):
        p, dp, ddp = psi(t)
        f = np.zeros(2)
        if big is not None:
            f[0] = big * (ddp + W_DRIVE ** 2 * (p - q[0]) + 2 * W_DRIVE * (dp - qt[0]))
        f[1] = -k * (q[1] - r0) - c * qt[1]
        return f

    inertia = big if big is not None else 1e-3
    mbs.AddObject(ei.ObjectKinematicTree(
        nodeNumber=node, jointTypes=[J.RevoluteZ, J.PrismaticX], linkParents=[-1, 0],
        jointTransformations=exu.Matrix3DList([np.eye(3)] * 2),  # type: ignore[call-arg]
        jointOffsets=exu.Vector3DList([[0, 0, 0]] * 2),  # type: ignore[call-arg]
        linkInertiasCOM=exu.Matrix3DList([np.eye(3) * inertia, np.zeros((3, 3))]),  # type: ignore[call-arg]
        linkCOMs=exu.Vector3DList([[0, 0, 0]] * 2),  # type: ignore[call-arg]
        linkMasses=[0.0, m], forceUserFunction=force))
    if big is None:
        ground = mbs.AddNode(ei.NodePointGround())
        mg = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        m0 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
        mbs.AddObject(ei.ObjectConnectorCoordinate(markerNumbers=[mg, m0],
                                                   offsetUserFunction=lambda mbs, t, i, off: psi(t)[0]))
    sensor = mbs.AddSensor(ei.SensorNode(nodeNumber=node, storeInternal=True,
                                         outputVariableType=exu.OutputVariableType.Coordinates))
    mbs.Assemble()
    s = exu.SimulationSettings()
    s.timeIntegration.endTime = T
    s.timeIntegration.numberOfSteps = int(round(T / h))
    s.timeIntegration.verboseMode = 0
    s.solution.sensors.writePeriod = T / 4
    s.solution.file.write = False  # no solution/ folder in the working directory
    SolveDynamic(mbs, s, solverType=exu.DynamicSolverType.RK44)
    last = mbs.GetSensorStoredData(sensor)[-1]
    return float(last[2]), float(last[1])


def main() -> int:
    print(f"# {platform.node()} ({os.cpu_count()} cores), {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"Exudyn {exu.GetVersionString()}")
    r_ref = reference_radius()
    r, p = exudyn_run(2.5e-3, None)
    print(f"CoordinateConstraint with an offset function: psi(T) = {p:.6g} rad, prescribed {psi(T)[0]:.6g} rad "
          f"({'ignored' if abs(p - psi(T)[0]) > 1e-3 else 'followed'})")
    errors = []
    for h in (1e-2, 5e-3, 2.5e-3):
        r, p = exudyn_run(h, 1e10)
        errors.append(abs(r - r_ref))
        print(f"large mass 1e10, drive {W_DRIVE:g} rad/s, h = {h * 1e3:4.1f} ms: |r - r_ref| = {errors[-1]:.2e} m, "
              f"|psi - psi_ref| = {abs(p - psi(T)[0]):.1e} rad")
    print(f"  convergence order: {np.log2(errors[0] / errors[1]):.2f}, {np.log2(errors[1] / errors[2]):.2f} (RK44: 4)")
    r, _ = exudyn_run(2.5e-3, 1e14)
    print(f"large mass 1e14, h =  2.5 ms: |r - r_ref| = {abs(r - r_ref):.2e} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
