"""Benchmark: closed-loop simulation of the full-order tdt2025 loop, gustcli vs control / scipy.

The loop is the campaign's: the surrogate rig (``gustcli.campaigns.tdt2025.rig.RigSimulator``,
all 12 modes, both lag states per mode, exact fractional actuator delays, sniffer;
68 states) at Mach 0.55 / 110 psf with 0.5 Hz vanes and sensor noise, and the NASA
LQG with the extended-state KF (24 controller states + the 10 Hz command filter),
synthesised exactly as the ``tdt2025.synthesize`` stage does from the campaign file's
``[stages.synth_nasa]`` parameters, ZOH-discretised and expanded to the three surfaces
as ``tdt2025.simulate`` does.  1 kHz, ``--duration`` s (default 20 s = 20 000 samples).

Rows (samples/s = closed-loop samples simulated per second of wall time):

* ``gustcli campaign loop``: ``run_feedback`` on the RigSimulator with the controller engaged
  from t = 0 (ramp = 1), one closed-loop pass, everything the campaign does per closed-loop pass:
  the rig's gust and vane signals, its seeded noise stream (27 channels, sniffer turbulence
  included, the rows ``measure()`` draws) and the compiled kernel ``gustcli.sim.kernel.closed_loop``,
  which forms in the loop the ``measure()`` outputs the campaign scores (``stages.FLY_OUTPUTS``:
  SG01, LASER) and the four the controller reads (bit for bit as forming all 27); the reference
  of the ratio and difference columns.  The noise record is drawn once per record and process
  (``loop._record_noise``): in the campaign the open-loop reference pass draws it and the
  closed-loop pass reads it; here the warm-up call draws it (the last row times the pass that
  draws it);
* gustcli ``run_gla_case`` as the ``sim_nasa`` stage runs it: open-loop reference pass plus
  the closed-loop pass (engaged at 6 s, 2 s ramp, commands clipped to +-10 deg), both memos
  (open-loop record, noise record) forgotten before every repetition: the first row of a
  frequency; samples/s counts the N closed-loop samples (the open-loop pass is extra work);
* ``gustcli.sim.kernel.closed_loop`` alone on the same loop, its inputs (gust, noise) built
  outside the timer as for the dlsim row (like for like; the campaign row also generates the
  rig's gust and noise streams and assembles all 27 outputs);
* the same loop through the rig's generic ``measure()``/``step()`` interface in NumPy
  (``_run_feedback_generic``: the loop as it was before the compiled paths);
* ``control.forced_response`` and ``scipy.signal.dlsim`` on the same loop as one LTI
  system (``closed_loop_matrix`` for A; inputs gust at mid-sample, gust at the sample and
  sensor noise, identical to the rig's; initial state the rig's periodic steady state);
* gustcli ``sim.closed_loop.simulate_lti_loop`` (the loop closed analytically and run
  with dlsim), with the open-loop record as output disturbance (superposition); its time
  includes producing that record with the rig's vectorised ``simulate()``;
* the campaign-loop row's ``run_feedback`` with the noise memo forgotten before every
  repetition: the pass draws the record's noise stream (what a record's first pass costs).

No saturation is active in the ramp = 1 run (checked), so the linear paths simulate the
same system; ``max |d SG01|`` is the largest difference of the noisy SG01 record
[microstrain] from the campaign-loop row (round-off only).

JIT: the kernel is compiled by numba with ``cache=True``.  Before timing, two fresh
processes measure its one-time cost: the first call with an empty cache directory
(``NUMBA_CACHE_DIR`` a new temporary directory: the compile) and the first call with the
cache just written (the cache load every later process pays).  Both include ``import numba``.

Timing: ``OPENBLAS_NUM_THREADS=1`` is set before numpy is imported (as the CLI does);
the methods run in turn, ``--repeat`` rounds (rig reset and inputs built outside the timer);
the best is reported and the spread (median / best - 1) shows how noisy the machine was.
Run: ``python benchmarks/bench_simulation.py [--duration 20] [--repeat 7] [--json]``;
``--json`` prints ``{"rows": [{"method", "samples_per_s", "ratio", "cpu_samples_per_s",
"cpu_ratio", "max_abs_d_sg01", "spread"}, ...], "jit": {...}, "samples": N, "states": n}``
instead of the table (``samples_per_s`` from wall time, ``cpu_*`` from this process's CPU time).
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from gustcli.pipeline.campaign import load_campaign  # noqa: E402
from gustcli.campaigns.tdt2025 import rig as rig_mod  # noqa: E402
from gustcli.campaigns.tdt2025 import loop as loop  # noqa: E402
from gustcli.sim import kernel  # noqa: E402
from gustcli.sim.closed_loop import simulate_lti_loop  # noqa: E402
from gustcli.campaigns.tdt2025 import stages as stages  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DT = 1e-3
FREQ_HZ = 0.5


def build_case():
    """The campaign's LQG / extended-state KF at 0.5 Hz and its rig, as the stages build them."""
    camp = load_campaign(REPO, "tdt2025")
    sp = camp.stages["synth_nasa"].params
    sim = camp.stages["sim_nasa"].params
    arr = stages.synthesize({**sp, "design": "LQG", "freq_hz": FREQ_HZ, "scheme": "eskf"}, {}, None)["controller"]
    ctrl, _, ctrl_d = stages._controller_from_arrays(arr, DT)
    ctrl_d = stages._full_commands(ctrl_d, ctrl.surfaces)
    seed = int(sim["seed"]) + int(round(100 * FREQ_HZ))
    phase = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))
    rig = rig_mod.RigSimulator(rig_mod.NOMINAL, freq_hz=FREQ_HZ, dt=DT, seed=seed, phase_rad=phase)
    return ctrl_d, rig, sim


def lti_closed_loop(rig, cd):
    """The loop (ramp = 1, no clipping) as one discrete LTI system.

    States ``[z (rig), xi (controller), f (command filter)]``; inputs ``[g(t_k + dt/2) (4),
    g(t_k) (4), e (p0)]`` (gust at mid-sample for the state update, gust at the sample for
    the output, unit sensor noise); outputs the p0 noisy rig outputs then the 3 commands.
    """
    m = rig._m
    midx = [list(rig.output_names).index(s) for s in cd.meas]
    p0, n, nc = m.C.shape[0], m.Ad.shape[0], cd.A.shape[0]
    Pf, _, Cf, Df = cd.filt
    nf = Pf.shape[0]
    A = loop.closed_loop_matrix(m.Ad, m.Bu, m.C, m.Du, cd, midx)
    S = np.diag(rig._sigma[:p0])
    B = np.zeros((n + nc + nf, 8 + p0))
    B[:n, :4] = m.Bg
    B[n:n + nc, 4:8] = cd.B_y @ m.Dg[midx]
    B[n:n + nc, 8:] = cd.B_y @ S[midx]
    C = np.zeros((p0 + 3, n + nc + nf))
    C[:p0, :n] = m.C
    C[p0:, n:n + nc] = Df @ cd.C
    C[p0:, n + nc:] = Cf
    D = np.zeros((p0 + 3, 8 + p0))
    D[:p0, 4:8] = m.Dg
    D[:p0, 8:] = S
    return A, B, C, D


def lti_controller(cd):
    """The controller as an LTI map y_meas -> cmd, sign-flipped for ``u = K (r - y)`` with r = 0."""
    Pf, Gf, Cf, Df = cd.filt
    nc, nf = cd.A.shape[0], Pf.shape[0]
    A = np.block([[cd.A + cd.B_u @ cd.C, np.zeros((nc, nf))], [Gf @ cd.C, Pf]])
    B = np.vstack([-cd.B_y, np.zeros((nf, cd.B_y.shape[1]))])
    C = np.hstack([Df @ cd.C, Cf])
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), DT)


_JIT_PROBE = "from gustcli.sim.kernel import compile_seconds; print(compile_seconds())"


def jit_cost():
    """One-time JIT cost [s] in fresh processes: compile (empty cache), then cache load (warm)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
        out = []
        for _ in range(2):
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", "import numba; " + _JIT_PROBE], env=env, check=True,
                               capture_output=True, text=True, cwd=REPO)
            out.append((float(r.stdout.split()[-1]), time.perf_counter() - t0))
    return {"compile_s": out[0][0], "cache_load_s": out[1][0],
            "process_compile_s": out[0][1], "process_cache_load_s": out[1][1]}


def timed_round_robin(fns, repeat, setup):
    """Run every function once per round, ``repeat`` rounds (load drifts hit all methods alike).

    Returns per function ``(best wall, median wall, best CPU, output)`` [s]; the CPU time of this
    process (``time.process_time``) is less disturbed by other processes on a shared machine.
    """
    times = [[] for _ in fns]
    cpus = [[] for _ in fns]
    outs = [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            setup()
            t0, c0 = time.perf_counter(), time.process_time()
            outs[i] = fn()
            times[i].append(time.perf_counter() - t0)
            cpus[i].append(time.process_time() - c0)
    return [(min(ts), statistics.median(ts), min(cs), out) for ts, cs, out in zip(times, cpus, outs)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s] at 1 kHz (default 20)")
    ap.add_argument("--repeat", type=int, default=7, help="runs per method; best and median reported")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    args = ap.parse_args(argv)
    jit = jit_cost()
    cd, rig, sim = build_case()
    N = int(round(args.duration / DT))
    names = list(rig.output_names)
    i_sg = names.index("SG01")
    p0 = rig._m.C.shape[0]
    ones = np.ones(N)
    fly = stages.FLY_OUTPUTS  # the outputs the campaign's closed-loop pass forms (besides the measured ones)
    c_sg = fly.index("SG01")

    # inputs of the LTI paths, the rig's own: gust at t_k + dt/2 and t_k, noise stream of the seed
    rig.reset()
    t = DT * np.arange(N)
    g_mid, g_out = rig._gust(t + 0.5 * DT), rig._gust(t)
    E = np.random.default_rng(rig.seed).standard_normal((N, len(names)))[:, :p0]
    W = np.hstack([g_mid, g_out, E])
    A, B, C, D = lti_closed_loop(rig, cd)
    x0 = np.concatenate([rig.z, np.zeros(A.shape[0] - rig.z.size)])
    sys_cl = control.ss(A, B, C, D, DT)
    G = control.ss(rig._m.Ad, rig._m.Bu, rig._m.C[[names.index(s) for s in cd.meas]], np.zeros((len(cd.meas), 3)), DT)
    K = lti_controller(cd)
    j_sg = cd.meas.index("SG01")

    # the kernel on the same loop with the inputs prebuilt exactly as for dlsim (like for like):
    # gust at mid-sample through Bg, gust feedthrough and noise on the measured rows
    m_ = rig._m
    midx = [names.index(s_) for s_ in cd.meas]
    S = rig._sigma[:p0]
    wy = g_out @ m_.Dg[midx].T + E[:, midx] * S[midx]
    ySG = (g_out @ m_.Dg[i_sg] + E[:, i_sg] * S[i_sg])

    def kernel_same_inputs():
        out = kernel.closed_loop(N, (m_.Ad, m_.Bu, m_.C[midx], m_.Bg), (cd.A, cd.B_u, cd.B_y, cd.C),
                                 lo=rig._lo, hi=rig._hi, filt=cd.filt, w=g_mid, wy=wy, x0=rig.z)
        return out["x"][:N] @ m_.C[i_sg] + ySG

    def lti_loop():
        rig.reset()
        run = rig.simulate(np.zeros((N, 3)))
        d = np.column_stack([run.signals[s] for s in cd.meas])
        return simulate_lti_loop(G, K, np.zeros_like(d), d)

    methods = [
        ("gustcli campaign loop: run_feedback, compiled kernel (ramp = 1, one CL pass)",
         lambda: loop.run_feedback(rig, cd, N, ones, outputs=fly), lambda o: o["y"][:, c_sg]),
        # the open-loop reference pass is memoised per process (rows sharing a rig share it): forgotten before
        # every repetition, so this row times both passes as a first row of a frequency runs them
        ("gustcli run_gla_case as sim_nasa runs it (OL ref + CL pass, ramp, clip)",
         lambda: (loop.clear_open_loop_memo(), loop.clear_noise_memo(),
                  loop.run_gla_case(rig, cd, N, float(sim["engage_s"]), float(sim["ramp_s"]), outputs=fly))[2],
         None),
        ("gustcli sim.kernel.closed_loop, inputs prebuilt as for dlsim (same loop)",
         kernel_same_inputs, lambda o: o),
        ("gustcli run_feedback, generic measure()/step() in NumPy (before)",
         lambda: loop._run_feedback_generic(rig, cd, N, ones), lambda o: o["y"][:, i_sg]),
        ("control.forced_response (LTI closed loop)",
         lambda: control.forced_response(sys_cl, t, W.T, X0=x0), lambda o: o.outputs[i_sg]),
        ("scipy.signal.dlsim (LTI closed loop)",
         lambda: scipy.signal.dlsim((A, B, C, D, DT), W, x0=x0), lambda o: o[1][:, i_sg]),
        ("gustcli simulate_lti_loop (dlsim) + rig.simulate OL record",
         lti_loop, lambda o: o["y"][:, j_sg]),
        ("gustcli run_feedback as row 1, noise record drawn in the pass (first pass)",
         lambda: (loop.clear_noise_memo(), loop.run_feedback(rig, cd, N, ones, outputs=fly))[1],
         lambda o: o["y"][:, c_sg]),
    ]
    # first call of the kernel in this process (cache load); it draws the record's noise stream, as the
    # open-loop reference pass does in the campaign
    rig.reset()
    loop.run_feedback(rig, cd, N, ones, outputs=fly)
    rows = []
    for (label, _, sg), (best, med, cpu, out) in zip(methods, timed_round_robin([m[1] for m in methods],
                                                                                args.repeat, rig.reset)):
        rows.append((label, best, med, None if sg is None else sg(out), out, cpu))
    ref = rows[0]
    cmd_max = float(np.abs(ref[4]["cmd"]).max())
    if cmd_max >= 10.0:
        raise SystemExit(f"saturation active in the ramp = 1 run (max |cmd| = {cmd_max:.2f} deg)")
    table = [{"method": label, "samples_per_s": N / best, "ratio": ref[1] / best,
              "cpu_samples_per_s": N / cpu, "cpu_ratio": ref[5] / cpu,
              "max_abs_d_sg01": None if sg is None else float(np.max(np.abs(sg - ref[3]))),
              "spread": med / best - 1} for label, best, med, sg, _, cpu in rows]
    if args.json:
        print(json.dumps({"rows": table, "jit": jit, "samples": N, "states": int(A.shape[0]),
                          "repeat": args.repeat}, indent=1))
        return
    print(f"tdt2025 closed loop: rig {rig._m.Ad.shape[0]} states + LQG/ESKF {cd.A.shape[0]} + filter "
          f"{cd.filt[0].shape[0]} = {A.shape[0]} states; {N} samples at 1 kHz; best of {args.repeat}; "
          f"max |cmd| (ramp = 1) {cmd_max:.2f} deg < 10 (no clipping)")
    print(f"JIT (numba, cache=True), fresh processes: compile {jit['compile_s']:.2f} s on an empty cache, "
          f"cache load {jit['cache_load_s']:.2f} s afterwards (first call, import numba included)")
    hdr = (f"{'method':<76} | {'samples/s':>10} | {'ratio vs kernel':>15} | {'CPU samples/s':>13} | "
           f"{'CPU ratio':>9} | {'max |d SG01|':>12} | spread")
    print(hdr)
    print("-" * len(hdr))
    for r in table:
        d = "n/a (ramped)" if r["max_abs_d_sg01"] is None else f"{r['max_abs_d_sg01']:.2e}"
        print(f"{r['method']:<76} | {r['samples_per_s']:10.0f} | {r['ratio']:15.2f} | "
              f"{r['cpu_samples_per_s']:13.0f} | {r['cpu_ratio']:9.2f} | {d:>12} | {r['spread']:5.0%}")
    dl = next(r for r in table if "dlsim" in r["method"] and r["method"].startswith("scipy"))
    kr = next(r for r in table if r["method"].startswith("gustcli sim.kernel.closed_loop"))
    print(f"campaign loop / scipy.signal.dlsim = {table[0]['samples_per_s'] / dl['samples_per_s']:.2f}x wall, "
          f"{table[0]['cpu_samples_per_s'] / dl['cpu_samples_per_s']:.2f}x CPU time; kernel alone (same inputs) / "
          f"dlsim = {kr['samples_per_s'] / dl['samples_per_s']:.2f}x wall, "
          f"{kr['cpu_samples_per_s'] / dl['cpu_samples_per_s']:.2f}x CPU time")
    fp = table[-1]
    print(f"campaign loop drawing the noise record (a record's first pass) / dlsim = "
          f"{fp['samples_per_s'] / dl['samples_per_s']:.2f}x wall, "
          f"{fp['cpu_samples_per_s'] / dl['cpu_samples_per_s']:.2f}x CPU time")
    print("ratio = time of the campaign-loop row / time of the row; "
          "d SG01 in microstrain (SG01 rms ~ 100); "
          "spread = median/best - 1 over the repeats")


if __name__ == "__main__":
    main()
