"""The paper page: ``report.html`` of ``jamanalyze paper`` (claims table, Figs. 2–8, tables)."""

from __future__ import annotations

from jamanalysis.report.html import _CHECK_SCRIPT, _CSS, _e, _table, figures_html

__all__ = ["render_paper_html", "claim_reason"]

_VERDICT_CSS = """
.v-holds{color:#0b6e2e;font-weight:600}.v-fails{color:#a01b00;font-weight:600}.v-inconclusive{color:#7a6400}
td.claim{white-space:normal;text-align:left;min-width:16em}td.reason{white-space:normal;text-align:left;
font-size:.95em;color:#444;min-width:20em}
"""


def claim_reason(c: dict) -> str:
    """A claim's reason in one line (its evidence's ``reason``, or its series' reasons)."""
    ev = c.get("evidence") or {}
    if ev.get("reason"):
        return str(ev["reason"])
    rs = ev.get("reasons")
    if isinstance(rs, dict):
        return "; ".join(f"{k}: {v}" for k, v in rs.items())
    if isinstance(rs, list):
        return "; ".join(str(r) for r in rs)
    return ""


def render_paper_html(data: dict) -> str:
    """The page of a paper sweep's ``paper.json`` data."""
    h = ['<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
         '<meta name="viewport" content="width=device-width, initial-scale=1">',
         f"<title>{_e(data['title'])}</title><style>{_CSS}{_VERDICT_CSS}</style>",
         f"<script>{_CHECK_SCRIPT}</script></head><body>",
         f"<h1>{_e(data['title'])}</h1>",
         f'<p class="note">{_e(data["generator"])} {_e(data["version"])}. {_e(data["scale_note"])} '
         f'Rattler rule: <b>{_e(data["rattlers"])}</b> (φ and Z exclude its rattlers). Numbers: '
         '<a href="claims.json">claims.json</a>, <a href="paper.json">paper.json</a>, '
         '<a href="ensemble.csv">ensemble.csv</a>, <a href="results.csv">results.csv</a>.</p>']
    counts = data["counts"]
    h.append(f'<p>{counts["complete"]} of {counts["runs"]} runs complete, {counts["jammed"]} of them met the '
             f'jammed criterion'
             + (f'; <span class="warn">{counts["failed"]} failed</span>' if counts["failed"] else "")
             + (f'; {counts.get("running", 0)} running' if counts.get("running") else "")
             + (f'; {counts.get("interrupted", 0)} interrupted' if counts.get("interrupted") else "")
             + (f'; {counts["pending"]} not run yet' if counts["pending"] else "")
             + (" (rerun the command to continue)" if counts["pending"] or counts.get("interrupted") else "")
             + ".</p>")
    for w in data.get("warnings", []):
        h.append(f'<p class="warn">{_e(w)}</p>')
    h.append("<h2>Claims</h2>")
    h.append('<p class="note">Each verdict is computed from the runs by the stated rule (σ: standard deviation '
             'over seeds, the paper\'s error bar). <i>inconclusive</i> means the runs cannot decide it at this '
             'scale; the reason says why. φ is without the rattlers of the rule named above; the column '
             '<i>on φ_all</i> applies the same rule to φ over every particle.</p>')
    h.append('<div class="scroll"><table><thead><tr><th class="l">id</th><th class="l">figure</th>'
             '<th class="l">claim</th><th class="l">verdict</th><th class="l">why</th>'
             '<th class="l">on φ_all</th><th class="l">rule</th>'
             "</tr></thead><tbody>")
    for c in data["claims"]:
        h.append(f'<tr id="claim-{_e(c["id"])}"><td class="l"><code>{_e(c["id"])}</code></td>'
                 f'<td class="l">{_e(c["figure"])}</td><td class="claim">{_e(c["claim"])}</td>'
                 f'<td class="l v-{_e(c["verdict"])}">{_e(c["verdict"])}</td>'
                 f'<td class="reason">{_e(claim_reason(c))}</td>'
                 f'<td class="l v-{_e(c.get("verdict_phi_all", ""))}" title="{_e(c.get("reason_phi_all", ""))}">'
                 f'{_e(c.get("verdict_phi_all", "–"))}</td><td class="reason">{_e(c["rule"])}</td></tr>')
    h.append("</tbody></table></div>")
    tally = {v: sum(1 for c in data["claims"] if c["verdict"] == v) for v in ("holds", "fails", "inconclusive")}
    h.append(f'<p class="note">{tally["holds"]} hold, {tally["fails"]} fail, {tally["inconclusive"]} inconclusive.</p>')
    h.append("<h2>Figures</h2>")
    h.extend(figures_html(data["figures"], data["skipped_figures"], named=False))
    h.append("<h2>Runs by figure</h2>")
    h.append(_table(data["blocks"], ["block", "runs", "complete", "jammed"], ["block", "runs", "complete", "jammed"],
                    left=("block",)))
    h.append("<h2>Packings</h2>")
    h.append(_table(data["packings"], data["packing_columns"]))
    h.append("</body></html>\n")
    return "".join(h)
