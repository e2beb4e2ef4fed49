#!/usr/bin/env python3
"""Where the reference engine's time goes: each part of the right-hand side timed by a compiled
micro-benchmark over the states of a real run (scenes/ref.yaml at its 5 ms step).

Parts, per RHS call (one RK4 step = 4 calls): the suspension forces -K q - C q' (17 x 17),
the alignment lookups (4 wheelsets), and per wheelset the creepages and flange force (eqs 3.7-3.13,
2.5), the normal-force iteration (eqs 3.18-3.21, which calls the Polach creep law twice per
iteration plus once per wheel at the end), the contact forces (3.4-3.6); then the whole
``rhs``, the whole RK4 step (``rk4_chunk``: 4 RHS + the state updates, the output rows and the
derailment check), and the Python side that turns the output arrays into channels.

Each benchmark loops over the run's output samples inside numba (no Python in the loop), the
median of ``--repeat`` repetitions (the machine is shared); parts are compiled separately, so
the sum differs a little from the whole.

With ``--profiles`` the same for runs on the contact-geometry table (issue 13; default
scenes/ref_profiles.yaml and ref_profiles_1in20.yaml at 120 km/h, as tools/bench_profiles.py):
per RHS the table stage (one index search per wheelset, the lookups and interpolation of each
contact point's geometry, Hertz and Kalker constants, its creepages), the balance without creep
that starts the iteration, the iteration itself (creep law, Newton balances, second points), one
creep-law evaluation, the whole kernel and the whole RHS, against the same scene on circular
geometry; with the counts that set the cost: outer iterations, loaded first and second points
and creep-law evaluations per wheelset.

    python tools/profile_rhs.py [--repeat 5] [--json]
    python tools/profile_rhs.py --profiles [SCENE ...] [--speed 120] [--duration 10] [--repeat 5]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mbsrail.core.coordinates import N_STATE  # noqa: E402
from mbsrail.engines import reference as R  # noqa: E402
from mbsrail.model import build_model  # noqa: E402
from mbsrail.model.rhs import system, work  # noqa: E402
from mbsrail.physics import profile_contact as PC  # noqa: E402
from mbsrail.physics.track import alignment_at  # noqa: E402
from mbsrail.physics.wheelrail import (  # noqa: E402
    _cbrt,
    contact_forces,
    creepages,
    flange_force,
    normal_forces,
    wheel_creep,
    wheelset_loads,
)
from mbsrail.scene.schema import load_scene  # noqa: E402

NQ = 17
jit = numba.njit(cache=False, error_model="numpy")


@jit
def suspension_forces(K, C, q, qd):
    """-K q - C q' (dense), the primary lateral force the wheelset kernel takes."""
    return -(K @ q) - (C @ qd)


def _args(model):
    g = model.track
    return (model.V, model.minv, model.K, model.C, model.contact, g.z0, g.z1, g.z2, g.dx, model.offsets)


@jit
def wheelset_inputs(ts, xs, V, K, C, z0, z1, z2, dx, offsets, out):
    """The 12 arguments of wheelset_loads (before c) for every sample and wheelset: out (n, 4, 12)."""
    for r in range(ts.size):
        x = xs[r]
        F = suspension_forces(K, C, x[:NQ], x[NQ:2 * NQ])
        for j in range(4):
            iy = 9 + 2 * j
            ia = iy + 1
            ipb = 4 + 3 * (j // 2)
            z, dz, ddz = alignment_at(V * ts[r] - offsets[j], z0, z1, z2, dx)
            o = out[r, j]
            o[0], o[1], o[2], o[3] = x[iy], x[NQ + iy], x[ia], x[NQ + ia]
            o[4], o[5], o[6], o[7] = x[2 * NQ + j], z, V * dz, V * V * ddz
            o[8], o[9], o[10], o[11] = x[ipb], x[NQ + ipb], F[iy], V


@jit
def b_suspension(xs, K, C, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(xs.shape[0]):
            F = suspension_forces(K, C, xs[r, :NQ], xs[r, NQ:2 * NQ])
            acc += F[0]
    return acc


@jit
def b_alignment(ts, V, z0, z1, z2, dx, offsets, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(ts.size):
            for j in range(4):
                z, dz, ddz = alignment_at(V * ts[r] - offsets[j], z0, z1, z2, dx)
                acc += z + dz + ddz
    return acc


@jit
def b_creepages(inp, cc, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                a = inp[r, j]
                u = a[0] - a[5]
                res = creepages(u, a[1], a[6], a[2], a[3], a[4], a[11], cc)
                acc += res[0] + res[2] + flange_force(u, cc.k_yr, cc.half_sigma)
    return acc


@jit
def nf_args(inp, cc, out):
    """The arguments of normal_forces (12 before c) per sample and wheelset."""
    for r in range(inp.shape[0]):
        for j in range(4):
            a = inp[r, j]
            u = a[0] - a[5]
            nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2 = creepages(u, a[1], a[6], a[2], a[3], a[4], a[11], cc)
            d_static = -(cc.J_yw * a[11] / cc.r0) * a[3] - cc.cz_roll * a[9] - cc.kz_roll * a[8]
            o = out[r, j]
            o[0], o[1], o[2], o[3], o[4], o[5], o[6] = nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2
            o[7], o[8], o[9], o[10] = flange_force(u, cc.k_yr, cc.half_sigma), a[10], a[7], d_static


@jit
def b_normal_forces(nfa, cc, reps):
    acc = 0.0
    its = 0.0
    for _ in range(reps):
        for r in range(nfa.shape[0]):
            for j in range(4):
                a = nfa[r, j]
                res = normal_forces(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], cc)
                acc += res[0]
                its += res[6]
    return acc, its


@jit
def b_wheel_creep(nfa, cc, reps):
    """One Polach evaluation per wheel at N = Q0 (the iteration calls it 2 (it + 1) times)."""
    acc = 0.0
    for _ in range(reps):
        for r in range(nfa.shape[0]):
            for j in range(4):
                a = nfa[r, j]
                t1 = wheel_creep(a[0], a[2], a[3], cc.Q0, cc)
                t2 = wheel_creep(a[1], a[2], a[4], cc.Q0, cc)
                acc += t1[1] + t2[1]
    return acc


@jit
def b_contact_forces(nfa, cc, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(nfa.shape[0]):
            for j in range(4):
                a = nfa[r, j]
                res = contact_forces(1e3 * a[0], 1e3 * a[2], 1e3 * a[1], 1e3 * a[2], cc.Q0, cc.Q0, a[5], a[6],
                                     a[7], a[2], 50.0, cc)
                acc += res[0]
    return acc


@jit
def b_wheelset_loads(inp, cc, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                a = inp[r, j]
                res = wheelset_loads(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], cc)
                acc += res[0]
    return acc


@jit
def b_rhs(ts, xs, sy, w, reps):
    xdot = np.empty(xs.shape[1])
    loads = np.empty((4, R.N_LOAD))
    zeta = np.empty(4)
    acc = 0.0
    for _ in range(reps):
        for r in range(ts.size):
            R.rhs(ts[r], xs[r], sy, xdot, loads, zeta, w)
            acc += xdot[20]
    return acc


def timed(fn, *args, repeat: int) -> float:
    fn(*args)  # compile
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def profile(repeat: int = 5, reps: int = 4) -> dict:
    scene = load_scene(ROOT / "scenes" / "ref.yaml", ["simulation.engine=reference"])
    model = build_model(scene)
    sim = scene.simulation
    h = sim.step
    n_steps = int(round(sim.duration / h))
    every = max(1, int(round(1.0 / (sim.output_rate * h))))
    n_out = n_steps // every + 1
    V, minv, K, C, cc, z0, z1, z2, dx, offsets = _args(model)
    bound = R.derail_bound(model)

    def run_rk4():
        out = (np.zeros((n_out, N_STATE)), np.zeros((n_out, N_STATE)), np.zeros((n_out, 4, R.N_LOAD)),
               np.zeros((n_out, 4)))
        x = model.x0.copy()
        R.rk4_chunk(x, 0.0, h, n_steps, every, system(model), bound, *out, 0)
        return out

    out_x, out_xd, out_loads, out_zeta = run_rk4()
    ts = np.arange(n_out) * every * h
    xs = np.ascontiguousarray(out_x)
    n = ts.size
    inp = np.empty((n, 4, 12))
    wheelset_inputs(ts, xs, V, K, C, z0, z1, z2, dx, offsets, inp)
    nfa = np.empty((n, 4, 11))
    nf_args(inp, cc, nfa)
    calls = n * reps  # RHS calls each benchmark stands for
    per = {}
    per["suspension_forces"] = timed(b_suspension, xs, K, C, reps, repeat=repeat) / calls
    per["alignment_lookup_x4"] = timed(b_alignment, ts, V, z0, z1, z2, dx, offsets, reps, repeat=repeat) / calls
    per["creepages_flange_x4"] = timed(b_creepages, inp, cc, reps, repeat=repeat) / calls
    per["normal_force_iteration_x4"] = timed(b_normal_forces, nfa, cc, reps, repeat=repeat) / calls
    per["polach_creep_per_wheel"] = timed(b_wheel_creep, nfa, cc, reps, repeat=repeat) / (calls * 8)
    per["contact_forces_x4"] = timed(b_contact_forces, nfa, cc, reps, repeat=repeat) / calls
    per["wheelset_loads_x4"] = timed(b_wheelset_loads, inp, cc, reps, repeat=repeat) / calls
    per["rhs"] = timed(b_rhs, ts, xs, system(model), work(system(model)), reps, repeat=repeat) / calls
    _, its = b_normal_forces(nfa, cc, 1)
    mean_it = float(its) / (n * 4)
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_rk4()
        walls.append(time.perf_counter() - t0)
    step = statistics.median(walls) / n_steps
    t0 = time.perf_counter()
    for _ in range(repeat):
        R._samples(model, ts, out_x, out_xd, out_loads, out_zeta)
    assembly = (time.perf_counter() - t0) / repeat
    return {"per_call_s": per, "mean_iterations": mean_it, "rk4_step_s": step, "n_steps": n_steps,
            "rtf_rk4_chunk": sim.duration / (step * n_steps), "channels_assembly_s": assembly,
            "floor_rtf_at_4_rhs_per_step": h / (4 * per["rhs"])}


def report(p: dict) -> str:
    per = p["per_call_s"]
    rhs = per["rhs"]
    lines = [f"RHS parts per call (median, ns; % of one rhs = {rhs * 1e9:.0f} ns):"]
    for k, v in per.items():
        lines.append(f"  {k:<28} {v * 1e9:8.0f} ns  {100 * v / rhs:5.1f} %")
    lines.append(f"  normal-force iterations per wheelset and call: {p['mean_iterations']:.2f}, i.e. "
                 f"{8 * (p['mean_iterations'] + 1):.1f} Polach evaluations per RHS (8 wheels, one per iteration "
                 f"and one at the converged N)")
    lines.append(f"RK4 step {p['rk4_step_s'] * 1e9:.0f} ns = {p['rk4_step_s'] / rhs:.2f} rhs; "
                 f"rk4_chunk alone: {p['rtf_rk4_chunk']:.0f}x real time; 4 rhs per step at 5 ms bound it to "
                 f"{p['floor_rtf_at_4_rhs_per_step']:.0f}x")
    lines.append(f"channels and floor accelerations from the output arrays (Python): "
                 f"{p['channels_assembly_s'] * 1e3:.1f} ms per run")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# the contact-geometry table (--profiles)

NG = 4 + 4 * 9 + 4 * 6 + 2 * 3  # _geometry's outputs flattened: dphi, phid, gapL, gapR, 4 x point, 4 x consts, 2 x approach


@jit
def _put(o, b, t):
    for k in range(len(t)):
        o[b + k] = t[k]


@jit
def _put_geometry(G, r, j, g):
    o = G[r, j]
    o[0], o[1], o[2], o[3] = g[0], g[1], g[2], g[3]
    _put(o, 4, g[4])
    _put(o, 13, g[5])
    _put(o, 22, g[6])
    _put(o, 31, g[7])
    _put(o, 40, g[8])
    _put(o, 46, g[9])
    _put(o, 52, g[10])
    _put(o, 58, g[11])
    _put(o, 64, g[12])
    _put(o, 67, g[13])


@jit
def _point_of(o, m):
    b = 4 + 9 * m
    return (o[b], o[b + 1], o[b + 2], o[b + 3], o[b + 4], o[b + 5], o[b + 6], o[b + 7], o[b + 8])


@jit
def _consts_of(o, m):
    b = 40 + 6 * m
    return (o[b], o[b + 1], o[b + 2], o[b + 3], o[b + 4], o[b + 5])


@jit
def _approach_of(o, m):
    b = 64 + 3 * m
    return (o[b], o[b + 1], o[b + 2])


@jit
def b_geometry(inp, cc, reps, G):
    """The table stage of every wheelset (stored to G: the stores keep every lookup alive)."""
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                a = inp[r, j]
                g = PC._geometry(cc, a[0] - a[5], a[1] - a[6], a[1], a[2], a[3], a[4], a[11])
                _put_geometry(G, r, j, g)
    return G[0, 0, 0]


@jit
def _kap_cj0(o, a, cc):
    dphi = o[0]
    V = a[11]
    kap = cc.J_xw * dphi / cc.m_w
    cj0 = (cc.J_xw * dphi * (a[10] / cc.m_w - a[7]) - cc.J_yw * V / cc.r0 * a[3] - cc.cz_roll * a[9]
           - cc.kz_roll * a[8])
    return kap, cj0


@jit
def b_start(G, inp, cc, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                o = G[r, j]
                kap, cj0 = _kap_cj0(o, inp[r, j], cc)
                nl, nr = PC._start(_point_of(o, 0), _point_of(o, 1), _point_of(o, 2), _point_of(o, 3), o[2], o[3],
                                   _approach_of(o, 0), _approach_of(o, 1), kap, cj0, cc)
                acc += nl + nr
    return acc


@jit
def b_iteration(G, inp, cc, reps, S):
    """Start balance and iteration from the stored table stage; S[r, j] = (N0..N3, iterations)."""
    acc = 0.0
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                o = G[r, j]
                kap, cj0 = _kap_cj0(o, inp[r, j], cc)
                p0, p1, p2, p3 = _point_of(o, 0), _point_of(o, 1), _point_of(o, 2), _point_of(o, 3)
                abL, abR = _approach_of(o, 0), _approach_of(o, 1)
                nl, nr = PC._start(p0, p1, p2, p3, o[2], o[3], abL, abR, kap, cj0, cc)
                res = PC._normal_forces(p0, p1, p2, p3, _consts_of(o, 0), _consts_of(o, 1), _consts_of(o, 2),
                                        _consts_of(o, 3), o[2], o[3], abL, abR, kap, cj0, nl, nr, cc)
                acc += res[4] + res[8]
                s = S[r, j]
                s[0], s[1], s[2], s[3], s[4] = res[0], res[1], res[2], res[3], res[12]
    return acc


@jit
def creep_law_args(G, S, cc, F, R3):
    """Each loaded point's N-independent creep-law factors F and cube root R3 at its final N."""
    for r in range(G.shape[0]):
        for j in range(4):
            o = G[r, j]
            for m in range(4):
                N = S[r, j, m]
                if N > 0.0:
                    p = _point_of(o, m)
                    f = PC._law_factors(p, _consts_of(o, m), cc)
                    for k in range(11):
                        F[r, j, m, k] = f[k]
                    R3[r, j, m] = _cbrt(N, cc.cbrt_Q0, cc.Q0)


@jit
def b_creep_law(G, S, F, R3, cc, reps):
    """One creep-law evaluation per loaded point at its final N, its factors and cube root
    given (as in the iteration): (sum, count); the time is per evaluation."""
    acc = 0.0
    count = 0
    for _ in range(reps):
        for r in range(G.shape[0]):
            for j in range(4):
                o = G[r, j]
                for m in range(4):
                    N = S[r, j, m]
                    if N > 0.0:
                        p = _point_of(o, m)
                        fr = F[r, j, m]
                        f = (fr[0], fr[1], fr[2], fr[3], fr[4], fr[5], fr[6], fr[7], fr[8], fr[9], fr[10])
                        n3 = R3[r, j, m]
                        t = PC._creep(p[6], p[7], p[8], N, n3, 1.0 / n3, _consts_of(o, m), f, cc)
                        acc += t[1]
                        count += 1
    return acc, count


@jit
def b_cbrt(S, cc, reps):
    """The cube root of every loaded point's final N (time is per call, count)."""
    acc = 0.0
    count = 0
    for _ in range(reps):
        for r in range(S.shape[0]):
            for j in range(4):
                for m in range(4):
                    N = S[r, j, m]
                    if N > 0.0:
                        acc += _cbrt(N, cc.cbrt_Q0, cc.Q0)
                        count += 1
    return acc, count


@jit
def b_contact_loads(inp, cc, reps):
    acc = 0.0
    for _ in range(reps):
        for r in range(inp.shape[0]):
            for j in range(4):
                a = inp[r, j]
                res = PC.contact_loads(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], cc)
                acc += res[0]
    return acc


def _states(model):
    """The run's states at its output samples (RK4 in the kernel) and the wheelsets' inputs."""
    sim = model.run
    h = sim.step
    n_steps = int(round(sim.duration / h))
    every = max(1, int(round(1.0 / (sim.output_rate * h))))
    n_out = n_steps // every + 1
    V, minv, K, C, cc, z0, z1, z2, dx, offsets = _args(model)
    out = (np.zeros((n_out, N_STATE)), np.zeros((n_out, N_STATE)), np.zeros((n_out, 4, R.N_LOAD)),
           np.zeros((n_out, 4)))
    x = model.x0.copy()
    st, _, rows = R.rk4_chunk(x, 0.0, h, n_steps, every, system(model), R.derail_bound(model), *out, 0)
    assert st == R.STATUS_OK, st
    ts = np.arange(rows) * every * h
    xs = np.ascontiguousarray(out[0][:rows])
    inp = np.empty((rows, 4, 12))
    wheelset_inputs(ts, xs, V, K, C, z0, z1, z2, dx, offsets, inp)
    return ts, xs, inp


def profile_contact(path: str, speed_kmh: float = 120.0, duration: float = 10.0, repeat: int = 5,
                    reps: int = 4) -> dict:
    """The breakdown of one scene on profiles, and the same scene on circular geometry."""
    over = {"simulation.engine": "reference", "simulation.duration": duration,
            "simulation.transient": min(2.0, duration / 2), "track.speed_kmh": speed_kmh}
    prof = build_model(load_scene(ROOT / path, over | {"contact.geometry": "profiles"}))
    circ = build_model(load_scene(ROOT / path, over | {"contact.geometry": "circular"}))
    ts, xs, inp = _states(prof)
    cts, cxs, cinp = _states(circ)
    n = ts.size
    calls = n * reps
    V, minv, K, C, cc, z0, z1, z2, dx, offsets = _args(prof)
    cV, cminv, cK, cC, ccc, cz0, cz1, cz2, cdx, coffsets = _args(circ)
    G = np.zeros((n, 4, NG))
    S = np.zeros((n, 4, 5))
    nfa = np.empty((cts.size, 4, 11))
    nf_args(cinp, ccc, nfa)
    per: dict = {}
    circ_per: dict = {}
    b_geometry(inp, cc, 1, G)  # compile, and fill G and S; then interleave the measurements
    b_iteration(G, inp, cc, 1, S)
    F = np.zeros((n, 4, 4, 11))
    R3 = np.zeros((n, 4, 4))
    creep_law_args(G, S, cc, F, R3)
    b_creep_law(G, S, F, R3, cc, 1)
    b_cbrt(S, cc, 1)
    rounds: dict = {}

    def add(key, value):
        rounds.setdefault(key, []).append(value)

    for _ in range(repeat):
        add("rhs", timed(b_rhs, ts, xs, system(prof), work(system(prof)), reps, repeat=1) / calls)
        add("circ_rhs", timed(b_rhs, cts, cxs, system(circ), work(system(circ)), reps, repeat=1) / (cts.size * reps))
        add("contact_loads_x4", timed(b_contact_loads, inp, cc, reps, repeat=1) / calls)
        add("circ_wheelset_loads_x4", timed(b_wheelset_loads, cinp, ccc, reps, repeat=1) / (cts.size * reps))
        add("table_stage_x4", timed(b_geometry, inp, cc, reps, G, repeat=1) / calls)
        add("start_balance_x4", timed(b_start, G, inp, cc, reps, repeat=1) / calls)
        add("start_and_iteration_x4", timed(b_iteration, G, inp, cc, reps, S, repeat=1) / calls)
        t0 = time.perf_counter()
        _, count = b_creep_law(G, S, F, R3, cc, reps)
        add("creep_law_per_evaluation", (time.perf_counter() - t0) / max(count, 1))
        add("circ_polach_per_wheel", timed(b_wheel_creep, nfa, ccc, reps, repeat=1) / (cts.size * reps * 8))
        t0 = time.perf_counter()
        _, count = b_cbrt(S, cc, reps)
        add("cube_root_per_call", (time.perf_counter() - t0) / max(count, 1))
    for k, v in rounds.items():
        (circ_per if k.startswith("circ_") else per)[k.removeprefix("circ_")] = statistics.median(v)
    per["iteration_x4"] = per["start_and_iteration_x4"] - per["start_balance_x4"]
    Nf = S[:, :, :4]
    it = S[:, :, 4]
    loaded = Nf > 0.0
    evals = float(np.sum(loaded * (it[:, :, None] + 1.0))) / (n * 4)
    present = float(np.mean((G[:, :, 2] < PC.NO_GAP).astype(float) + (G[:, :, 3] < PC.NO_GAP))) / 2
    second = float(np.mean(loaded[:, :, 1].astype(float) + loaded[:, :, 3])) / 2
    first = float(np.mean(loaded[:, :, 0].astype(float) + loaded[:, :, 2])) / 2
    _, cits = b_normal_forces(nfa, ccc, 1)
    return {"scene": path, "speed_kmh": speed_kmh, "per_call_s": per, "circular_per_call_s": circ_per,
            "mean_iterations": float(np.mean(it)), "circular_mean_iterations": float(cits) / (cts.size * 4),
            "first_points_loaded": first, "second_candidates_present": present, "second_points_loaded": second,
            "creep_evaluations_per_wheelset": evals, "rhs_ratio": per["rhs"] / circ_per["rhs"]}


def report_contact(p: dict) -> str:
    per, cper = p["per_call_s"], p["circular_per_call_s"]
    rhs = per["rhs"]
    ns = 1e9
    ev = p["creep_evaluations_per_wheelset"]
    cev = 2 * (p["circular_mean_iterations"] + 1)
    lines = [f"{p['scene']} at {p['speed_kmh']:g} km/h, per RHS call (4 wheelsets; medians, ns; "
             f"% of one rhs = {rhs * ns:.0f} ns, circular {cper['rhs'] * ns:.0f} ns, ratio {p['rhs_ratio']:.2f}):"]
    rows = [("table stage (lookups, Hertz/Kalker constants, creepages)", per["table_stage_x4"]),
            ("start balance (P = 0)", per["start_balance_x4"]),
            ("iteration (creep law, balances, second points)", per["iteration_x4"]),
            (f"  creep law alone ({ev:.2f} evaluations/wheelset x {per['creep_law_per_evaluation'] * ns:.0f} ns)",
             4 * ev * per["creep_law_per_evaluation"]),
            ("whole contact kernel x4", per["contact_loads_x4"]),
            ("circular: wheelset_loads x4", cper["wheelset_loads_x4"]),
            (f"  Polach alone, with its cube root ({cev:.2f} evaluations/wheelset x "
             f"{cper['polach_per_wheel'] * ns:.0f} ns)",
             4 * cev * cper["polach_per_wheel"])]
    for name, v in rows:
        lines.append(f"  {name:<74} {v * ns:7.0f} ns  {100 * v / rhs:5.1f} %")
    lines.append(f"  outer iterations per wheelset {p['mean_iterations']:.2f} (circular "
                 f"{p['circular_mean_iterations']:.2f}); per wheel: first point loaded {p['first_points_loaded']:.2f}, "
                 f"second candidate present {p['second_candidates_present']:.2f}, second point loaded "
                 f"{p['second_points_loaded']:.2f}; cube root {per['cube_root_per_call'] * ns:.1f} ns per call")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--profiles", nargs="*", metavar="SCENE", default=None,
                    help="break down runs on the contact-geometry table (default: scenes/ref_profiles.yaml, "
                         "scenes/ref_profiles_1in20.yaml)")
    ap.add_argument("--speed", type=float, default=120.0, help="--profiles: km/h")
    ap.add_argument("--duration", type=float, default=10.0, help="--profiles: s")
    a = ap.parse_args()
    if a.profiles is not None:
        paths = a.profiles or ["scenes/ref_profiles.yaml", "scenes/ref_profiles_1in20.yaml"]
        ps = [profile_contact(path, a.speed, a.duration, a.repeat) for path in paths]
        print(json.dumps(ps, indent=2) if a.json else "\n".join(report_contact(p) for p in ps))
        return
    p = profile(a.repeat)
    print(json.dumps(p, indent=2) if a.json else report(p))


if __name__ == "__main__":
    main()
