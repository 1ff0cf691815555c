// A finished plan: the fleet's summary and feasibility with its reasons, one table row
// per UAV, the downloads.

import { esc } from "./html.js";
import { colourOf } from "./map.js";

const $ = (sel) => document.querySelector(sel);
const fmt = (v, digits = 1) => (v === null || v === undefined || !Number.isFinite(v) ? "–" : v.toFixed(digits));

// the fleet's reasons that name this UAV (reasons say "uav2: ..." or "... uav1 and uav3 ...")
function faultsOf(id, reasons) {
  const word = new RegExp(`(^|[^A-Za-z0-9_.-])${id.replace(/[.*+?^${}()|[\]\\-]/g, "\\$&")}($|[^A-Za-z0-9_-])`);
  return reasons.filter((r) => word.test(r));
}

export function showResult(job, paths) {
  const r = job.result;
  const v = r.verification;
  $("#result-empty").hidden = true;
  $("#result").hidden = false;
  $("#result-title").textContent = `${r.scenario}: ${r.algorithm}, seed ${r.seed}, ${r.iterations} iterations`;
  const pair = v.min_separation_pair ? ` (${v.min_separation_pair.join(" – ")}` + (v.min_separation_at_s != null ? ` at ${fmt(v.min_separation_at_s, 0)} s)` : ")") : "";
  const window = r.common_window_s ? `${fmt(r.common_window_s[0])}–${fmt(r.common_window_s[1])} s` : "none (the windows do not intersect)";
  const items = [
    ["fleet cost", fmt(r.cost, 4)],
    ["T* (common arrival)", `${fmt(r.arrival_time_s)} s`],
    ["common window", window],
    ["arrival spread", `${fmt(v.arrival_spread_s, 2)} s`],
    ["min separation", v.min_separation_m == null ? "– (one UAV)" : `${fmt(v.min_separation_m, 0)} m${pair}`],
    ["evaluations", String(r.evaluations)],
    ["planning time", `${fmt(r.elapsed_s, 2)} s`],
  ];
  $("#fleet-summary").innerHTML = items.map(([k, val]) => `<dt>${esc(k)}</dt><dd>${esc(val)}</dd>`).join("");
  const feas = $("#feasibility");
  feas.innerHTML = v.feasible
    ? '<p class="feasible">Feasible: every check passed on the exported missions.</p>'
    : `<p class="infeasible">Not feasible:</p><ul>${v.reasons.map((x) => `<li>${esc(x)}</li>`).join("")}</ul>`;
  const checks = Object.fromEntries(v.uavs.map((u) => [u.uav_id, u]));
  const missions = Object.fromEntries(((paths && paths.uavs) || []).map((u) => [u.id, u.mission || {}]));
  $("#uav-table tbody").replaceChildren(...r.uavs.flatMap((u, i) => {
    const c = checks[u.id] || {};
    const m = missions[u.id] || {};
    const faults = faultsOf(u.id, v.reasons);
    if (c.inside_bounds === false && !faults.some((f) => /bound/.test(f))) faults.push("leaves the bounds");
    const tr = document.createElement("tr");
    tr.dataset.uav = u.id;
    tr.innerHTML = `<th scope="row"><span class="swatch" style="background:${colourOf(i)}"></span>${esc(u.id)}</th>`
      + `<td class="num">${fmt(u.length_m / 1000, 2)}</td>`
      + `<td class="num">${fmt(u.time_window_s[0], 0)}–${fmt(u.time_window_s[1], 0)}</td>`
      + `<td class="num">${fmt(u.speed_mps, 2)}</td><td class="num">${fmt(u.arrival_s, 1)}</td>`
      + `<td class="num">${fmt(c.min_clearance_m, 1)}</td>`
      + `<td class="num">${m.loiter_s === undefined ? "–" : fmt(m.loiter_s, 1)}</td>`
      + `<td class="${faults.length ? "infeasible" : "feasible"}">${faults.length ? `${faults.length} ✗` : "ok"}</td>`;
    if (!faults.length) return [tr];
    // the faults in words, under the UAV's row
    const more = document.createElement("tr");
    more.className = "faults";
    more.innerHTML = `<td colspan="8"><ul class="small error">${faults.map((f) => `<li>${esc(f)}</li>`).join("")}</ul></td>`;
    return [tr, more];
  }));
  const links = job.links;
  const dl = [];
  for (const u of r.uavs) {
    dl.push(`<li>${esc(u.id)}: <a href="${esc(links.waypoints[u.id])}" download>${esc(u.id)}.waypoints</a>`
      + ` · <a href="${esc(links.plans[u.id])}" download>${esc(u.id)}.plan</a></li>`);
  }
  dl.push(`<li><a href="${esc(links.plan_json)}" download="plan.json">plan.json</a></li>`);
  dl.push(`<li><a href="${esc(links.plot)}" target="_blank" rel="noopener">plot.png</a>`
    + ' <span class="muted small">(drawn on first request)</span></li>');
  $("#downloads").innerHTML = dl.join("");
}

export function clearResult() {
  $("#result").hidden = true;
  $("#result-empty").hidden = false;
}
