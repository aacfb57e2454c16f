"""``report.html``: one page per run, readable offline from the run directory.

For each iteration: the instruction (and feedback), the prompt, the reward
code, the validation verdict, the success-vs-steps plot, the rollout video,
the per-seed results and — from the second iteration on — a diff of the
reward code against the previous iteration. Images and videos are referenced
by paths relative to the run directory, so the directory can be moved or
served as a whole.

A small inline script records whether every plot and video loaded in
``<html data-media-ok=...>`` (used by the browser test; harmless otherwise).
"""

from __future__ import annotations

import difflib
import html
import json
from pathlib import Path
from typing import Any

from t2r_core.evaluation import aggregate, read_curve
from t2r_core.runs import Run, atomic_write_text

__all__ = ["write_report", "render_report", "code_diff_html"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1d232a;background:#f6f7f9}
main{max-width:1080px;margin:0 auto;padding:24px}
h1{font-size:1.45rem;margin:0 0 4px} h2{font-size:1.2rem;margin:28px 0 8px;border-bottom:1px solid #d0d5db}
h3{font-size:1rem;margin:18px 0 6px}
.meta{color:#5a6572;font-size:.9rem} .card{background:#fff;border:1px solid #dde1e6;border-radius:8px;padding:14px 18px;
margin:12px 0}
.state{display:inline-block;padding:1px 8px;border-radius:10px;font-size:.8rem;font-weight:600}
.done{background:#d8f5dd;color:#1a6b2b}.failed{background:#fddede;color:#9b1c1c}.running,.interrupted,.pending
{background:#fff1c9;color:#7a5300}.skipped{background:#e8eaed;color:#4a525b}
pre{background:#0f1720;color:#e6edf3;padding:12px;border-radius:6px;overflow-x:auto;font-size:.82rem;line-height:1.35}
pre.light{background:#f3f4f6;color:#1d232a}
table{border-collapse:collapse;font-size:.9rem} td,th{border:1px solid #dde1e6;padding:4px 10px;text-align:left}
.big{font-size:2rem;font-weight:700} .media{display:flex;gap:18px;flex-wrap:wrap;align-items:flex-start}
.media img,.media video{max-width:520px;width:100%;border:1px solid #dde1e6;border-radius:6px;background:#fff}
.diff .add{background:#e6ffec;color:#116329}.diff .del{background:#ffebe9;color:#82071e}.diff .hunk{color:#0550ae}
.diff pre{background:#fff;color:#1d232a;border:1px solid #dde1e6}
.err{color:#9b1c1c;font-weight:600}
"""

_CHECK_JS = """
(function(){
  function check(){
    var imgs=[].slice.call(document.querySelectorAll('img.t2r-media'));
    var vids=[].slice.call(document.querySelectorAll('video.t2r-media'));
    var okI=imgs.every(function(i){return i.complete&&i.naturalWidth>0});
    var okV=vids.every(function(v){return v.readyState>=2});
    var r=document.documentElement;
    r.setAttribute('data-images', imgs.length+':'+imgs.filter(function(i){return i.naturalWidth>0}).length);
    r.setAttribute('data-videos', vids.length+':'+vids.filter(function(v){return v.readyState>=2}).length);
    r.setAttribute('data-media-ok', (okI&&okV)?'true':'false');
  }
  document.querySelectorAll('video.t2r-media').forEach(function(v){
    v.addEventListener('loadeddata',check);v.addEventListener('error',check);});
  document.querySelectorAll('img.t2r-media').forEach(function(i){
    i.addEventListener('load',check);i.addEventListener('error',check);});
  window.addEventListener('load',check); check();
})();
"""


def _e(x: Any) -> str:
    return html.escape("" if x is None else str(x))


def _pct(x: Any) -> str:
    return "n/a" if x is None else f"{float(x):.1%}"


def _read(p: Path) -> str | None:
    try:
        return p.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def code_diff_html(old: str, new: str, *, old_name: str, new_name: str) -> str:
    """A coloured unified diff (difflib) of two reward programs."""
    lines = difflib.unified_diff(old.splitlines(), new.splitlines(), fromfile=old_name, tofile=new_name, lineterm="")
    out = []
    for line in lines:
        cls = ""
        if line.startswith("+") and not line.startswith("+++"):
            cls = "add"
        elif line.startswith("-") and not line.startswith("---"):
            cls = "del"
        elif line.startswith("@@"):
            cls = "hunk"
        out.append(f'<span class="{cls}">{_e(line)}</span>' if cls else _e(line))
    if not out:
        return "<p>The reward code is unchanged.</p>"
    return '<div class="diff"><pre>' + "\n".join(out) + "</pre></div>"


def _state(s: str | None) -> str:
    s = s or "pending"
    return f'<span class="state {_e(s)}">{_e(s)}</span>'


def _iteration_html(run: Run, it: dict[str, Any], prev: dict[str, Any] | None) -> str:
    n = it["n"]
    d = run.iter_dir(n)
    rel = f"iter-{n}"
    st = it["stages"]
    ev = st.get("evaluate", {})
    parts = [f'<h2 id="iter-{n}">Iteration {n}</h2>']
    parts.append('<div class="card">')
    parts.append(f"<p><b>Instruction:</b> {_e(it.get('instruction'))}</p>")
    if it.get("feedback"):
        parts.append(f"<p><b>Feedback:</b> {_e(it['feedback'])}</p>")
    parts.append(f"<p><b>Reward from:</b> {_e(it.get('reward_source'))}"
                 + (f" — {_e(st['generate'].get('note'))}" if st.get("generate", {}).get("note") else "") + "</p>")
    parts.append("<p>" + " ".join(f"{_e(k)} {_state(v.get('state'))}" for k, v in st.items()) + "</p>")
    if ev.get("success_rate") is not None:
        sd = ev.get("success_std")
        seeds = ev.get("seeds") or {}
        parts.append(
            f'<p>Success rate of the final policy: <span class="big">{_pct(ev["success_rate"])}</span>'
            + (f" ± {_pct(sd)} over {len(seeds)} seeds" if len(seeds) > 1 else "")
            + (f" ({_e(ev['episodes'])} episodes per seed, the task's success criterion)" if ev.get("episodes")
               else "")
            + "</p>"
        )
    parts.append("</div>")

    # media: plot + video
    media = []
    if (d / "success.png").exists():
        media.append(f'<figure><img class="t2r-media" src="{rel}/success.png" alt="success rate vs steps">'
                     "<figcaption>success rate vs environment steps (task's own criterion)</figcaption></figure>")
    video = ev.get("video")
    for e in reversed(it.get("evaluations", [])):
        video = video or e.get("video")
    if video and (run.path / video).exists():
        media.append(f'<figure><video class="t2r-media" src="{_e(video)}" controls muted loop playsinline '
                     f'preload="auto"></video><figcaption>rollout of the final policy</figcaption></figure>')
    elif ev.get("video_error"):
        media.append(f"<p class='err'>No video: {_e(ev['video_error'])}</p>")
    if media:
        parts.append('<h3>Learning curve and rollout</h3><div class="media">' + "".join(media) + "</div>")
    during = sorted(d.glob("seed-*/videos/step-*.mp4"))
    if during:
        items = []
        for v in during:
            steps = int(v.stem.split("-")[1])
            items.append(f'<figure><video class="t2r-media" src="{_e(v.relative_to(run.path))}" controls muted '
                         f'playsinline preload="auto"></video><figcaption>{_e(v.parent.parent.name)}, '
                         f"step {steps}</figcaption></figure>")
        parts.append("<details><summary><b>Videos during training</b> "
                     f"({len(during)})</summary><div class='media'>{''.join(items)}</div></details>")

    # per seed
    seeds = it.get("seeds") or {}
    if seeds:
        rows = "".join(
            f"<tr><td>{_e(s)}</td><td>{_state(r.get('state'))}</td><td>{_e(r.get('steps'))}</td>"
            f"<td>{_pct(r.get('success_rate'))}</td><td>{_e(r.get('wall_time_s', ''))}</td></tr>"
            for s, r in sorted(seeds.items(), key=lambda kv: int(kv[0]))
        )
        parts.append("<h3>Seeds</h3><table><tr><th>seed</th><th>state</th><th>steps</th><th>success</th>"
                     f"<th>wall s</th></tr>{rows}</table>")
    curves = [read_curve(p) for p in sorted(d.glob("seed-*/curves.csv"))]
    rows_agg = aggregate([c for c in curves if c])
    if rows_agg:
        body = "".join(
            f"<tr><td>{int(r['steps'])}</td><td>{_pct(r['success_rate'])}"
            + (f" ± {_pct(r['success_rate_std'])}" if r["n"] > 1 else "")
            + f"</td><td>{r['mean_reward_return']:.2f}</td><td>{r['mean_env_return']:.2f}</td><td>{int(r['n'])}</td></tr>"
            for r in rows_agg
        )
        parts.append("<details><summary><b>Evaluation points</b> (mean over seeds)</summary><table><tr><th>steps</th>"
                     "<th>success</th><th>return (generated reward)</th><th>return (env reward)</th><th>seeds</th>"
                     f"</tr>{body}</table></details>")
    for e in it.get("evaluations", []):
        parts.append(f"<p>Re-evaluation at {_e(e.get('at'))}: {_pct(e.get('success_rate'))} over "
                     f"{_e(e.get('episodes'))} episodes per seed.</p>")

    from t2r_core.feedback import refinement_html  # what was seen, candidates, per-term statistics

    parts.append(refinement_html(run, it))

    # reward, validation, prompt
    code = _read(d / "reward.py")
    if code is not None:
        parts.append(f"<h3>Reward code</h3><pre>{_e(code)}</pre>")
    val = _read(d / "validation.json")
    if val is not None:
        try:
            v = json.loads(val)
            verdict = "valid" if v.get("valid") else f"invalid: [{v.get('error_type')}] {v.get('message')}"
            parts.append(f"<h3>Validation</h3><p>{_e(verdict)}</p>"
                         f"<details><summary>details</summary><pre class='light'>{_e(json.dumps(v, indent=2))}</pre>"
                         "</details>")
        except json.JSONDecodeError:
            parts.append(f"<h3>Validation</h3><pre class='light'>{_e(val)}</pre>")
    prompt = _read(d / "prompt.md")
    if prompt is not None:
        parts.append(f"<details><summary><b>Prompt</b> ({len(prompt)} characters)</summary>"
                     f"<pre class='light'>{_e(prompt)}</pre></details>")
    reply = _read(d / "reply.md")
    if reply is not None:
        parts.append(f"<details><summary><b>LLM reply</b></summary><pre class='light'>{_e(reply)}</pre></details>")
    if prev is not None:
        old = _read(run.iter_dir(prev["n"]) / "reward.py")
        if old is not None and code is not None:
            parts.append(f"<h3>Reward diff: iteration {prev['n']} → {n}</h3>")
            parts.append(code_diff_html(old, code, old_name=f"iter-{prev['n']}/reward.py", new_name=f"{rel}/reward.py"))
    for stage, rec in st.items():
        if rec.get("state") == "failed" and rec.get("error"):
            err = rec["error"]
            parts.append(f"<p class='err'>{_e(stage)} failed: {_e(err.get('message'))}</p>")
            if err.get("traceback"):
                parts.append(f"<pre class='light'>{_e(err['traceback'])}</pre>")
    return "\n".join(parts)


def render_report(run: Run) -> str:
    """The report of ``run`` as an HTML string."""
    data = run.data
    tr = data.get("training", {})
    its = run.iterations
    head = [
        f"<h1>text2reward — {_e(data.get('task'))}</h1>",
        f"<p class='meta'>run {_e(run.id)} · {_state(data.get('state'))} · created {_e(data.get('created'))} · "
        f"trainer {_e(tr.get('trainer'))} · {_e(tr.get('total_steps'))} steps × seeds {_e(tr.get('seeds'))}"
        + (f" · LLM {_e(data.get('llm'))}" if data.get("llm") else "")
        + "</p>",
    ]
    if data.get("error"):
        err = data["error"]
        head.append(f"<div class='card err'>Run stopped: {_e(err.get('message'))}"
                    + (f" (error type {_e(err.get('error_type'))})" if err.get("error_type") else "") + "</div>")
    if len(its) > 1:
        head.append("<p>Iterations: " + " · ".join(f"<a href='#iter-{i['n']}'>{i['n']}</a>" for i in its) + "</p>")
    body = []
    prev = None
    for it in its:
        body.append(_iteration_html(run, it, prev))
        prev = it
    hp = tr.get("hyperparams")
    if hp:
        body.append("<h2>Hyper-parameters</h2><pre class='light'>" + _e(json.dumps(hp, indent=2)) + "</pre>")
    return (
        "<!DOCTYPE html>\n<html lang='en' data-media-ok='pending'><head><meta charset='utf-8'>"
        f"<title>t2r {_e(run.id)}</title><meta name='viewport' content='width=device-width,initial-scale=1'>"
        f"<style>{_CSS}</style></head><body><main>\n" + "\n".join(head) + "\n" + "\n".join(body)
        + f"\n</main><script>{_CHECK_JS}</script></body></html>\n"
    )


def write_report(run: Run) -> Path:
    """Write ``report.html`` in the run directory (atomically) and return its path."""
    path = run.path / "report.html"
    atomic_write_text(path, render_report(run))
    return path
