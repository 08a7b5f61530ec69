"""Would an integrator exact for the linear pipe chain take fewer steps?  A NumPy
prototype, counted against the kernel from the same state.

Run::

    python benchmarks/chain_lawson.py [--law paper] [--initial rest] [--elements 40]
                                      [--start 50] [--span 2] [--rtol 1e-8]

The kernel runs the case to ``--start``; from its state both integrate ``--span``
seconds more (the table speed is constant, so the plant does not depend on t and both
restart at t = 0):

* the kernel (DOP853, the default tolerances at ``--rtol``);
* DOP853 in Lawson (integrating-factor) form for the chain: the lumped eight states as
  they are, the pipe nodes as their deviation c̃ from the straight twist between the top
  and the collars (ψ_i − φ_d − (i/N)(φ − φ_d) and its rate), whose linear part L
  (element springs, node damping; ends held) is carried exactly by v = e^{−τL} c̃ — the
  chain's own oscillation costs the steps nothing, what is left is the forcing of the
  chain by the ends, e^{−τL}(f_c − q̇s − L c̃), and the lumped states.  Same tableau,
  error formula and step control as scipy's ``DOP853`` (safety 0.9, factor in [0.2, 10],
  no growth after a rejection), the kernel's per-state atol/rtol on (z, v);
  e^{τL} = V e^{τΛ} V⁻¹ from one eigendecomposition.  No events: choose a window in
  which the kernel logs none (the script says if it did);

and both end states are compared with the kernel at rtol 1e-11 from the same state.
Prints the step counts, the share of the lumped states and of the chain in the
prototype's error estimate, and the end-state errors.  A prototype, not a second
integrator: it shows the step count such a method could reach, not its cost.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as dop

from drillctl.dynamics import string_rhs_nb
from drillctl.parameters import DrillstringParameters
from drillctl.scenario import Scenario, SimulationOptions
from drillctl.simulate import SegmentSimulator


def kernel_run(params, w0, x0, span, rtol):
    """(end state, counters, events) of the kernel from x0 over span seconds."""
    scen = Scenario(table_speed=w0, t_end=span, initial=x0)
    sim = SegmentSimulator(params, scen, SimulationOptions(rtol=rtol))
    sim.advance(span)
    return sim.workspace.state.copy(), sim.workspace.counters, sim.workspace.n_events


class LawsonChain:
    """DOP853 with the pipe chain's linear part exact (see the module docstring)."""

    def __init__(self, model, atol, rtol, bit_mode):
        n = model.n_elements
        self.m = m = n - 1
        chain = model.string.chain
        ke, je, ce = chain.element_stiffness, chain.node_inertia, chain.node_damping
        second = 2.0 * np.eye(m) - np.eye(m, k=1) - np.eye(m, k=-1)
        L = np.zeros((2 * m, 2 * m))
        L[:m, m:] = np.eye(m)
        L[m:, :m] = -(ke / je) * second
        L[m:, m:] = -(ce / je) * np.eye(m)
        self.L = L
        self.lam, self.V = np.linalg.eig(L)
        self.Vi = np.linalg.inv(self.V)
        self.frac = np.arange(1, n) / n
        self.model, self.atol, self.rtol, self.bit_mode = model, atol, rtol, bit_mode

    def f(self, y):
        dy = np.empty_like(y)
        md = self.model
        string_rhs_nb(0.0, y, md.packed, 0.0, 0, 1.0, md.pipe_values, md.bit_values,
                      self.bit_mode, dy)  # fmt: skip
        return dy

    def expm(self, tau, c):
        """e^{τL} c."""
        return (self.V @ (np.exp(tau * self.lam) * (self.Vi @ c))).real

    def straight(self, z):
        """The straight twist between the top (φ_d, ω_d) and the collars (φ, φ̇)."""
        fr = self.frac
        return np.concatenate((z[6] + fr * (z[4] - z[6]), z[7] + fr * (z[5] - z[7])))

    def to_deviation(self, x):
        y = x.copy()
        y[8:] -= self.straight(x[:8])
        return y

    def from_deviation(self, y):
        x = y.copy()
        x[8:] += self.straight(y[:8])
        return x

    def g(self, tau, Y):
        """The derivative of (z, v) at τ into the step."""
        ct = self.expm(tau, Y[8:])
        d = self.f(np.concatenate((Y[:8], ct + self.straight(Y[:8]))))
        out = np.empty_like(Y)
        out[:8] = d[:8]
        # the straight twist's rate is the same linear map of (ż) as of (z)
        out[8:] = self.expm(-tau, d[8:] - self.straight(d[:8]) - self.L @ ct)
        return out

    def step(self, y, h):
        """One step of size h from (z, c̃) = y: (new y, error norm, lumped share)."""
        ns = dop.N_STAGES
        A, B, C = dop.A, dop.B, dop.C
        K = np.empty((ns + 1, y.size))
        K[0] = self.g(0.0, y)
        for s in range(1, ns):
            K[s] = self.g(C[s] * h, y + h * (A[s, :s] @ K[:s]))
        yn = y + h * (B @ K[:ns])
        K[ns] = self.g(h, yn)
        scale = self.atol + self.rtol * np.maximum(np.abs(y), np.abs(yn))
        e5, e3 = (K.T @ dop.E5) / scale, (K.T @ dop.E3) / scale
        a5, a3 = np.sum(e5**2), np.sum(e3**2)
        err = 0.0 if a5 == 0.0 else h * a5 / np.sqrt((a5 + 0.01 * a3) * y.size)
        share = np.sum(e5[:8] ** 2) / a5 if a5 > 0.0 else 0.0
        return np.concatenate((yn[:8], self.expm(h, yn[8:]))), err, share

    def integrate(self, x0, span, h=1e-3):
        """(end state, accepted steps, rejected steps, mean lumped share)."""
        y, t, steps, rejected, share, after_rejection = self.to_deviation(x0), 0.0, 0, 0, 0.0, False
        while t < span - 1e-12:
            h = min(h, span - t)
            y_new, err, sh = self.step(y, h)
            if err < 1.0:
                t, y, steps, share = t + h, y_new, steps + 1, share + sh
                factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** (-1.0 / 8.0))
                h *= min(1.0, factor) if after_rejection else factor
                after_rejection = False
            else:
                h *= max(0.2, 0.9 * err ** (-1.0 / 8.0))
                rejected, after_rejection = rejected + 1, True
        return self.from_deviation(y), steps, rejected, share / max(steps, 1)


def errors(x, ref, m) -> str:
    d = np.abs(x - ref)
    return (f"phi {d[4]:.1e} rad, phidot {d[5]:.1e} rad/s, pipe angles {d[8:8 + m].max():.1e} "
            f"rad, pipe speeds {d[8 + m:].max():.1e} rad/s")  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", default="paper")
    ap.add_argument("--initial", default="rest")
    ap.add_argument("--elements", type=int, default=40)
    ap.add_argument("--w0", type=float, default=9.0)
    ap.add_argument("--start", type=float, default=50.0, help="start of the window (s)")
    ap.add_argument("--span", type=float, default=2.0, help="length of the window (s)")
    ap.add_argument("--rtol", type=float, default=1e-8)
    args = ap.parse_args()
    params = DrillstringParameters(pipe_elements=args.elements, bit_law=args.law)
    options = SimulationOptions(rtol=args.rtol)
    sim = SegmentSimulator(
        params, Scenario(table_speed=args.w0, t_end=args.start, initial=args.initial), options
    )
    sim.advance(args.start)
    x0 = sim.workspace.state.copy()
    bit = sim.workspace.bit_state
    atol, rtol = (np.asarray(a, dtype=float) for a in options.tolerances(sim.model))
    ref, c_ref, _ = kernel_run(params, args.w0, x0, args.span, 1e-11)
    ker, c_ker, n_ev = kernel_run(params, args.w0, x0, args.span, args.rtol)
    proto = LawsonChain(sim.model, atol, rtol, 0 if bit is None else int(bit))
    law, steps, rejected, share = proto.integrate(x0, args.span)
    m = args.elements - 1
    print(f"{args.law}, from {args.initial}, N = {args.elements}: {args.span:g} s from the "
          f"kernel's state at {args.start:g} s, rtol {args.rtol:g}")  # fmt: skip
    if n_ev:
        print(f"  the kernel logs {n_ev} events in this window: the prototype has none, "
              "choose another window")  # fmt: skip
    print(f"  kernel        {c_ker['steps']:6d} steps ({c_ker['rejected_steps']} rejected); "
          f"vs rtol 1e-11 ({c_ref['steps']} steps): {errors(ker, ref, m)}")  # fmt: skip
    print(f"  chain-exact   {steps:6d} steps ({rejected} rejected); vs rtol 1e-11: "
          f"{errors(law, ref, m)}")  # fmt: skip
    print(f"  lumped states' share of the prototype's error estimate {share:.3f} (the rest: "
          "the chain's forcing by its ends)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
