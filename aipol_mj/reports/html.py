"""index.html: the report of a reproduction as one page, readable offline.

The page holds its own CSS and no script; figures and videos are referenced relative to the
output folder (``<img src="mountain_car_friction.png">``, ``<video src="videos/pendulum.mp4">``),
so the folder can be moved or zipped whole. It shows the same `ReportContent` as results.md:
a summary of the verdicts, the claims table with a verdict per row, the figures with their
captions, the videos, and the runs and timings.
"""

from __future__ import annotations

import html
from pathlib import Path

from aipol_mj.reports.claims import VERDICT_MEANINGS, VERDICTS
from aipol_mj.reports.results import ReportContent, split_claims

_CSS = """
:root { --ink: #1f2328; --muted: #59636e; --line: #d1d9e0; --paper: #ffffff; --tint: #f6f8fa;
  --good: #1a7f37; --part: #9a6700; --bad: #cf222e; --qual: #0969da; --none: #6e7781; }
* { box-sizing: border-box; }
body { margin: 0; background: var(--tint); color: var(--ink);
  font: 15px/1.5 -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1180px; margin: 0 auto; padding: 28px 24px 60px; }
h1 { font-size: 26px; margin: 0 0 6px; }
h2 { font-size: 19px; margin: 36px 0 12px; padding-bottom: 6px;
  border-bottom: 1px solid var(--line); }
p.note { color: var(--muted); max-width: 900px; }
.facts { display: flex; flex-wrap: wrap; gap: 8px 24px; color: var(--muted); margin: 6px 0 18px; }
.facts b { color: var(--ink); font-weight: 600; }
.cards { display: flex; flex-wrap: wrap; gap: 12px; margin: 16px 0; }
.card { background: var(--paper); border: 1px solid var(--line); border-radius: 8px;
  padding: 10px 16px; min-width: 140px; }
.card .n { font-size: 26px; font-weight: 700; }
.card .v { font-size: 13px; color: var(--muted); }
table { border-collapse: collapse; width: 100%; background: var(--paper);
  border: 1px solid var(--line); border-radius: 8px; overflow: hidden; font-size: 14px; }
th, td { text-align: left; vertical-align: top; padding: 8px 10px;
  border-bottom: 1px solid var(--line); }
th { background: var(--tint); font-weight: 600; }
tr:last-child td { border-bottom: none; }
td.exp { color: var(--muted); white-space: nowrap; font-size: 13px; }
.badge { display: inline-block; padding: 1px 9px; border-radius: 999px; font-size: 12px;
  font-weight: 600; white-space: nowrap; color: #fff; }
.reproduced { background: var(--good); } .partly { background: var(--part); }
.not-reproduced { background: var(--bad); } .qualitative { background: var(--qual); }
.not-measured, .not-tested { background: var(--none); }
.n.reproduced, .n.partly, .n.not-reproduced, .n.qualitative, .n.not-measured,
.n.not-tested { background: none; }
.n.reproduced { color: var(--good); } .n.partly { color: var(--part); }
.n.not-reproduced { color: var(--bad); } .n.qualitative { color: var(--qual); }
.n.not-measured, .n.not-tested { color: var(--none); }
dl.legend { display: grid; grid-template-columns: max-content 1fr; gap: 4px 12px;
  font-size: 13px; color: var(--muted); margin: 12px 0; }
figure { margin: 0 0 20px; background: var(--paper); border: 1px solid var(--line);
  border-radius: 8px; padding: 14px; }
figure img { display: block; max-width: 100%; max-height: 620px; height: auto;
  margin: 0 auto; }
figcaption { color: var(--muted); font-size: 13px; margin-top: 8px; }
.videos { display: grid; grid-template-columns: repeat(auto-fill, minmax(320px, 1fr)); gap: 16px; }
.videos figure { margin: 0; }
video { width: 100%; border-radius: 4px; background: #000; }
ul { padding-left: 20px; } code { font-size: 13px; }
footer { margin-top: 40px; color: var(--muted); font-size: 12px; }
"""


def _badge(verdict: str) -> str:
    return f'<span class="badge {verdict.replace(" ", "-")}">{html.escape(verdict)}</span>'


def _claims_table(claims) -> list[str]:
    """The rows of a claims table, with a verdict badge per row."""
    e = html.escape
    parts = [
        "<table><thead><tr><th>experiment</th><th>claim</th><th>paper</th>"
        "<th>measured here</th><th>verdict</th></tr></thead><tbody>"
    ]
    for claim in claims:
        parts.append(
            f'<tr><td class="exp">{e(claim.experiment)}</td><td>{e(claim.claim)}</td>'
            f"<td>{e(claim.paper)}</td><td>{e(claim.measured)}</td>"
            f"<td>{_badge(claim.verdict)}</td></tr>"
        )
    parts.append("</tbody></table>")
    return parts


def report_html(content: ReportContent) -> str:
    """The page of ``content``, as text."""
    paper, beyond = split_claims(content.claims)
    parts = _summary(content, paper)
    if beyond:
        parts.append('<h2 id="beyond">Beyond the paper</h2>')
        parts.append('<p class="note">This package\'s own claims (its defaults, its controls), '
                     "which the paper does not make.</p>")
        parts += _claims_table(beyond)
    parts += _figures(content) + _videos(content) + _runs(content)
    for title, key, lines, code in (("Failed runs", "failed", content.failed, True),
                                    ("Warnings", "warnings", content.warnings, False)):
        if lines:
            parts.append(f'<h2 id="{key}">{title}</h2><ul>')
            parts += [f"<li><code>{html.escape(line)}</code></li>" if code
                      else f"<li>{html.escape(line)}</li>" for line in lines]
            parts.append("</ul>")
    parts.append(
        "<footer>Written by <code>aipol-mj reproduce</code>; the same content as "
        '<a href="results.md">results.md</a>. Data: the CSV tables beside this page and '
        "<code>results.sqlite</code>.</footer></main></body></html>"
    )
    return "\n".join(parts) + "\n"


def _summary(content: ReportContent, paper) -> list[str]:
    """The head of the page: its title, facts, verdict counts, note and the paper's claims."""
    e = html.escape
    counts = {v: sum(c.verdict == v for c in paper) for v in VERDICTS}
    return [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{e(content.title)}</title>",
        f"<style>{_CSS}</style></head><body><main>",
        f"<h1>{e(content.title)}</h1>",
        '<div class="facts">'
        + "".join(f"<span>{e(key)}: <b>{e(value)}</b></span>" for key, value in content.facts)
        + "</div>",
        '<div class="cards">'
        + "".join(
            f'<div class="card"><div class="n {v.replace(" ", "-")}">{counts[v]}</div>'
            f'<div class="v">{e(v)}</div></div>'
            for v in VERDICTS
            if counts[v]
        )
        + "</div>",
        f'<p class="note">{e(content.note)}</p>',
        '<h2 id="claims">The paper\'s claims</h2>',
        *_claims_table(paper),
        '<dl class="legend">'
        + "".join(
            f"<dt>{_badge(v)}</dt><dd>{e(meaning)}</dd>" for v, meaning in VERDICT_MEANINGS.items()
        )
        + "</dl>",
    ]


def _figures(content: ReportContent) -> list[str]:
    e = html.escape
    if not content.figures:
        return []
    return ['<h2 id="figures">Figures</h2>'] + [
        f'<figure><img src="{e(name)}" alt="{e(Path(name).stem)}" loading="lazy">'
        f"<figcaption>{e(caption)}</figcaption></figure>"
        for name, caption in content.figures
    ]


def _videos(content: ReportContent) -> list[str]:
    e = html.escape
    if not content.videos:
        return []
    parts = ['<h2 id="videos">Videos</h2><div class="videos">']
    for video in content.videos:
        webm = Path(video).with_suffix(".webm").as_posix()
        player = (  # H.264 first; the WebM (VP9) for browsers without that codec
            '<video controls loop muted preload="metadata">'
            f'<source src="{e(video)}" type="video/mp4">'
            f'<source src="{e(webm)}" type="video/webm">'
            if webm in content.webm
            else f'<video controls loop muted preload="metadata" src="{e(video)}">'
        )
        parts.append(
            f"<figure>{player}"
            f'<a href="{e(video)}">{e(video)}</a></video>'
            f"<figcaption>{e(Path(video).stem)}: one episode of a model-based AIPoL agent "
            "(<code>" + e(video) + "</code>)</figcaption></figure>"
        )
    parts.append("</div>")
    return parts


def _runs(content: ReportContent) -> list[str]:
    """The runs and timings table, then the timing lines."""
    e = html.escape
    parts = [
        '<h2 id="runs">Runs and timings</h2>',
        "<table><thead><tr><th>experiment</th><th>runs finished</th><th>runs failed</th>"
        "<th>mean wall time per run</th><th>mean CPU time per run</th></tr></thead><tbody>",
    ]
    for name, done, failed, mean, cpu in content.runs:
        parts.append(
            f"<tr><td>{e(name)}</td><td>{done}</td><td>{failed}</td><td>{mean}</td>"
            f"<td>{cpu}</td></tr>"
        )
    parts.append("</tbody></table>")
    parts.append("<ul>" + "".join(f"<li>{e(line)}</li>" for line in content.timings) + "</ul>")
    return parts
