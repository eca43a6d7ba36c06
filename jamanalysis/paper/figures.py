"""The paper's Figs. 2–8 drawn from a paper sweep's runs.

Every figure takes the runs of its blocks (``figX``, ``figX-...``), groups them by every
parameter that differs between them but the seed, and names the series by those parameters
(:func:`jamanalysis.paper.select.series`). Points are mean ± std over seeds; a caption names
the paper's figure, the scale's parameters that differ from the paper's, and how many runs
of each figure met the jammed criterion.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jamanalysis.errors import InputError
from jamanalysis.report.figures import Figure
from jamanalysis.report.aggregate import mean_histogram
from jamanalysis.report.packing import fmt, num

from .select import PaperData, Point, cycle_series, series, series_name, step_series

__all__ = ["draw_paper_figures", "FIGURES"]

FIGURES = ("2", "3A", "3B", "3C", "4", "5", "6", "7", "8")
_QLABEL = {"phi": r"$\phi$", "phi_all": r"$\phi_{all}$", "Z": "Z", "f_slide": r"$f_{slide}$"}


def _draw(ax, ser: dict, *, skip=(), xlog=True, marker_offset=0):
    from jamanalysis.plots import COLORS, MARKERS

    for i, (key, pts) in enumerate(ser.items()):
        pts = [p for p in pts if p.mean is not None and (p.x > 0 or not xlog)]
        if not pts:
            continue
        x = np.array([p.x for p in pts])
        m = np.array([p.mean for p in pts])
        s = np.array([p.std if p.std is not None else 0.0 for p in pts])
        j = i + marker_offset
        ax.errorbar(x, m, yerr=s, color=COLORS[j % 7], marker=MARKERS[j % len(MARKERS)], ms=4, lw=1.0,
                    mfc="white", capsize=2, label=series_name(key, skip))
    if xlog:
        ax.set_xscale("log")
    if ser:
        ax.legend(loc="best", fontsize="x-small")


def _jam_note(pks) -> str:
    n = len(pks)
    j = sum(1 for pk in pks if pk.jammed)
    return f"{j} of {n} runs met the jammed criterion" + ("" if j == n else " (the others stopped at the time cap; kept, flagged in the tables)")


def _ser_json(ser: dict) -> dict:
    return {series_name(k): [p.to_json() for p in v] for k, v in ser.items()}


def draw_paper_figures(data: PaperData, figdir: Path, *, quantity: str = "phi", scale_note: str = "",
                       only=None, progress=lambda m: None) -> tuple[list[Figure], list[dict]]:
    """Draw the figures ``only`` (default :data:`FIGURES`) into ``figdir``; returns the
    :class:`~jamanalysis.report.figures.Figure` list and the skipped ones (``{name, reason}``)."""
    from jamanalysis import plots

    figs: list[Figure] = []
    skipped: list[dict] = []
    ql = _QLABEL.get(quantity, quantity)
    tail = (" " + scale_note) if scale_note else ""

    def emit(fig, name, caption, payload):
        progress(f"figure {name}")
        files = plots.save(fig, figdir / name)
        figs.append(Figure(name, caption, payload, [f"{figdir.name}/{f.name}" for f in files]))

    def want(f):
        return only is None or f in only

    # ---- Fig. 2: time series of each stress case
    if want("2"):
        pks = [pk for pk in data.figure("2") if pk.thermo is not None]
        if not pks:
            skipped.append({"name": "fig2", "reason": "no run of block fig2 with a LAMMPS log"})
        else:
            pks.sort(key=lambda pk: (str(pk.params.get("stress")), pk.params.get("seed") or 0))
            seen, chosen = set(), []
            for pk in pks:
                if pk.params.get("stress") not in seen:
                    seen.add(pk.params.get("stress"))
                    chosen.append(pk)
            fig, axes = plots.new_figure(3, len(chosen), width=2.6 * len(chosen), height=6.0)
            axes = np.array(axes).reshape(3, len(chosen))
            payload = {}
            for c, pk in enumerate(chosen):
                th = pk.thermo
                t = np.asarray(th["time"], dtype=float)
                tj = [x for x in th["t_jam"] if x is not None]
                a0, a1, a2 = axes[0, c], axes[1, c], axes[2, c]
                for comp in ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz"):
                    if comp in th:
                        a0.plot(t, np.abs(np.asarray(th[comp], dtype=float)), lw=0.8, label=f"|{comp.capitalize()}|")
                a0.set_yscale("log")
                a0.set_title(f"case {pk.params.get('stress')}", fontsize="small")
                a1.plot(t, np.asarray(th["ke"], dtype=float), lw=0.8, color="k", label="KE")
                a1.set_yscale("log")
                if th.get("phi") is not None:
                    a2.plot(t, np.asarray(th["phi"], dtype=float), lw=0.8, label=r"$\phi_{all}$")
                for a in (a0, a1, a2):
                    a.set_xscale("log")
                    for x in tj:
                        a.axvline(x, color="0.4", ls="--", lw=0.8)
                a2.set_xlabel("t (τ)")
                if c == 0:
                    a0.set_ylabel("stress")
                    a1.set_ylabel("KE")
                    a2.set_ylabel(r"$\phi_{all}$")
                    a0.legend(fontsize="xx-small", ncol=2)
                payload[str(pk.params.get("stress"))] = {"run": data.run_name(pk), "t_jam": tj}
            p = chosen[0].params.get("pressure")
            emit(fig, "fig2", f"Fig. 2: method I at P_a = {fmt(p, '{:.3g}')}, stress cases "
                 + ", ".join(str(pk.params.get('stress')) for pk in chosen)
                 + ": stress components (top), kinetic energy (middle) and φ_all (bottom) against time; dashed: "
                 "t_jam." + tail, payload)

    # ---- Figs. 3A, 3C: φ(P) and Z(P) per protocol
    for f, methods, what in (("3A", ("I", "II"), "methods I and II"), ("3C", ("IV", "V"), "methods IV and V")):
        if not want(f):
            continue
        pks = [pk for pk in data.figure(f) if pk.params.get("method") in methods]
        if not pks:
            skipped.append({"name": f"fig{f}", "reason": f"no complete run of blocks fig{f}*"})
            continue
        fig, (a, b) = plots.new_figure(2, 1, sharex=True, height=4.6)
        # method V as a curve through its stable decompression steps (measured P), not by
        # the target of its runs, which only says where the decompression would stop
        by_target = [pk for pk in pks if pk.params.get("method") != "V"]
        s = series(by_target, "pressure", quantity) if by_target else {}
        s.update(step_series(pks, quantity))
        sz = series(by_target, "pressure", "Z") if by_target else {}
        sz.update(step_series(pks, "Z"))
        _draw(a, s)
        _draw(b, sz)
        a.set_ylabel(ql)
        b.set_ylabel("Z")
        b.set_xlabel(r"$P_a$" if f == "3A" else r"$P$ (applied; method V: measured after each step)")
        v_note = (" Method V: a point per stable decompression step (mean over seeds of the measured P and of "
                  f"{ql.strip('$')})." if any(pk.params.get("method") == "V" for pk in pks) else "")
        emit(fig, f"fig{f}", f"Fig. {f}: {ql.strip('$')} and Z against the applied pressure P_a for {what} "
             f"(mean ± std over seeds; series named by the parameters that differ).{v_note} {_jam_note(pks)}."
             + tail, {"series": _ser_json(s)})

    # ---- Fig. 3B: φ(P) at several N_cycle (method III, φ after each cycle)
    cyc = cycle_series([pk for pk in data.figure("3B") if pk.params.get("method") == "III"])
    if want("3B"):
        if not cyc:
            skipped.append({"name": "fig3B", "reason": "no method III run with phi after every cycle (blocks fig3B*)"})
        else:
            curves: dict[int, list[Point]] = {}
            for info in cyc.values():
                for p in info["points"]:
                    if info["pressure"] is not None:
                        curves.setdefault(int(p.x), []).append(Point(info["pressure"], p.mean, p.std, p.n, p.n_runs,
                                                                     p.n_jammed))
            ns = sorted(curves)
            pick = sorted({ns[0], ns[len(ns) // 2], ns[-1]} | ({5} & set(ns)))
            ser = {(("N_cycle", n),): sorted(curves[n], key=lambda p: p.x) for n in pick}
            fig, (a,) = plots.new_figure()
            _draw(a, ser)
            a.set_ylabel(ql)
            a.set_xlabel(r"$P_a$")
            pks = data.figure("3B")
            emit(fig, "fig3B", f"Fig. 3B: method III, {ql.strip('$')} against P_a after N_cycle = "
                 + ", ".join(map(str, pick)) + f" cycles (φ after every cycle of the same runs; mean ± std over seeds). "
                 f"{_jam_note(pks)}." + tail, {"series": _ser_json(ser)})

    # ---- Fig. 4: φ(N_cycle) per P with fits; α, β against P
    if want("4"):
        cyc4 = cycle_series([pk for pk in data.figure("4") + data.figure("3B") if pk.params.get("method") == "III"])
        if not cyc4:
            skipped.append({"name": "fig4", "reason": "no method III run with phi after every cycle"})
        else:
            fig, (a, b) = plots.new_figure(2, 1, height=4.8)
            fits = []
            from jamanalysis.plots import COLORS

            for i, (key, info) in enumerate(sorted(cyc4.items(), key=lambda kv: kv[1]["pressure"] or 0)):
                pts = [p for p in info["points"] if p.mean is not None]
                n = np.array([p.x for p in pts])
                m = np.array([p.mean for p in pts])
                s = np.array([p.std or 0.0 for p in pts])
                a.errorbar(n, m, yerr=s, color=COLORS[i % 7], marker="o", ms=3, ls="none", mfc="white",
                           label=f"P = {fmt(info['pressure'], '{:.3g}')}")
                row = {"series": series_name(key), "pressure": info["pressure"], "alpha": None, "beta": None,
                       "error": None}
                try:
                    from jamanalysis.fits import fit

                    res = fit(n, m, "kww")
                    nn = np.geomspace(n.min(), n.max(), 100)
                    a.plot(nn, res.curve(nn), color=COLORS[i % 7], lw=0.8)
                    row["alpha"] = res.value("alpha")
                    row["beta"] = res.value("beta")
                    row["alpha_stderr"] = res.stderr("alpha")
                    row["beta_stderr"] = res.stderr("beta")
                except InputError as e:  # a fit that cannot be made is reported, not fatal
                    row["error"] = e.message
                except ModuleNotFoundError:
                    row["error"] = "lmfit is not installed (pip install 'jamanalysis[fit]')"
                fits.append(row)
            a.set_xscale("log")
            a.set_xlabel(r"$N_{cycle}$")
            a.set_ylabel(ql)
            a.legend(fontsize="x-small")
            ok = [r for r in fits if r["alpha"] is not None and r["pressure"]]
            if ok:
                b.plot([r["pressure"] for r in ok], [r["alpha"] for r in ok], "o-", label="α", mfc="white")
                b.plot([r["pressure"] for r in ok], [r["beta"] for r in ok], "s-", label="β", mfc="white")
                b.set_xscale("log")
                b.legend(fontsize="x-small")
            b.set_xlabel(r"$P_a$")
            b.set_ylabel("KWW α, β")
            emit(fig, "fig4", f"Fig. 4: method III, {ql.strip('$')} against N_cycle per P_a (mean ± std over seeds) "
                 "with KWW fits (lines; jamanalysis.fits), and the fit parameters α, β against P_a (the paper's inset, "
                 "here the lower panel)." + tail, {"fits": fits})

    # ---- Fig. 5: initial kinetic pressure; inset φ vs P_i^kinetic at the lowest P
    if want("5"):
        pks = [pk for pk in data.figure("5") if pk.params.get("method") == "I"]
        if not pks:
            skipped.append({"name": "fig5", "reason": "no complete run of blocks fig5*"})
        else:
            fig, (a, b, c) = plots.new_figure(3, 1, height=6.6)
            s = series(pks, "pressure", quantity)
            _draw(a, s)
            _draw(b, series(pks, "pressure", "Z"))
            pmin = min(pk.params["pressure"] for pk in pks)
            low = [pk for pk in pks if math.isclose(pk.params["pressure"], pmin, rel_tol=1e-9)]
            _draw(c, series(low, "kinetic", quantity), xlog=False)
            a.set_ylabel(ql)
            b.set_ylabel("Z")
            for x in (a, b):
                x.set_xlabel(r"$P_a$")
            c.set_xlabel(r"$P_i^{kinetic}$")
            c.set_ylabel(ql + f" at P = {pmin:.3g}")
            emit(fig, "fig5", f"Fig. 5: method I with initial kinetic pressure P_i^kinetic: (A) {ql.strip('$')} and "
                 f"(B) Z against P_a; (C, the paper's inset) {ql.strip('$')} against P_i^kinetic at the lowest pressure "
                 f"run, P = {pmin:.3g}. {_jam_note(pks)}." + tail, {"series": _ser_json(s)})

    # ---- Fig. 6: φ(μ)
    if want("6"):
        pks = [pk for pk in data.figure("6") if pk.params.get("method") == "I"]
        if not pks:
            skipped.append({"name": "fig6", "reason": "no complete run of blocks fig6*"})
        else:
            fig, (a,) = plots.new_figure()
            s = series(pks, "mu", quantity)
            _draw(a, s, xlog=False)
            a.set_xlabel(r"$\mu_s$")
            a.set_ylabel(ql)
            emit(fig, "fig6", f"Fig. 6: {ql.strip('$')} against the friction coefficient μ_s per pressure and initial "
                 f"kinetic pressure (method I). {_jam_note(pks)}." + tail, {"series": _ser_json(s)})

    # ---- Fig. 7: drag
    if want("7"):
        pks = [pk for pk in data.figure("7") if pk.params.get("method") == "I"]
        if not pks:
            skipped.append({"name": "fig7", "reason": "no complete run of blocks fig7*"})
        else:
            hot = [pk for pk in pks if pk.params.get("kinetic")]
            rest = [pk for pk in pks if not pk.params.get("kinetic")]
            fig, (a, b) = plots.new_figure(2, 1, height=4.8)
            s = series(hot, "pressure", quantity)
            _draw(a, s)
            _draw(b, series(rest, "pressure", quantity))
            a.set_ylabel(ql)
            b.set_ylabel(ql)
            b.set_xlabel(r"$P_a$")
            kin = sorted({pk.params.get("kinetic") for pk in hot})
            emit(fig, "fig7", f"Fig. 7: {ql.strip('$')} against P_a for cell drags f_drag (method I) with "
                 f"P_i^kinetic = {', '.join(fmt(k, '{:.3g}') for k in kin) or '–'} (top) and from rest (bottom, the "
                 f"paper's inset). {_jam_note(pks)}." + tail, {"series": _ser_json(s)})

    # ---- Fig. 8: mobilization and φ(f_slide)
    if want("8"):
        pks = [pk for pk in data.figure("8") if pk.params.get("method") == "I"]
        if not pks:
            skipped.append({"name": "fig8", "reason": "no complete run of blocks fig8*"})
        else:
            fig, (a, b, c) = plots.new_figure(3, 1, height=7.0)
            payload = {"histograms": {}}
            for ax, hot in ((a, False), (b, True)):
                sel = [pk for pk in pks if bool(pk.params.get("kinetic")) == hot]
                hists = {}
                for p in sorted({pk.params["pressure"] for pk in sel}, reverse=True):
                    hs = [pk.record.get("mobilization") for pk in sel
                          if math.isclose(pk.params["pressure"], p, rel_tol=1e-9) and pk.record
                          and pk.record.get("mobilization") and pk.record["mobilization"].get("p")]
                    hs = [h for h in hs if list(h["edges"]) == list(hs[0]["edges"])] if hs else []
                    if hs:
                        kin = sel[0].params.get("kinetic")
                        hists[f"P = {p:.3g}, " + (f"P_i^kin = {kin:.3g}" if hot else "from rest")] = (
                            hs[0]["edges"], mean_histogram([h["p"] for h in hs]))
                if hists:
                    plots.mobilization_distribution(hists, logy=True, ax=ax)
                payload["histograms"]["kinetic" if hot else "rest"] = {k: {"edges": list(v[0]), "p": list(v[1])}
                                                                       for k, v in hists.items()}
            s = series(pks, "pressure", quantity)
            fs = series(pks, "pressure", "f_slide")
            from jamanalysis.plots import COLORS, MARKERS

            for i, (k, v) in enumerate(s.items()):
                f = fs.get(k, [])
                xs = [q.mean for q in f]
                ok = [j for j, (p, x) in enumerate(zip(v, xs)) if p.mean is not None and x is not None]
                if ok:
                    c.errorbar([xs[j] for j in ok], [v[j].mean for j in ok], yerr=[v[j].std or 0 for j in ok],
                               xerr=[f[j].std or 0 for j in ok], ls="none", marker=MARKERS[i % len(MARKERS)],
                               color=COLORS[i % 7], mfc="white", label=series_name(k))
            c.set_xlabel(r"$f_{slide}$")
            c.set_ylabel(ql)
            if s:
                c.legend(fontsize="x-small")
            emit(fig, "fig8", "Fig. 8: probability per bin of the mobilization ξ = F_s/μ_s F_n (sums to 1; shaded: "
                 "the f_slide band ξ ≥ 0.99) at each pressure from rest (A) and with initial kinetic pressure (B), "
                 f"mean over seeds; (C) {ql.strip('$')} against f_slide, one point per pressure (mean ± std). "
                 f"{_jam_note(pks)}." + tail, payload)
    return figs, skipped
