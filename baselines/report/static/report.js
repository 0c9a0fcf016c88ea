// Filtering and sorting of the leaderboard from the embedded records (no plotting here:
// the figures are Plotly's, built in Python). Point values are recomputed for any filter;
// confidence intervals are looked up from the Python-computed views (baselines.stats).
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("report-data").textContent);
  const C = {};
  D.records.columns.forEach((c, i) => { C[c] = i; });
  const rows = D.records.rows;
  const REL_TOL = D.rel_tol;
  const FACETS = D.facets;
  let sortCol = "median", sortDir = 1;

  function median(v) {
    if (!v.length) return null;
    const s = Float64Array.from(v).sort();
    const m = s.length >> 1;
    return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
  }
  function fmt(x, d) {
    if (x === null || x === undefined || !isFinite(x)) return "—";
    if (x === 0) return "0";
    const a = Math.abs(x);
    return (a >= 1e-3 && a < 1e6) ? Number(x.toPrecision(d || 3)).toString() : x.toExponential((d || 3) - 1);
  }
  function pct(x) { return x === null ? "—" : (100 * x).toFixed(0) + " %"; }
  function facetValues(r, f) {
    if (f === "actuator") return r[C.actuators].length ? r[C.actuators].map(a => "a" + a) : ["none"];
    return [String(r[C[f]])];
  }
  function filters() {
    const out = {};
    document.querySelectorAll("#filters select").forEach(s => { if (s.value) out[s.dataset.facet] = s.value; });
    return out;
  }
  function selected(f) {
    return rows.filter(r => Object.entries(f).every(([k, v]) =>
      k === "track" ? r[C.track] === v : facetValues(r, k).includes(v)));
  }
  function viewKey(f) {
    const others = Object.keys(f).filter(k => k !== "track");
    if (!f.track || others.length > 1) return null;
    return "track=" + f.track + (others.length ? "&" + others[0] + "=" + f[others[0]] : "");
  }
  function stats(sub) {
    const by = D.policies.map(() => []);
    sub.forEach(r => by[r[C.policy]].push(r));
    const bi = D.policies.indexOf(D.baseline);
    const base = {};
    by[bi].forEach(r => { if (!r[C.failed]) base[r[C.key]] = r[C.itae_star]; });
    return D.policies.map((p, i) => {
      const rs = by[i], ok = rs.filter(r => !r[C.failed]);
      const s = { policy: p, kind: D.kinds[p], n: ok.length, lost: rs.filter(r => r[C.lost]).length,
        failed: rs.length - ok.length, median: median(ok.map(r => r[C.itae_star])),
        win: null, wtl: null, poi: null, chatter: null, budget: null, budgetText: "—",
        saturation: null, admissible: D.admissible[p] };
      if (i !== bi) {
        let w = 0, t = 0, l = 0, poi = 0, n = 0;
        ok.forEach(r => {
          const b = base[r[C.key]];
          if (b === undefined) return;
          const x = r[C.itae_star], tol = REL_TOL * Math.max(Math.abs(x), Math.abs(b));
          if (b - x > tol) w++; else if (x - b > tol) l++; else t++;
          const sx = b / Math.max(x, Number.MIN_VALUE);
          poi += sx > 1 ? 1 : (sx === 1 ? 0.5 : 0);
          n++;
        });
        if (n) { s.win = w / n; s.wtl = w + "/" + t + "/" + l; s.poi = poi / n; }
      }
      const ch = ok.map(r => r[C.chatter]).filter(v => v !== null);
      s.chatter = median(ch);
      const bud = ok.filter(r => r[C.chatter] !== null && r[C.chatter_budget] !== null);
      if (bud.length) {
        const k = bud.filter(r => r[C.chatter] <= r[C.chatter_budget]).length;
        s.budget = k / bud.length; s.budgetText = k + "/" + bud.length;
      }
      const sat = ok.map(r => r[C.saturation_share]).filter(v => v !== null);
      s.saturation = sat.length ? sat.reduce((a, b) => a + b, 0) / sat.length : null;
      return s;
    }).filter(s => s.n + s.failed > 0);
  }
  function ci(view, p, what) {
    const v = view && view[p];
    return v && v[what] ? " [" + fmt(v[what][1]) + ", " + fmt(v[what][2]) + "]" : "";
  }
  function ciPct(view, p) {
    const v = view && view[p];
    return v && v.win ? " [" + (100 * v.win[1]).toFixed(0) + ", " + (100 * v.win[2]).toFixed(0) + "]" : "";
  }
  function cell(tr, col, value, text, cls) {
    const td = document.createElement("td");
    td.dataset.col = col;
    if (value !== null && value !== undefined) td.dataset.value = value;
    td.textContent = text;
    if (cls) td.className = cls;
    tr.appendChild(td);
  }
  function renderLeaderboard(f, sub) {
    const key = viewKey(f), view = key ? D.views[key] : null;
    const ss = stats(sub);
    ss.sort((a, b) => {
      const x = a[sortCol], y = b[sortCol];
      if (x === y) return a.policy < b.policy ? -1 : 1;
      if (x === null) return 1;
      if (y === null) return -1;
      return (x < y ? -1 : 1) * sortDir;
    });
    const tb = document.querySelector("#leaderboard tbody");
    tb.replaceChildren();
    ss.forEach(s => {
      const tr = document.createElement("tr");
      tr.dataset.policy = s.policy;
      if (s.policy === D.baseline) tr.className = "baseline";
      const v = view && view[s.policy] && view[s.policy].n === s.n ? view : null;
      cell(tr, "policy", s.policy, s.policy + (s.policy === D.baseline ? " (baseline)" : ""));
      cell(tr, "kind", s.kind, s.kind);
      cell(tr, "n", s.n, String(s.n), "num");
      cell(tr, "lost", s.lost, String(s.lost), "num");
      cell(tr, "failed", s.failed, String(s.failed), "num");
      cell(tr, "median", s.median, fmt(s.median) + ci(v, s.policy, "median"), "num");
      cell(tr, "win", s.win, s.win === null ? "—" : pct(s.win) + ciPct(v, s.policy) + " (" + s.wtl + ")", "num");
      cell(tr, "poi", s.poi, s.poi === null ? "—" : s.poi.toFixed(3), "num");
      cell(tr, "chatter", s.chatter, fmt(s.chatter), "num");
      cell(tr, "budget", s.budget, s.budgetText, "num");
      cell(tr, "saturation", s.saturation, s.saturation === null ? "—" : (100 * s.saturation).toFixed(2) + " %", "num");
      cell(tr, "admissible", s.admissible, s.admissible === null ? "—" : (s.admissible ? "yes" : "no"));
      tb.appendChild(tr);
    });
    document.querySelectorAll("#leaderboard th").forEach(th => {
      th.classList.toggle("sorted-asc", th.dataset.col === sortCol && sortDir === 1);
      th.classList.toggle("sorted-desc", th.dataset.col === sortCol && sortDir === -1);
    });
    document.getElementById("view-note").textContent = (key && view)
      ? "Intervals: baselines.stats on this view (" + key + ")."
      : "Point values only: intervals are shown for a whole track or one filter at a time.";
  }
  function renderEpisodes(sub) {
    const cols = D.policies;
    const head = document.querySelector("#episodes thead");
    head.replaceChildren();
    const htr = document.createElement("tr");
    ["scenario", "track", "family", "kind", "path"].concat(cols).forEach(c => {
      const th = document.createElement("th"); th.textContent = c; htr.appendChild(th);
    });
    head.appendChild(htr);
    const by = new Map();
    sub.forEach(r => {
      if (!by.has(r[C.key])) by.set(r[C.key], { r: r, cells: {} });
      by.get(r[C.key]).cells[r[C.policy]] = r;
    });
    const keys = Array.from(by.keys()).sort();
    const tb = document.querySelector("#episodes tbody");
    tb.replaceChildren();
    const limit = D.episode_rows;
    keys.slice(0, limit).forEach(k => {
      const e = by.get(k), tr = document.createElement("tr");
      [k, e.r[C.track], e.r[C.family], e.r[C.kind], e.r[C.path]].forEach(v => cell(tr, "tag", null, v));
      cols.forEach((p, i) => {
        const r = e.cells[i], td = document.createElement("td");
        td.className = "num";
        if (r) {
          const text = r[C.failed] ? "failed" : (r[C.lost] ? "lost at " + r[C.lost_at].toFixed(3) + " s" : fmt(r[C.itae_star], 4));
          const href = D.pages[p + "|" + r[C.scenario]];
          if (href) { const a = document.createElement("a"); a.href = href; a.textContent = text; td.appendChild(a); }
          else td.textContent = text;
        } else td.textContent = "—";
        tr.appendChild(td);
      });
      tb.appendChild(tr);
    });
    document.getElementById("episodes-count").textContent = keys.length > limit
      ? "First " + limit + " of " + keys.length + " episodes." : keys.length + " episodes.";
  }
  function render() {
    const f = filters(), sub = selected(f);
    renderLeaderboard(f, sub);
    renderEpisodes(sub);
  }
  document.querySelectorAll("#filters select").forEach(s => s.addEventListener("change", render));
  document.querySelectorAll("#leaderboard th").forEach(th => th.addEventListener("click", () => {
    const c = th.dataset.col;
    if (c === sortCol) sortDir = -sortDir; else { sortCol = c; sortDir = 1; }
    render();
  }));
  render();
})();
