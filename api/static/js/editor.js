// The scenario editor: the fleet as a table (id, start, target, speed range, safe
// height), the fleet's vehicle type, origin/bounds/peaks shown; the API's 422 lines
// ("fleet.0.speed_mps: ...") placed next to the field they name.

import { splitErrorLine } from "./http.js";
import { esc } from "./html.js";
import { colourOf } from "./map.js";

const $ = (sel, root = document) => root.querySelector(sel);

function numberOrRaw(text) {
  // a number when it is one; otherwise the text as typed, so that the service's 422
  // names the field and says why
  const t = text.trim();
  if (t === "") return t;
  const v = Number(t);
  return Number.isFinite(v) ? v : t;
}

function setAt(obj, path, value) {
  const keys = path.split(".");
  let o = obj;
  for (const k of keys.slice(0, -1)) o = o[k];
  o[keys[keys.length - 1]] = value;
}

function getAt(obj, path) {
  return path.split(".").reduce((o, k) => (o == null ? undefined : o[k]), obj);
}

export class ScenarioEditor {
  constructor({ onChange, onGeometryChange }) {
    this.scenario = null;
    this.onChange = onChange; // fleet edited (starts, targets, ids...)
    this.onGeometryChange = onGeometryChange; // terrain or bounds changed
    this.body = $("#fleet tbody");
    $("#add-uav").addEventListener("click", () => this.addUav());
    $("#sc-name").addEventListener("change", (e) => { this.scenario.name = e.target.value; });
    $("#sc-vehicle").addEventListener("change", (e) => {
      this.scenario.mission = { ...(this.scenario.mission || {}), vehicle_type: e.target.value };
    });
    $("#download-scenario").addEventListener("click", () => this.download());
  }

  load(scenario) {
    this.scenario = structuredClone(scenario);
    $("#editor").hidden = false;
    $("#sc-name").value = this.scenario.name ?? "";
    $("#sc-vehicle").value = (this.scenario.mission && this.scenario.mission.vehicle_type) || "fixed_wing";
    this.renderFleet();
    this.renderGeometry();
    this.clearErrors();
  }

  renderGeometry() {
    const s = this.scenario;
    const o = s.origin || {};
    $("#origin-text").textContent = `Origin ${o.lat_deg}°, ${o.lon_deg}°, ${o.alt_amsl_m} m AMSL`
      + " (x east, y north: azimuthal equidistant on WGS84)";
    const b = s.bounds || {};
    $("#bounds-text").textContent = `Bounds x ${b.x_km?.join("–")} km, y ${b.y_km?.join("–")} km,`
      + ` z ${b.z_m?.join("–")} m`;
    const peaks = $("#peaks tbody");
    peaks.replaceChildren(...((s.terrain && s.terrain.peaks) || []).map((p, k) => {
      const tr = document.createElement("tr");
      tr.innerHTML = `<td>${k + 1}</td><td class="num">${esc(p.height_m)}</td>`
        + `<td class="num">${esc(p.center_km?.join(", "))}</td><td class="num">${esc(p.slope_km?.join(", "))}</td>`;
      return tr;
    }));
  }

  renderFleet() {
    const rows = [];
    this.scenario.fleet.forEach((uav, i) => {
      const tr = document.createElement("tr");
      tr.dataset.index = i;
      const cell = (html) => { const td = document.createElement("td"); td.innerHTML = html; tr.append(td); return td; };
      const input = (path, label, cls = "") => {
        const v = getAt(this.scenario, path);
        return `<input class="${cls}" data-path="${path}" aria-label="${esc(label)}" value="${esc(v)}"`
          + `${cls === "id" ? "" : ' inputmode="decimal"'}>`;
      };
      const p = `fleet.${i}`;
      cell(`<span class="swatch" style="background:${colourOf(i)}"></span>`
        + input(`${p}.id`, `UAV ${i + 1} id`, "id"));
      const point = (which, symbol) => {
        const pt = uav[which];
        const head = `<div class="pt"><span aria-hidden="true">${symbol}</span>`;
        if (!Array.isArray(pt)) { // geodetic, in a file the service has not taken yet
          return `${head}<span data-path="${p}.${which}" class="small">${esc(JSON.stringify(pt))}</span></div>`;
        }
        return head + [0, 1, 2].map((k) => input(`${p}.${which}.${k}`, `UAV ${i + 1} ${which} ${"xyz"[k]}`)).join("")
          + "</div>";
      };
      cell(point("start", "▲") + point("target", "★"));
      cell([0, 1].map((k) => input(`${p}.speed_mps.${k}`, `UAV ${i + 1} speed ${k ? "max" : "min"}`)).join("–"));
      cell(input(`${p}.safe_height_m`, `UAV ${i + 1} safe height`));
      const remove = cell(`<button type="button" class="link" aria-label="remove UAV ${i + 1}" title="remove">✕</button>`);
      remove.querySelector("button").addEventListener("click", () => this.removeUav(i));
      rows.push(tr);
      const err = document.createElement("tr");
      err.className = "err-row";
      err.innerHTML = `<td colspan="5"><span class="field-error" data-error-for="${p}" role="alert"></span></td>`;
      rows.push(err);
    });
    this.body.replaceChildren(...rows);
    for (const el of this.body.querySelectorAll("input[data-path]")) {
      el.addEventListener("change", () => {
        const path = el.dataset.path;
        setAt(this.scenario, path, path.endsWith(".id") ? el.value.trim() : numberOrRaw(el.value));
        this.onChange();
      });
    }
  }

  // a marker dragged on the map: the point's x, y (z kept)
  movePoint(i, which, [x, y]) {
    const pt = this.scenario.fleet[i][which];
    pt[0] = Math.round(x * 1000) / 1000;
    pt[1] = Math.round(y * 1000) / 1000;
    for (const k of [0, 1]) {
      const el = this.body.querySelector(`[data-path="fleet.${i}.${which}.${k}"]`);
      if (el) el.value = pt[k];
    }
    this.onChange();
  }

  addUav() {
    const fleet = this.scenario.fleet;
    const last = fleet[fleet.length - 1];
    const b = this.scenario.bounds;
    const ids = new Set(fleet.map((u) => u.id));
    let n = fleet.length + 1;
    while (ids.has(`uav${n}`)) n++;
    // beside the last UAV's start and target, inside the bounds
    const clampX = (v) => Math.min(b.x_km[1], Math.max(b.x_km[0], v));
    const clampY = (v) => Math.min(b.y_km[1], Math.max(b.y_km[0], v));
    const dx = (b.x_km[1] - b.x_km[0]) * 0.05;
    const uav = last ? structuredClone(last) : {
      start: [b.x_km[0], b.y_km[0], 0], target: [b.x_km[1], b.y_km[1], 70],
      speed_mps: [40, 60], safe_height_m: 50,
    };
    uav.id = `uav${n}`;
    uav.start = [clampX(uav.start[0] + dx), clampY(uav.start[1] + dx), uav.start[2]];
    uav.target = [clampX(uav.target[0] - dx), clampY(uav.target[1] - dx), uav.target[2]];
    if (typeof uav.safe_height_m === "number") uav.safe_height_m += 10;
    fleet.push(uav);
    this.renderFleet();
    this.onChange();
    this.body.querySelector(`[data-path="fleet.${fleet.length - 1}.id"]`).focus();
  }

  removeUav(i) {
    if (this.scenario.fleet.length <= 1) return; // a scenario needs a UAV
    this.scenario.fleet.splice(i, 1);
    this.renderFleet();
    this.onChange();
  }

  download() {
    const blob = new Blob([JSON.stringify(this.scenario, null, 2) + "\n"], { type: "application/json" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `${this.scenario.name || "scenario"}.json`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  clearErrors() {
    for (const el of document.querySelectorAll("[data-error-for]")) el.textContent = "";
    for (const el of document.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
  }

  // Put each "path: reason" line next to its field: the inputs at or under the path are
  // marked invalid; the text goes to the nearest error slot (the longest prefix of
  // the path that has one). Returns the lines no slot took.
  showErrors(lines) {
    this.clearErrors();
    const unplaced = [];
    let first = null;
    for (const line of lines) {
      const [path, reason] = splitErrorLine(line);
      if (!path) { unplaced.push(line); continue; }
      const inputs = [...document.querySelectorAll("[data-path]")].filter(
        (el) => el.dataset.path === path || el.dataset.path.startsWith(`${path}.`));
      for (const el of inputs) el.setAttribute("aria-invalid", "true");
      first = first || inputs[0];
      const keys = path.split(".");
      let slot = null;
      for (let n = keys.length; n > 0 && !slot; n--) {
        slot = document.querySelector(`[data-error-for="${keys.slice(0, n).join(".")}"]`);
      }
      if (!slot) { unplaced.push(line); continue; }
      const sub = path.split(".").slice(slot.dataset.errorFor.split(".").length).join(".");
      slot.textContent = (slot.textContent ? `${slot.textContent}; ` : "") + (sub ? `${sub}: ${reason}` : reason);
      first = first || slot;
    }
    return { unplaced, first };
  }
}
