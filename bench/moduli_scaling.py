"""Elastic moduli against pressure: O'Hern scaling and friction (not a test: prints tables
and draws a figure).

Makes (or reuses) LAMMPS packings, method I, stress case iii, N particles (default 300),
frictionless (μ = 0) and μ = 0.2, at P = 1e-1, 3e-2, 1e-2, 3e-3, 1e-3, for each seed
(default 1 and 2), every stage capped at ``max_time`` = 2e4 τ, two engines at a time (each
engine is a process; they run niced). Each final packing (``final/atoms.dump`` and
``final/contacts.dump``, as dumped) goes through :func:`jamanalysis.moduli.moduli` on one
thread, with the run's k_n, k_t, μ and the ``--sliding`` model of the contacts at the
Coulomb cap (default ``slip``; at μ = 0.2 the ``stick`` branch is computed as well, to show
how much the contacts at the cap matter).

Printed: a table per μ (P, Z of the non-rattlers, Z − Z_iso, K and G relaxed and affine,
G/K, sliding contacts, zero modes), the per-pressure means over the seeds, and the fits:

* frictionless: log(G/K) against log(Z − 6), ordinary least squares over all packings
  (the standard error of the slope from their scatter, seeds included) and, second, a fit
  of the seed means weighted by the seeds' standard error; verdict by the rule
  |α − 1| ≤ 2 SE(α) (O'Hern et al. 2003: G/K ∝ (Z − Z_iso)^1); the exponents of K, G,
  G/K and Z − 6 against P by the same kind of fit (harmonic contacts: 0, 1/2, 1/2, 1/2);
* μ = 0.2: G/K against P and against Z − 4 (z_iso = d + 1 for frictional spheres), and its
  change over the pressure range next to the frictionless one.

Speed figures (``--speed``, default on): the stiffness route (relaxed K, G: ``moduli``
without the dense mode count) on N = ``--big-n`` (2000) packings at P = 1e-2, frictionless
and μ = 0.2, and the vibrational density of states of an N = ``--dos-n`` (1000) μ = 0.2
packing with rotations, each on one thread (``OMP_NUM_THREADS=1`` and threadpoolctl);
wall and CPU time with the load average before and after. The stiffness route is timed
with the code's sparse LU (one particle's translations held, ``_lu="pinned"``) and, in the
same run, with the earlier one (the matrix bordered by the translations,
``_lu="bordered"``), μ = 0.2 pinned once before and once after. ``--speed-only`` times
only these (no N = ``--n`` packings, no fits); ``--no-dos`` leaves out the density of
states. Results go to
``DIR/moduli_scaling.json`` and the figure to ``DIR/moduli_scaling.png``.

Usage::

    nice -n 10 .venv/bin/python bench/moduli_scaling.py --out DIR [--n 300] [--seeds 1,2]
        [--pressures 1e-1,3e-2,1e-2,3e-3,1e-3] [--mus 0,0.2] [--sliding slip] [--jobs 2]
        [--max-time 2e4] [--no-speed | --speed-only] [--no-dos] [--big-n 2000] [--dos-n 1000]
"""

from __future__ import annotations

import os

# one thread for the linear algebra of this process (and the engines it starts)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ThreadPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

Z_FRICTIONLESS = 6.0   # 2d, the isostatic contact number of frictionless spheres
Z_FRICTIONAL = 4.0     # d + 1, that of frictional spheres (any μ > 0)
NICE = 10


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def be_nice() -> None:
    """Raise this process's niceness (inherited by the engines) to at least NICE."""
    cur = os.nice(0)
    if cur < NICE:
        os.nice(NICE - cur)


# --------------------------------------------------------------------------- runs
def run_name(n: int, mu: float, pressure: float, seed: int) -> str:
    return f"n{n}_mu{mu:g}_P{pressure:g}_s{seed}"


def make_run(out: Path, n: int, mu: float, pressure: float, seed: int, max_time: float) -> dict:
    """Run (or reuse, or resume) one method-I packing; returns a small record."""
    from jamanalysis.runs.params import RunParams
    from jamanalysis.runs.runner import run

    params = RunParams(backend="lammps", method="I", n=n, mu=mu, pressure=pressure, stress="iii", seed=seed,
                       max_time=max_time)
    man_path = out / "manifest.json"
    t = time.perf_counter()
    reused = False
    if man_path.exists():
        man = json.loads(man_path.read_text())
        if man.get("parameters") != params.to_dict():
            raise SystemExit(f"moduli_scaling: {out} holds a run with other parameters; remove it or use "
                             "another --out")
        if man.get("status") == "complete":
            reused = True
        else:
            log(f"resuming {out.name}")
            run(params, out, resume=True)
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        log(f"running {out.name}")
        run(params, out)
    summary = json.loads((out / "summary.json").read_text())
    man = json.loads(man_path.read_text())
    wall = time.perf_counter() - t
    if not reused:
        log(f"done {out.name} in {wall:.0f} s (jammed: {summary.get('jammed')})")
    return {"dir": str(out), "n": n, "mu": mu, "target": pressure, "seed": seed, "reused": reused,
            "jammed": bool(summary.get("jammed")), "run_pressure": summary.get("pressure"),
            "stage_reason": man["stages"][-1].get("reason"), "stage_time": man["stages"][-1].get("time"),
            "kn": float(man["system"]["kn"]), "kt": float(man["system"]["kt"]),
            "sys_mu": float(man["system"]["mu"])}


def load(rec: dict):
    from jamanalysis.pipeline import iter_frames

    d = Path(rec["dir"]) / "final"
    return next(iter_frames(d / "atoms.dump", d / "contacts.dump"))


# --------------------------------------------------------------------------- order
def crystalline_fraction(frame, contacts) -> float:
    """Fraction of particles in a crystalline environment by the ten Wolde–Frenkel rule on
    the contact network: q_6m(i) the mean of Y_6m over the bond directions of i's contacts
    (δ > 0), a "solid bond" where the normalised q_6(i) · q_6(j)* exceeds 0.7, a crystalline
    particle with at least 7 of them. An fcc or hcp crystal keeps 12 contacts at any pressure
    (fraction 1); an amorphous packing near Z = 6 has almost none. Monodisperse spheres can
    order under compression, which changes the moduli (fcc has G/K near 0.6 at any P)."""
    from scipy.special import sph_harm_y

    i = np.asarray(contacts.i)
    j = np.asarray(contacts.j)
    r = np.asarray(contacts.rij, float)
    d = np.linalg.norm(r, axis=1)
    keep = frame.radii[i] + frame.radii[j] - d > 0
    i, j, r, d = i[keep], j[keep], r[keep], d[keep]
    theta = np.arccos(np.clip(r[:, 2] / d, -1.0, 1.0))
    phi = np.arctan2(r[:, 1], r[:, 0])
    y = np.stack([sph_harm_y(6, m, theta, phi) for m in range(-6, 7)], axis=1)  # Y_6m(-r) = Y_6m(r)
    n = frame.n
    q = np.zeros((n, 13), complex)
    np.add.at(q, i, y)
    np.add.at(q, j, y)
    norm = np.linalg.norm(q, axis=1)
    ok = norm > 0
    q[ok] /= norm[ok, None]
    dot = np.real(np.einsum("ma,ma->m", q[i], np.conj(q[j])))
    solid = dot > 0.7
    count = np.bincount(i[solid], minlength=n) + np.bincount(j[solid], minlength=n)
    return float(np.count_nonzero(count >= 7) / n)


# --------------------------------------------------------------------------- moduli
def packing_moduli(rec: dict, sliding: str) -> dict:
    from threadpoolctl import threadpool_limits

    from jamanalysis.moduli import moduli

    frame, contacts = load(rec)
    kw = dict(kn=rec["kn"], kt=rec["kt"], mu=rec["sys_mu"])
    with threadpool_limits(1):
        t = time.process_time()
        m = moduli(frame, contacts, sliding=sliding, **kw)
        cpu = time.process_time() - t
        stick = None
        if rec["sys_mu"] > 0 and sliding != "stick":
            s = moduli(frame, contacts, sliding="stick", count_modes=False, **kw)
            stick = {"K": s["K"], "G": s["G"]}
    xtal = crystalline_fraction(frame, contacts)
    z_iso = Z_FRICTIONAL if rec["sys_mu"] > 0 else Z_FRICTIONLESS
    return {**rec, "sliding_model": sliding, "P": m["pressure"], "Z": m["Z"], "Z_minus_6": m["Z"] - 6.0,
            "Z_minus_4": m["Z"] - 4.0, "Z_iso": z_iso, "K": m["K"], "G": m["G"], "K_affine": m["K_affine"],
            "G_affine": m["G_affine"], "G_over_K": m["G"] / m["K"],
            "G_over_K_affine": m["G_affine"] / m["K_affine"], "n_sliding": m["n_sliding"],
            "n_contacts": m["n_contacts"], "n_rattlers": m["n_rattlers"], "zero_modes": m["zero_modes"],
            "zero_modes_trivial": m["zero_modes_trivial"], "floppy_modes": m["floppy_modes"],
            "solver": m["solver"], "residual": m["residual"], "cpu_s": cpu, "stick": stick,
            "crystalline": xtal}


# --------------------------------------------------------------------------- fits
def ols(x, y) -> dict:
    """Straight line y = a + b x by least squares (scipy.stats.linregress): slope, its
    standard error from the residual scatter, intercept, number of points."""
    from scipy.stats import linregress

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if np.count_nonzero(ok) < 3:
        return {"slope": float("nan"), "se": float("nan"), "intercept": float("nan"), "n": int(ok.sum())}
    r = linregress(x[ok], y[ok])
    return {"slope": float(r.slope), "se": float(r.stderr), "intercept": float(r.intercept),
            "intercept_se": float(r.intercept_stderr), "n": int(ok.sum()), "r": float(r.rvalue)}


def weighted_means_fit(rows: list[dict], xkey, ykey) -> dict:
    """Fit log y = a + b log x to the seed means at each target pressure, weighted by the
    standard error of the mean of log y over the seeds (scipy.optimize.curve_fit,
    absolute_sigma). Needs at least two seeds per pressure."""
    from scipy.optimize import curve_fit

    xs, ys, ss = [], [], []
    for p in sorted({r["target"] for r in rows}):
        g = [r for r in rows if r["target"] == p]
        lx = np.log([xkey(r) for r in g])
        ly = np.log([ykey(r) for r in g])
        if len(g) < 2 or not (np.all(np.isfinite(lx)) and np.all(np.isfinite(ly))):
            return {"slope": float("nan"), "se": float("nan"), "n": 0}
        xs.append(lx.mean())
        ys.append(ly.mean())
        ss.append(ly.std(ddof=1) / math.sqrt(len(g)))
    xs, ys, ss = map(np.asarray, (xs, ys, ss))
    # a seed pair that happens to agree closely would get all the weight: floor each
    # standard error at the median one
    ss = np.maximum(ss, np.median(ss))
    popt, pcov = curve_fit(lambda x, a, b: a + b * x, xs, ys, p0=(0.0, 1.0), sigma=ss, absolute_sigma=True)
    chi2 = float(np.sum(((ys - popt[0] - popt[1] * xs) / ss) ** 2))
    return {"slope": float(popt[1]), "se": float(math.sqrt(pcov[1, 1])), "intercept": float(popt[0]),
            "n": int(xs.size), "chi2": chi2, "dof": int(xs.size - 2)}


def verdict(fit: dict, expected: float, k: float = 2.0) -> dict:
    d = fit["slope"] - expected
    ok = bool(abs(d) <= k * fit["se"]) if math.isfinite(fit["se"]) else False
    return {"expected": expected, "deviation": d, "in_se": d / fit["se"] if fit["se"] else float("nan"),
            "rule": f"|slope - {expected:g}| <= {k:g} SE", "consistent": ok}


# --------------------------------------------------------------------------- tables
def fmt_modes(r: dict) -> str:
    zm = "-" if r["zero_modes"] is None else str(r["zero_modes"])
    fl = "-" if r["floppy_modes"] is None else str(r["floppy_modes"])
    return f"{zm:>4s} ({r['zero_modes_trivial']:>3d} triv, {fl:>2s} fl)"


def print_packings(rows: list[dict], mu: float) -> None:
    fr = mu > 0
    print(f"\nmu = {mu:g}: each packing (sliding model '{rows[0]['sliding_model']}'; Z of the non-rattlers)")
    head = (f"{'P target':>8s} {'seed':>4s} {'P':>10s} {'jam':>3s} {'Z':>6s} "
            + (f"{'Z-4':>6s} {'Z-6':>7s}" if fr else f"{'Z-6':>6s}")
            + f" {'ratt':>4s} {'K':>7s} {'K aff':>7s} {'G':>8s} {'G aff':>7s} {'G/K':>7s} {'aff G/K':>7s}"
            + (f" {'slide':>5s} {'G stick':>8s}" if fr else "") + f" {'zero modes':>21s} {'solver':>6s} {'xtal':>5s}")
    print(head)
    for r in sorted(rows, key=lambda r: (-r["target"], r["seed"])):
        line = (f"{r['target']:8.0e} {r['seed']:4d} {r['P']:10.4e} {'y' if r['jammed'] else 'n':>3s} {r['Z']:6.3f} "
                + (f"{r['Z_minus_4']:6.3f} {r['Z_minus_6']:+7.3f}" if fr else f"{r['Z_minus_6']:6.3f}")
                + f" {r['n_rattlers']:4d} {r['K']:7.4f} {r['K_affine']:7.4f} {r['G']:8.5f} {r['G_affine']:7.4f}"
                  f" {r['G_over_K']:7.4f} {r['G_over_K_affine']:7.4f}")
        if fr:
            line += f" {r['n_sliding']:5d} {r['stick']['G'] if r['stick'] else float('nan'):8.5f}"
        print(line + f" {fmt_modes(r)} {r['solver']:>6s} {r['crystalline']:5.2f}")


def seed_means(rows: list[dict]) -> list[dict]:
    out = []
    for p in sorted({r["target"] for r in rows}, reverse=True):
        g = [r for r in rows if r["target"] == p]
        m = {"target": p, "n": len(g)}
        for k in ("P", "Z", "Z_minus_6", "Z_minus_4", "K", "G", "G_over_K", "K_affine", "G_affine", "n_sliding"):
            v = np.array([r[k] for r in g], float)
            m[k] = float(v.mean())
            m[k + "_se"] = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")
        out.append(m)
    return out


def print_means(means: list[dict], mu: float) -> None:
    print(f"\nmu = {mu:g}: means over the seeds (± standard error of the mean)")
    print(f"{'P target':>8s} {'n':>2s} {'Z':>14s} {'K':>16s} {'G':>18s} {'G/K':>16s} {'sliding':>12s}")
    for m in means:
        print(f"{m['target']:8.0e} {m['n']:2d} {m['Z']:7.3f} ± {m['Z_se']:.3f} {m['K']:7.4f} ± {m['K_se']:.4f}"
              f" {m['G']:8.5f} ± {m['G_se']:.5f} {m['G_over_K']:7.4f} ± {m['G_over_K_se']:.4f}"
              f" {m['n_sliding']:6.1f} ± {m['n_sliding_se']:.1f}")


def print_fit(name: str, fit: dict, v: dict | None = None) -> None:
    s = f"  {name:42s} slope {fit['slope']:+.3f} ± {fit['se']:.3f} ({fit['n']} points"
    if "chi2" in fit:
        s += f", chi2 {fit['chi2']:.2f} / {fit['dof']} dof"
    s += ")"
    if v is not None:
        s += (f"; expected {v['expected']:g}: {v['in_se']:+.1f} SE -> "
              f"{'consistent' if v['consistent'] else 'NOT consistent'} ({v['rule']})")
    print(s)


# --------------------------------------------------------------------------- speed
def timed(fn):
    """(result, wall s, CPU s of this process, load averages before and after)."""
    before = os.getloadavg()
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c, before, os.getloadavg()


def speed(recs: dict, dos: bool = True) -> list[dict]:
    from threadpoolctl import threadpool_info, threadpool_limits

    from jamanalysis.moduli import moduli, vibrational_dos

    out = []
    # the stiffness route with the sparse LU of the code ("pinned") and, for comparison in
    # the same run, the earlier one ("bordered"); then the pinned one again
    for key, what, lu in (("big0", "stiffness route, relaxed K and G (no mode count)", "pinned"),
                          ("big0", "stiffness route, relaxed K and G (no mode count)", "bordered"),
                          ("big02", "stiffness route, relaxed K and G (no mode count)", "pinned"),
                          ("big02", "stiffness route, relaxed K and G (no mode count)", "bordered"),
                          ("big02", "stiffness route, relaxed K and G (no mode count)", "pinned"),
                          ("dos", "vibrational density of states (dense eig, rotations)", None)):
        rec = recs.get(key)
        if rec is None or (key == "dos" and not dos):
            continue
        frame, contacts = load(rec)
        kw = dict(kn=rec["kn"], kt=rec["kt"], mu=rec["sys_mu"])
        with threadpool_limits(1):
            threads = sorted({i.get("num_threads") for i in threadpool_info()})
            if key == "dos":
                res, wall, cpu, l0, l1 = timed(lambda: vibrational_dos(frame, contacts, rotations=True, **kw))
                extra = {"dof": res["dof"], "zero_modes": res["zero_modes"], "negative_modes": res["negative_modes"],
                         "max_imag": res["max_imag"], "symmetric": res["symmetric"], "target_s": 120.0}
            else:
                res, wall, cpu, l0, l1 = timed(lambda: moduli(frame, contacts, _lu=lu, **kw))
                extra = {"K": res["K"], "G": res["G"], "solver": res["solver"], "residual": res["residual"],
                         "dof": res["dof"], "Z": res["Z"], "n_sliding": res["n_sliding"], "target_s": 10.0, "lu": lu}
        r = {"what": what, "n": rec["n"], "mu": rec["sys_mu"], "P": rec["target"], "wall_s": wall, "cpu_s": cpu,
             "load_before": l0, "load_after": l1, "threads": threads, **extra}
        log(f"timed {what}{f' ({lu} LU)' if lu else ''}, N = {rec['n']}, mu = {rec['sys_mu']:g}: wall {wall:.1f} s, "
            f"CPU {cpu:.1f} s")
        out.append(r)
    return out


def print_speed(rows: list[dict]) -> None:
    print(f"\nspeed (one thread; {os.cpu_count()} CPUs; load average 1/5/15 min before -> after)")
    for r in rows:
        ok_cpu = "meets" if r["cpu_s"] <= r["target_s"] else "MISSES"
        ok_wall = "meets" if r["wall_s"] <= r["target_s"] else "MISSES"
        print(f"  {r['what']}{' (' + r['lu'] + ' LU)' if r.get('lu') else ''}, N = {r['n']}, mu = {r['mu']:g}, "
              f"P = {r['P']:g}, {r['dof']} dof/particle:"
              f" wall {r['wall_s']:.1f} s ({ok_wall} <= {r['target_s']:g} s), CPU {r['cpu_s']:.1f} s ({ok_cpu});"
              f" load {'/'.join(f'{x:.2f}' for x in r['load_before'])} -> "
              f"{'/'.join(f'{x:.2f}' for x in r['load_after'])}"
              + (f"; solver {r['solver']}, residual {r['residual']:.1e}, K = {r['K']:.4f}, G = {r['G']:.5f}"
                 if "solver" in r else f"; negative modes {r['negative_modes']}, max |Im w2| {r['max_imag']:.1e}"))


# --------------------------------------------------------------------------- figure
def figure(rows0: list[dict], rows2: list[dict], fit0: dict, path: Path) -> None:
    from matplotlib.ticker import NullFormatter

    from jamanalysis.plots import COLORS, new_figure, save, style

    fig, (a, b) = new_figure(1, 2, width=6.8, height=2.9)
    with style():
        sets = [(rows0, "o", COLORS[0], r"$\mu = 0$, $Z_{iso} = 6$", "Z_minus_6"),
                (rows2, "s", COLORS[1], r"$\mu = 0.2$, $Z_{iso} = 4$", "Z_minus_4")]
        for rows, mk, c, lab, zkey in sets:
            if not rows:
                continue
            x = np.array([r[zkey] for r in rows])
            y = np.array([r["G_over_K"] for r in rows])
            ok = (x > 0) & (y > 0)
            a.loglog(x[ok], y[ok], mk, color=c, mfc="none", label=lab)
        if rows0 and math.isfinite(fit0["slope"]):
            x = np.array([r["Z_minus_6"] for r in rows0])
            xx = np.geomspace(x[x > 0].min(), x[x > 0].max(), 20)
            a.loglog(xx, np.exp(fit0["intercept"]) * xx ** fit0["slope"], "-", color=COLORS[0], lw=1,
                     label=f"fit, slope {fit0['slope']:.2f} ± {fit0['se']:.2f}")
            c1 = np.exp(np.mean(np.log([r["G_over_K"] for r in rows0]) - np.log(x)))
            a.loglog(xx, c1 * xx, ":", color=COLORS[7], lw=1, label="slope 1")
        a.set_xlabel(r"$Z - Z_{iso}$ (non-rattlers)")
        a.set_ylabel(r"$G/K$ (relaxed)")
        a.legend(loc="lower right")
        for rows, mk, c, mu in ((rows0, "o", COLORS[0], 0), (rows2, "s", COLORS[1], 0.2)):
            if not rows:
                continue
            p = np.array([r["P"] for r in rows])
            b.loglog(p, [r["K"] for r in rows], mk, color=c, label=rf"$K$, $\mu = {mu:g}$")
            b.loglog(p, [r["G"] for r in rows], mk, color=c, mfc="none", label=rf"$G$, $\mu = {mu:g}$")
        if rows0:
            p = np.array([r["P"] for r in rows0])
            pp = np.geomspace(p.min(), p.max(), 20)
            g0 = np.exp(np.mean(np.log([r["G"] for r in rows0]) - 0.5 * np.log(p)))
            b.loglog(pp, g0 * pp ** 0.5, ":", color=COLORS[7], lw=1, label=r"$\propto P^{1/2}$")
        b.set_xlabel(r"$P$ ($k_n/d$)")
        b.set_ylabel(r"$K$, $G$ ($k_n/d$)")
        lo, hi = b.get_ylim()
        b.set_ylim(lo, hi * 2.5)  # room for the legend
        b.legend(loc="upper left", ncol=2)
        for ax in (a, b):
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
    save(fig, path.with_suffix(""), formats=("png",))


# --------------------------------------------------------------------------- main
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="results directory (runs in OUT/runs/)")
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--pressures", default="1e-1,3e-2,1e-2,3e-3,1e-3")
    ap.add_argument("--mus", default="0,0.2")
    ap.add_argument("--sliding", default="slip", choices=("slip", "free", "stick"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=2e4)
    ap.add_argument("--no-speed", action="store_true", help="skip the N = 2000 / 1000 timings")
    ap.add_argument("--speed-only", action="store_true", help="only the timings (no N = --n packings, no fits)")
    ap.add_argument("--no-dos", action="store_true", help="skip the vibrational density of states timing")
    ap.add_argument("--big-n", type=int, default=2000)
    ap.add_argument("--dos-n", type=int, default=1000)
    a = ap.parse_args()
    be_nice()
    out = Path(a.out)
    runs = out / "runs"
    seeds = [int(s) for s in a.seeds.split(",")]
    pressures = [float(p) for p in a.pressures.split(",")]
    mus = [float(m) for m in a.mus.split(",")]

    jobs_todo = {}
    if not a.no_speed:  # the long runs first
        jobs_todo["big0"] = (a.big_n, 0.0, 1e-2, 1)
        jobs_todo["big02"] = (a.big_n, 0.2, 1e-2, 1)
        if not a.no_dos:
            jobs_todo["dos"] = (a.dos_n, 0.2, 1e-2, 1)
    if a.no_speed and a.speed_only:
        raise SystemExit("moduli_scaling: --no-speed and --speed-only exclude each other")
    for mu in ([] if a.speed_only else mus):
        for p in pressures:
            for s in seeds:
                jobs_todo[(mu, p, s)] = (a.n, mu, p, s)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(a.jobs) as ex:
        futs = {k: ex.submit(make_run, runs / run_name(*v), *v, a.max_time) for k, v in jobs_todo.items()}
        recs = {}
        for k, f in futs.items():
            try:
                recs[k] = f.result()
            except Exception as e:  # an engine failure: report it, go on with the others
                log(f"run {run_name(*jobs_todo[k])} failed: {type(e).__name__}: {e}")
    log(f"runs ready in {time.perf_counter() - t0:.0f} s")

    rows = []
    for k, rec in recs.items():
        if isinstance(k, tuple):
            rows.append(packing_moduli(rec, a.sliding))
    by_mu = {mu: [r for r in rows if r["mu"] == mu] for mu in mus}
    print(f"method I, case iii, N = {a.n}, seeds {a.seeds}, max_time {a.max_time:g} per stage; "
          f"moduli of the final dumps as dumped, k_n = k_t = {rows[0]['kn']:g}" if rows else "no packings")
    report = {"command": " ".join(["python", "bench/moduli_scaling.py"] + sys.argv[1:]), "sliding": a.sliding,
              "packings": rows, "means": {}, "fits": {}}
    for mu in mus:
        if by_mu[mu]:
            print_packings(by_mu[mu], mu)
            report["means"][f"{mu:g}"] = seed_means(by_mu[mu])
            print_means(report["means"][f"{mu:g}"], mu)

    r0 = by_mu.get(0.0, [])
    fit_gk = {"slope": float("nan"), "se": float("nan")}
    if r0:
        print("\nfrictionless fits (log-log; SE from the scatter of the packings, seeds included)")
        lz = np.log([r["Z_minus_6"] for r in r0])
        lgk = np.log([r["G_over_K"] for r in r0])
        fit_gk = ols(lz, lgk)
        v = verdict(fit_gk, 1.0)
        print_fit("G/K vs Z - 6 (all packings, OLS)", fit_gk, v)
        fw = weighted_means_fit(r0, lambda r: r["Z_minus_6"], lambda r: r["G_over_K"])
        vw = verdict(fw, 1.0) if math.isfinite(fw["slope"]) else None
        print_fit("G/K vs Z - 6 (seed means, weighted)", fw, vw)
        fits = {"GK_vs_dZ": {**fit_gk, "verdict": v}, "GK_vs_dZ_weighted": {**fw, "verdict": vw}}
        print("  diagnostics (OLS, same rule):")
        low = [r for r in r0 if r["target"] <= 1e-2 * 1.0001]
        for name, sub, xk, yk, e in (
                ("G vs Z - 6", r0, "Z_minus_6", "G", 1.0),
                ("G/K vs Z - 6, P <= 1e-2", low, "Z_minus_6", "G_over_K", 1.0),
                ("K vs P", r0, "P", "K", 0.0), ("K vs P, P <= 1e-2", low, "P", "K", 0.0),
                ("G vs P", r0, "P", "G", 0.5), ("G/K vs P", r0, "P", "G_over_K", 0.5),
                ("Z - 6 vs P", r0, "P", "Z_minus_6", 0.5)):
            f = ols(np.log([r[xk] for r in sub]), np.log([r[yk] for r in sub]))
            vv = verdict(f, e)
            print_fit(name, f, vv)
            fits[name] = {**f, "verdict": vv}
        report["fits"]["0"] = fits
    r2 = by_mu.get(0.2, [])
    if r2:
        print("\nmu = 0.2 fits (log-log, OLS over all packings)")
        lp = np.log([r["P"] for r in r2])
        fits = {}
        for name, y in (("K_vs_P", [r["K"] for r in r2]), ("G_vs_P", [r["G"] for r in r2]),
                        ("GK_vs_P", [r["G_over_K"] for r in r2]), ("Z4_vs_P", [r["Z_minus_4"] for r in r2])):
            f = ols(lp, np.log(y))
            print_fit(name.replace("_vs_", " vs ").replace("GK", "G/K").replace("Z4", "Z - 4"), f)
            fits[name] = f
        f = ols(np.log([r["Z_minus_4"] for r in r2]), np.log([r["G_over_K"] for r in r2]))
        print_fit("G/K vs Z - 4", f)
        fits["GK_vs_dZ4"] = f
        m2, m0 = report["means"]["0.2"], report["means"].get("0")
        lo, hi = m2[-1], m2[0]
        s = (f"  G/K from P = {hi['target']:g} to {lo['target']:g}: {hi['G_over_K']:.3f} -> {lo['G_over_K']:.3f}"
             f" (x{lo['G_over_K'] / hi['G_over_K']:.2f}); Z - 4: {hi['Z_minus_4']:.3f} -> {lo['Z_minus_4']:.3f}")
        if m0:
            s += (f"; frictionless G/K {m0[0]['G_over_K']:.3f} -> {m0[-1]['G_over_K']:.3f}"
                  f" (x{m0[-1]['G_over_K'] / m0[0]['G_over_K']:.2f})")
        print(s)
        report["fits"]["0.2"] = fits
    if not a.no_speed:
        report["speed"] = speed(recs, dos=not a.no_dos)
        print_speed(report["speed"])
    if rows:
        figure(r0, r2, fit_gk, out / "moduli_scaling.png")
        print(f"\nfigure: {out / 'moduli_scaling.png'}")
    from jamanalysis._util import atomic_write_text

    atomic_write_text(out / "moduli_scaling.json", json.dumps(report, indent=1, default=_json) + "\n")
    return 0


def _json(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


if __name__ == "__main__":
    sys.exit(main())
