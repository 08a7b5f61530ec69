"""Why the distributed pipe takes ~10x the lumped string's steps: where DOP853's error
estimate comes from on the N-element chain.

Run::

    python benchmarks/chain_steps.py [--elements 40] [--t-end 100] [--w0 9]
                                     [--cases paper:rest,paper:steady,...]

For each case (bit law and start of ``bench_distributed.py``) it prints

* the kernel's accepted and rejected steps per ``--window`` seconds (one ``advance`` per
  window: in a chaotic case, e.g. the paper's law at N = 10, the run may differ from a
  single call's, whose last bits differ), the mean step h and
  h ω_max, ω_max the chain's highest mode, against DOP853's stability limit on the
  imaginary axis (|R(iy)| ≤ 1 for y ≤ 5.96, from the tableau): a run far below the limit
  is limited by accuracy, one that hovers at it (with many rejections) by stability;
* the oscillation energy of the chain's modes (top held, collars the bottom node: the
  modes of ``drillctl.linear.distributed.chain_matrices``, mass-normalised) around three
  times, the lowest modes and the top band;
* from the kernel's states at ``--probe`` seconds, one DOP853 step of scipy's own
  implementation (``scipy.integrate._ivp.rk.rk_step`` with scipy's ``DOP853`` tableau and
  error formula, the kernel's per-state atol and rtol, the compiled right-hand side
  ``dynamics.string_rhs_nb``) for several step sizes: the error norm of all states and of
  each group alone (the 8 lumped states, the pipe angles, the pipe speeds, each its own
  RMS) — what step the lumped states would allow if the chain's own errors were zero —
  and the shares of the chain's modes in the pipe speeds' 5th-order error estimate at
  the kernel's step.

Not a test and not a timing: the numbers are step counts and error norms.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as dop
from scipy.integrate._ivp.rk import rk_step
from scipy.linalg import eigh

from drillctl.dynamics import string_rhs_nb
from drillctl.linear.distributed import chain_matrices, torsional_chain_modes
from drillctl.parameters import DrillstringParameters
from drillctl.scenario import Scenario, SimulationOptions
from drillctl.simulate import SegmentSimulator


def imaginary_axis_limit() -> float:
    """Largest y with |R(i y')| ≤ 1 for all y' ≤ y, R DOP853's stability function."""
    a, b = dop.A[: dop.N_STAGES, : dop.N_STAGES], dop.B
    eye, ones = np.eye(dop.N_STAGES), np.ones(dop.N_STAGES)
    ys = np.linspace(1e-3, 10.0, 20_000)
    r = np.array([abs(1.0 + 1j * y * b @ np.linalg.solve(eye - 1j * y * a, ones)) for y in ys])
    return float(ys[np.argmax(r > 1.0 + 1e-12)])


def check_tools(params: DrillstringParameters) -> str:
    """Cross-checks of this script's pieces against independent ones (raises if off)."""
    # |R(iy)| from the tableau against one step of scipy's rk_step on y' = i w y
    w, h = 200.0, 0.02
    K = np.empty((dop.N_STAGES + 1, 1), dtype=complex)
    a, b, c = dop.A[: dop.N_STAGES, : dop.N_STAGES], dop.B, dop.C[: dop.N_STAGES]
    y0 = np.ones(1, complex)
    y1, _ = rk_step(lambda t, y: 1j * w * y, 0.0, y0, 1j * w * y0, h, a, b, c, K)
    r = 1.0 + 1j * w * h * b @ np.linalg.solve(np.eye(dop.N_STAGES) - 1j * w * h * a,
                                               np.ones(dop.N_STAGES))  # fmt: skip
    assert abs(y1[0] - r) < 1e-12, (y1[0], r)
    # the chain's modes against drillctl.linear.distributed.torsional_chain_modes
    model = SegmentSimulator(params, Scenario(t_end=1.0)).model
    w_here, vecs = chain_modes(model)
    w_lib = torsional_chain_modes(params).frequencies
    assert np.allclose(w_here, w_lib, rtol=1e-10), (w_here[:3], w_lib[:3])
    # a pure mode k in the node speeds has its oscillation energy in mode k only
    n, k = params.pipe_elements, params.pipe_elements // 2
    x = np.zeros(8 + 2 * (n - 1))
    x[8 + n - 1 :], x[5] = vecs[:-1, k], vecs[-1, k]
    e = oscillation_energy(x[:, None], n, vecs, model.string.chain.node_inertias())[:, 0]
    assert abs(e[k] - 1.0) < 1e-9 and np.sum(e) - e[k] < 1e-9, e
    return f"checks: |R(iy)| = one scipy step, {n} chain modes = torsional_chain_modes, modal split"


def chain_modes(model) -> tuple[np.ndarray, np.ndarray]:
    """(ω (N,), mass-normalised shapes (N, N)) of nodes 1..N, the top held."""
    inertia, _, stiffness = chain_matrices(model.string.chain)
    w2, vecs = eigh(stiffness, np.diag(inertia))
    return np.sqrt(w2), vecs


def node_coordinates(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Node angles and speeds (N, ...) relative to the top, nodes 1..N (collars last)."""
    m = n - 1
    angles = np.concatenate((x[8 : 8 + m], x[4:5])) - x[6]
    speeds = np.concatenate((x[8 + m : 8 + 2 * m], x[5:6])) - x[7]
    return angles, speeds


def oscillation_energy(x: np.ndarray, n: int, vecs: np.ndarray, inertia) -> np.ndarray:
    """q̇² of each mode (J, ×2 of its kinetic energy; x (nx, k) samples), q = Vᵀ M (ψ − φ_d).

    Averaged over samples that fall at random phases, it is the energy of the mode's
    oscillation about the static twist (which has q̇ = 0 and is left out)."""
    _, speeds = node_coordinates(x, n)
    dq = vecs.T @ (inertia[:, None] * speeds)
    return dq**2


def step_errors(fun, t, y, h, atol, rtol, n):
    """scipy's DOP853 error norm of one step of size h from (t, y), all states and by group,
    and the 5th-order error estimate (state units)."""
    f = fun(t, y)
    K = np.empty((dop.N_STAGES + 1, y.size))
    y_new, _ = rk_step(fun, t, y, f, h, dop.A[: dop.N_STAGES, : dop.N_STAGES], dop.B,
                       dop.C[: dop.N_STAGES], K)  # fmt: skip
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    err5, err3 = K.T @ dop.E5, K.T @ dop.E3
    m = n - 1
    groups = {
        "all": slice(0, y.size),
        "lumped 8": slice(0, 8),
        "pipe angles": slice(8, 8 + m),
        "pipe speeds": slice(8 + m, 8 + 2 * m),
    }
    out = {}
    for name, sl in groups.items():
        e5, e3 = np.sum((err5[sl] / scale[sl]) ** 2), np.sum((err3[sl] / scale[sl]) ** 2)
        out[name] = 0.0 if e5 == 0.0 else h * e5 / np.sqrt((e5 + 0.01 * e3) * err5[sl].size)
    return out, h * err5


def run_case(law: str, initial: str, args) -> None:
    n, options = args.elements, SimulationOptions()
    params = DrillstringParameters(pipe_elements=n, bit_law=law)
    scen = Scenario(table_speed=args.w0, t_end=args.t_end, initial=initial)
    sim = SegmentSimulator(params, scen, options)
    model = sim.model
    w, vecs = chain_modes(model)
    inertia = model.string.chain.node_inertias()
    atol, rtol = (np.asarray(a, dtype=float) for a in options.tolerances(model))
    chain = model.string.chain
    print(f"\n== {law}, from {initial}: N = {n}, w_max = {w[-1]:.1f} rad/s (2c/h = "
          f"{2 * chain.wave_speed / chain.element_length:.1f}); every mode decays at "
          f"c_e/(2 J_e) = {chain.node_damping / (2 * chain.node_inertia):.4f} 1/s")  # fmt: skip
    print(f"{'window (s)':>12} {'steps':>6} {'rejected':>8} {'mean h (ms)':>11} {'h w_max':>8}")
    prev = dict(sim.workspace.counters)
    t = 0.0
    while t < args.t_end - 1e-9:
        t_next = min(t + args.window, args.t_end)
        sim.advance(t_next)
        c = sim.workspace.counters
        steps, rej = c["steps"] - prev["steps"], c["rejected_steps"] - prev["rejected_steps"]
        h = (t_next - t) / max(steps, 1)
        print(f"{t:5.0f}-{t_next:<6.0f} {steps:6d} {rej:8d} {h * 1e3:11.3f} {h * w[-1]:8.2f}")
        prev, t = dict(c), t_next
    total = sim.workspace.counters
    print(f"total: {total['steps']} steps, {total['rejected_steps']} rejected, "
          f"{sim.workspace.n_events} events")  # fmt: skip
    samples = sim.workspace.samples()
    energy = oscillation_energy(samples.states, n, vecs, inertia)
    centres = (1.0, args.t_end / 2, args.t_end - 1.0)
    means = [energy[:, np.abs(samples.time - c) <= 0.5 + 1e-9].mean(axis=1) for c in centres]
    print("modal oscillation energy (J; mean of q-dot^2 over 1 s), mode: w (rad/s) -> "
          "around t = " + ", ".join(f"{c:g}" for c in centres) + " s")  # fmt: skip
    for k in (*range(4), *range(n - 10, n)):
        print(f"  {k + 1:3d}: {w[k]:7.2f} -> " + "  ".join(f"{e[k]:9.2e}" for e in means))

    # one scipy DOP853 step from the kernel's states at the probe time
    def rhs(bmode: int):
        def fun(tt, yy):
            dy = np.empty_like(yy)
            string_rhs_nb(tt, yy, model.packed, 0.0, 0, 1.0, model.pipe_values,
                          model.bit_values, bmode, dy)  # fmt: skip
            return dy

        return fun

    probe = np.where((samples.time >= args.probe) & (samples.time < args.probe + 2.0))[0][::10]
    probe = [k for k in probe if samples.contact_state[k] == 0]
    h_kernel = args.t_end / total["steps"]
    print(f"one DOP853 step (scipy) from {len(probe)} states at t in [{args.probe:g}, "
          f"{args.probe + 2:g}) s, median error norm (< 1 accepts); the kernel's mean h "
          f"{h_kernel * 1e3:.2f} ms")  # fmt: skip
    print(f"{'h (ms)':>8} {'h w_max':>8} " + " ".join(f"{g:>12}" for g in
          ("all", "lumped 8", "pipe angles", "pipe speeds")))  # fmt: skip
    shares = np.zeros(n)
    norms2 = np.sum(vecs**2, axis=0)  # |V_k|², so that q_k² |V_k|² is mode k's part of |de|²
    for factor in (0.5, 1.0, 2.0, 4.0, 8.0):
        h = h_kernel * factor
        rows = []
        for kk in probe:
            bmode = 0 if samples.bit_state is None else int(samples.bit_state[kk])
            x = samples.states[:, kk].copy()
            res, e5 = step_errors(rhs(bmode), samples.time[kk], x, h, atol, rtol, n)
            rows.append(res)
            if factor == 1.0:
                _, de = node_coordinates(e5 / (atol + rtol * np.abs(samples.states[:, kk])), n)
                shares += (vecs.T @ (inertia * de)) ** 2 * norms2
        med = {g: float(np.median([r[g] for r in rows])) for g in rows[0]}
        print(f"{h * 1e3:8.2f} {h * w[-1]:8.2f} " + " ".join(f"{med[g]:12.3e}" for g in
              ("all", "lumped 8", "pipe angles", "pipe speeds")))  # fmt: skip
    shares /= shares.sum()
    bands = [(0, n // 4), (n // 4, n // 2), (n // 2, 3 * n // 4), (3 * n // 4, n)]
    print("share of the scaled node-speed error estimate at the kernel's h, by mode band: "
          + ", ".join(f"modes {a + 1}-{b} ({w[a]:.0f}-{w[b - 1]:.0f} rad/s) {shares[a:b].sum():.2f}"
                      for a, b in bands))  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=40)
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--w0", type=float, default=9.0)
    ap.add_argument("--window", type=float, default=10.0, help="step-count window (s)")
    ap.add_argument("--probe", type=float, default=50.0, help="time of the probed states (s)")
    ap.add_argument(
        "--cases",
        default="paper:rest,paper:steady,friction:rest,friction:steady",
        help="comma-separated law:start pairs",
    )
    args = ap.parse_args()
    print(check_tools(DrillstringParameters(pipe_elements=args.elements)))
    print(f"DOP853 on the imaginary axis: |R(iy)| <= 1 up to y = {imaginary_axis_limit():.2f}")
    for case in args.cases.split(","):
        law, initial = case.split(":")
        run_case(law, initial, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
