"""One self-contained HTML page: the CSS, the plain-JavaScript filters and helpers every slopeland page shares.

Pages (verify's ``report.html``, ``campaign.html``, ``paper.html``, ``compare.html``) carry everything inline:
CSS, script and images (PNG as ``data:`` URIs), so a page copied anywhere shows the same. No external asset.

Filters: an element with ``class="filterable"`` is shown when it matches every filter it has attributes for:
``data-sev`` (severity select), ``data-req`` (requirement text box, substring), ``data-tags`` (space-separated
scenario tags, tag select), ``data-statuses`` (space-separated statuses, the verdict checkboxes) and
``data-gating="1"`` (gating-only box). In a ``table.matrix`` the cells carry ``data-status`` and
``data-gating``; a row or scenario column without a matching cell is hidden and non-matching cells are dimmed.
An element with ``data-scn="<column>"`` (a scenario's row in the keys table, its section) is shown exactly when
that matrix column is, so every filter leaves the same scenarios in every section.
A summary row's failing scenarios (``span.fs``: tags, status, margin, worst-first rank, its "why") follow the
tag filter and the verdict boxes, and the row's count, worst margin and worst case are redone over those left (a
row left with none is hidden); a heading's ``span.count[data-of=TABLE]`` counts the rows of that table left
shown. Opening a ``#link`` opens the collapsed ``<details>`` around its target and lands it below the sticky
filter bar (``scroll-margin-top``, the bar's height). The filter state lives in the fragment,
``#filter:sev=must&tag=sensing&st=FAIL,ERR&gating=1`` (written as the filters change, read on load and on a
fragment change): a filtered view is a link to share. Status colours, classes and filter boxes come from
:data:`~slopeland.verification.reports.model.STATUSES`.
"""

from __future__ import annotations

import base64
from collections.abc import Iterable, Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

from .model import STATUSES

__all__ = ["data_uri", "details", "filter_bar", "image", "kv_table", "page", "value_html"]

_CSS = """
*{box-sizing:border-box}
body{font:14px/1.45 system-ui,sans-serif;margin:0 auto;padding:12px 20px 40px;max-width:1400px;color:#222}
h1{font-size:22px;margin:4px 0 6px}h2{font-size:18px;margin:22px 0 6px;border-bottom:1px solid #ddd}
h3{font-size:15px;margin:14px 0 4px}
table{border-collapse:collapse;margin:4px 0 10px}
th,td{border:1px solid #d4d4d4;padding:2px 6px;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
code,pre{background:#f4f4f4;padding:0 3px;font-size:12px}pre{padding:6px;overflow-x:auto;white-space:pre-wrap}
img{max-width:100%;border:1px solid #ddd}
details{margin:3px 0}details>summary{cursor:pointer;padding:2px 0}details[open]>summary{font-weight:600}
[id]{scroll-margin-top:var(--bar,4.5em)}
details.section>summary{font-size:16px;font-weight:600}
summary>h2{display:inline-block;border:0;margin:22px 0 6px}
.banner{padding:8px 12px;border-radius:4px;margin:6px 0;font-size:15px}
.exit0{background:#e3f4e3;color:#1d5e20}.exit1{background:#f5c2c2;color:#7a0000}
.muted{color:#777}.baseline{color:#666;font-style:italic}
.filters{position:sticky;top:0;z-index:5;background:#fafafa;border:1px solid #ddd;padding:4px 8px;margin:8px 0;
 display:flex;flex-wrap:wrap;gap:4px 14px;align-items:center;font-size:13px}
.filters label{white-space:nowrap}
.matrix-wrap{overflow:auto;max-height:85vh;max-width:100%;border:1px solid #ccc}
table.matrix{border-collapse:separate;border-spacing:0;margin:0;font:10px/1.25 ui-monospace,Menlo,Consolas,monospace}
table.matrix th,table.matrix td{border:0;border-right:1px solid #ddd;border-bottom:1px solid #ddd;padding:2px 2px;
 white-space:nowrap}
table.matrix thead th{position:sticky;top:0;z-index:2;text-align:center}
table.matrix .rid{position:sticky;left:0;z-index:1;background:#fff}
table.matrix thead th.rid{z-index:3;background:#f2f2f2}
table.matrix td.title{max-width:17em;overflow:hidden;text-overflow:ellipsis;font-family:system-ui,sans-serif}
table.matrix td.cell{text-align:right}
table.matrix a{color:inherit;text-decoration:none}
.cell.gating{font-weight:700;outline:1px solid currentColor;outline-offset:-2px}
.cell.nongating{background-image:repeating-linear-gradient(135deg,transparent 0 5px,rgba(255,255,255,.6) 5px 9px)}
.dim{opacity:.18}
.scroll{overflow-x:auto;max-width:100%}td code{word-break:break-all}
td code.cmd{word-break:normal}.nw{white-space:nowrap}
.hidden{display:none !important}
"""

_SCRIPT = """
(function(){
const $=s=>[...document.querySelectorAll(s)];
function val(id){const e=document.getElementById(id);return e?e.value.trim().toLowerCase():'';}
function filters(){
 const st=new Set($('input.f-status').filter(e=>e.checked).map(e=>e.value));
 const g=document.getElementById('f-gating');
 return {sev:val('f-sev'),req:val('f-req'),tag:val('f-tag'),st:st,gating:g?g.checked:false};}
function cellOk(c,f){return f.st.has(c.dataset.status)&&(!f.gating||c.dataset.gating==='1');}
function ok(e,f){const d=e.dataset;
 if(d.sev!==undefined&&f.sev&&d.sev.toLowerCase()!==f.sev)return false;
 if(d.req!==undefined&&f.req&&!d.req.toLowerCase().includes(f.req))return false;
 if(d.tags!==undefined&&f.tag&&!(' '+d.tags.toLowerCase()+' ').includes(' '+f.tag+' '))return false;
 if(d.statuses!==undefined&&!d.statuses.split(' ').some(s=>f.st.has(s)))return false;
 if(d.gating!==undefined&&f.gating&&d.gating!=='1')return false;
 return true;}
function matrix(t,f,used){  /* used: the columns shown, added to */
 const heads=[...t.querySelectorAll('thead th[data-col]')];
 const colOk=heads.map(h=>ok(h,f)),colUsed=heads.map(()=>false);
 t.querySelectorAll('tbody tr').forEach(r=>{
  const cells=[...r.querySelectorAll('td[data-col]')];let any=false;
  cells.forEach((c,i)=>{const m=colOk[i]&&cellOk(c,f);c.classList.toggle('dim',!m);if(m)any=true;});
  const show=any&&ok(r,f);r.classList.toggle('hidden',!show);
  if(show)cells.forEach((c,i)=>{if(colOk[i]&&cellOk(c,f))colUsed[i]=true;});});
 heads.forEach((h,i)=>{const hide=!colUsed[i];h.classList.toggle('hidden',hide);
  if(!hide)used.add(h.dataset.col);
  t.querySelectorAll('td[data-col="'+h.dataset.col+'"]').forEach(c=>c.classList.toggle('hidden',hide));});}
function apply(){const f=filters(),used=new Set();
 $('.filterable').forEach(e=>e.classList.toggle('hidden',!ok(e,f)));
 $('table.matrix').forEach(t=>matrix(t,f,used));
 $('[data-scn]').forEach(e=>e.classList.toggle('hidden',!used.has(e.dataset.scn)));  /* a scenario as its column */
 summaries(f);counts();}
function tagged(e,f){return !f.tag||(' '+e.dataset.tags.toLowerCase()+' ').includes(' '+f.tag+' ');}
function kept(e,f){return tagged(e,f)&&(e.dataset.status===undefined||f.st.has(e.dataset.status));}
function summaries(f){$('tr.filterable').forEach(tr=>{const spans=[...tr.querySelectorAll('span.fs')];
  if(!spans.length)return;const vis=spans.filter(sp=>kept(sp,f));
  spans.forEach(sp=>sp.classList.toggle('hidden',!vis.includes(sp)));tr.querySelector('span.n').textContent=vis.length;
  if(!vis.length){tr.classList.add('hidden');return;}
  tr.querySelector('td.worst-why').innerHTML=vis.reduce((a,b)=>+a.dataset.rank<=+b.dataset.rank?a:b).dataset.why;
  const ms=vis.map(sp=>sp.dataset.margin).filter(m=>m!=='').map(Number),cell=tr.querySelector('td.worst-margin');
  const parts=[];if(ms.length){const m=Math.min(...ms);
   parts.push((m>=0?'+':'')+String(Number(m.toPrecision(4)))+(cell.dataset.unit?' '+cell.dataset.unit:''));}
  if(vis.length>ms.length)parts.push((vis.length-ms.length)+' not evaluable');cell.textContent=parts.join('; ');});}
function counts(){$('span.count[data-of]').forEach(c=>{const t=document.querySelector(c.dataset.of);
  c.textContent=t?t.querySelectorAll('tr.filterable:not(.hidden)').length:0;});}
const STATE='filter:';  /* #filter:sev=must&req=td&tag=sensing&st=FAIL,ERR&gating=1: a view to share */
function save(){const f=filters(),q=new URLSearchParams();if(f.sev)q.set('sev',f.sev);if(f.req)q.set('req',f.req);
 if(f.tag)q.set('tag',f.tag);const all=$('input.f-status');if(f.st.size!==all.length)q.set('st',[...f.st].join(','));
 if(f.gating)q.set('gating','1');const h=q.toString();
 history.replaceState(null,'',h?'#'+STATE+h:location.pathname+location.search);}
function restore(){const h=location.hash.slice(1);if(!h.startsWith(STATE))return false;
 const q=new URLSearchParams(h.slice(STATE.length)),set=(id,v)=>{const e=document.getElementById(id);if(e)e.value=v;};
 set('f-sev',q.get('sev')||'');set('f-req',q.get('req')||'');set('f-tag',q.get('tag')||'');
 const st=q.has('st')?new Set(q.get('st').split(',')):null;
 $('input.f-status').forEach(e=>e.checked=!st||st.has(e.value));
 const g=document.getElementById('f-gating');if(g)g.checked=q.get('gating')==='1';apply();return true;}
function reveal(){if(restore())return;
 const id=decodeURIComponent(location.hash.slice(1));const e=id&&document.getElementById(id);
 if(!e)return;for(let p=e;p;p=p.parentElement)if(p.tagName==='DETAILS')p.open=true;barMargin();e.scrollIntoView();}
function barMargin(){const bar=document.querySelector('.filters');  /* anchors land below the sticky filter bar */
 if(bar)document.documentElement.style.setProperty('--bar',(bar.getBoundingClientRect().height+12)+'px');}
['input','change'].forEach(kind=>document.addEventListener(kind,ev=>{  /* (a select may signal only change) */
 if(ev.target.closest('.filters')){apply();save();}}));
document.addEventListener('click',ev=>{const b=ev.target.closest('[data-toggle]');if(!b)return;
 const open=b.dataset.toggle==='open';$(b.dataset.target+' details').forEach(d=>d.open=open);});
window.addEventListener('hashchange',reveal);window.addEventListener('resize',barMargin);barMargin();reveal();
})();
"""


def _status_css() -> str:
    rules = [f".cell.{s.css},.badge.{s.css}{{background-color:{s.bg};color:{s.fg}}}" for s in STATUSES.values()]
    return "\n".join([*rules, ".badge{padding:0 4px;border-radius:3px;font:12px ui-monospace,monospace}"])


def page(title: str, body: Iterable[str]) -> str:
    """The whole document: doctype, inline CSS and script, ``body`` lines in order."""
    return "\n".join(
        [
            "<!DOCTYPE html>",
            "<html lang='en'><head><meta charset='utf-8'>",
            "<meta name='viewport' content='width=device-width, initial-scale=1'>",
            f"<title>{escape(title)}</title>",
            f"<style>{_CSS}{_status_css()}</style></head><body>",
            *body,
            f"<script>{_SCRIPT}</script>",
            "</body></html>",
            "",
        ]
    )


def filter_bar(tags: Sequence[str] | None, *, severities: Sequence[str] = ("must", "should"), gating: bool = True,
               statuses: bool = True) -> str:  # fmt: skip
    """Severity select, requirement box, tag select (not with ``tags=None``), one box per status (``statuses``),
    gating-only box (``gating``)."""
    sev = "".join(f"<option value='{escape(s)}'>{escape(s)}</option>" for s in severities)
    tag = "".join(f"<option value='{escape(t)}'>{escape(t)}</option>" for t in tags or ())
    boxes = "".join(
        f"<label title='{escape(s.meaning)}'><input type='checkbox' class='f-status' value='{escape(s.name)}' "
        f"checked> <span class='badge {s.css}'>{escape(s.name)}</span></label>"
        for s in STATUSES.values()
    )
    parts = [
        "<div class='filters' role='search'><strong>Filter</strong>",
        f"<label>severity <select id='f-sev'><option value=''>all</option>{sev}</select></label>",
        "<label>requirement <input id='f-req' size='12' placeholder='id contains'></label>",
    ]
    if tags is not None:
        parts.append(f"<label>scenario tag <select id='f-tag'><option value=''>all</option>{tag}</select></label>")
    if statuses:
        parts.append(f"<span>verdict {boxes}</span>")
    if gating:
        parts.append("<label><input type='checkbox' id='f-gating'> gating only</label>")
    return "".join([*parts, "</div>"])


def data_uri(path: str | Path, mime: str = "image/png") -> str:
    """The file's bytes as a ``data:`` URI."""
    return f"data:{mime};base64,{base64.b64encode(Path(path).read_bytes()).decode('ascii')}"


def image(path: str | Path, alt: str, *, lazy: bool = True) -> str:
    """An inline ``<img>`` (data URI) of a PNG."""
    loading = " loading='lazy'" if lazy else ""
    return f"<img src='{data_uri(path)}' alt='{escape(alt)}'{loading}>"


def details(summary: str, body: Iterable[str], *, open_: bool = False, attrs: str = "") -> list[str]:
    """A collapsible section (``summary`` is HTML)."""
    return [f"<details{' open' if open_ else ''}{(' ' + attrs) if attrs else ''}><summary>{summary}</summary>",
            *body, "</details>"]  # fmt: skip


def kv_table(data: Mapping[str, Any]) -> str:
    """A two-column table of ``data`` (nested mappings as nested tables)."""
    rows = "".join(f"<tr><th>{escape(str(k))}</th><td>{value_html(v)}</td></tr>" for k, v in data.items())
    return f"<table>{rows}</table>" if rows else "<p class='muted'>&ndash;</p>"


def value_html(value: Any) -> str:
    """A value as HTML text: floats to 6 significant digits, None as empty."""
    if isinstance(value, Mapping):
        return kv_table(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return escape("" if value is None else str(value))
