// Upload a finished plan to the vehicles configured on the server. The token is held
// in this module's memory only (never in the address, never in storage); each UAV is
// uploaded by its own request, so each vehicle's result shows as soon as it arrives.

import { describe, postJSON } from "./http.js";
import { esc } from "./html.js";

const $ = (sel) => document.querySelector(sel);
let token = "";

const STAGES = {
  connect: "opening the link", heartbeat: "waiting for the vehicle's heartbeat",
  clear: "clearing the old mission", counting: "announcing the mission", upload: "uploading",
  readback: "reading the mission back", "read-back": "reading the mission back",
  preflight: "checking the autopilot's speed limits",
};
const CODES = {
  NO_HEARTBEAT: "the vehicle sent no heartbeat",
  CONNECTION_FAILED: "the link could not be opened",
  TIMEOUT: "the vehicle stopped answering",
  INVALID_MISSION: "the mission was not sent: it is not valid for this vehicle",
};

// Words for one vehicle's upload result.
export function words(uav, r) {
  if (r.accepted && r.verified && !r.error) {
    return { ok: true, text: `Verified: ${r.items} items uploaded and read back`
      + `${r.autopilot ? ` (${r.autopilot})` : ""} in ${r.elapsed_s.toFixed(1)} s.`,
    notes: r.warnings || [] };
  }
  const where = r.stage ? ` while ${STAGES[r.stage] || r.stage}` : "";
  const code = r.error_code || "";
  const why = code.startsWith("MAV_MISSION_") ? `the vehicle refused the mission (${code})`
    : CODES[code] || (code ? code.toLowerCase().replaceAll("_", " ") : "");
  // the uploader's message repeats "vehicle: stage: code: "; keep its detail
  let detail = r.error || (r.accepted ? "the mission read back differs from the one sent" : "not verified");
  const prefix = `${uav}: ${r.stage}: ${code}: `;
  if (detail.startsWith(prefix)) detail = detail.slice(prefix.length);
  return { ok: false, text: `Failed${where}: ${why ? `${why}. ` : ""}${detail}` };
}

export class Uploader {
  constructor(config) {
    this.config = config;
    this.job = null;
    $("#token").addEventListener("input", (e) => { token = e.target.value; });
    $("#upload-form").addEventListener("submit", (e) => { e.preventDefault(); this.upload(); });
    if (!config.uploads_enabled) {
      $("#upload-disabled").hidden = false;
      $("#upload-disabled").textContent = "Uploads are disabled on this server (no GCS_PLANNER_TOKEN configured).";
    } else if (!config.vehicles.length) {
      $("#upload-disabled").hidden = false;
      $("#upload-disabled").textContent = "No vehicles are configured on this server (GCS_PLANNER_VEHICLES).";
    }
    this.render();
  }

  setJob(job) {
    this.job = job && job.status === "done" ? job : null;
    this.render();
  }

  render() {
    const body = $("#upload-table tbody");
    const names = this.config.vehicles;
    if (!this.job) {
      body.innerHTML = '<tr><td colspan="3" class="muted">Plan or open a finished job first.</td></tr>';
      $("#upload").disabled = true;
      return;
    }
    const ids = this.job.result.uavs.map((u) => u.id);
    body.replaceChildren(...ids.map((id, i) => {
      const tr = document.createElement("tr");
      // the vehicle named like the UAV, else the i-th one
      const guess = names.includes(id) ? id : (names[i] || "");
      tr.innerHTML = `<th scope="row">${esc(id)}</th><td><select data-uav="${esc(id)}" aria-label="vehicle for ${esc(id)}">`
        + `<option value="">(do not upload)</option>`
        + names.map((n) => `<option value="${esc(n)}"${n === guess ? " selected" : ""}>${esc(n)}</option>`).join("")
        + `</select></td><td class="upload-result" aria-live="polite"></td>`;
      return tr;
    }));
    $("#upload").disabled = !(this.config.uploads_enabled && names.length);
  }

  async upload() {
    const errors = $("#upload-errors");
    errors.hidden = true;
    const pairs = [...document.querySelectorAll("#upload-table select")]
      .map((s) => [s.dataset.uav, s.value]).filter(([, name]) => name);
    if (!pairs.length) {
      errors.hidden = false;
      errors.textContent = "Choose a vehicle for at least one UAV.";
      return;
    }
    const used = pairs.map(([, n]) => n);
    const twice = used.filter((n, k) => used.indexOf(n) !== k);
    if (twice.length) {
      errors.hidden = false;
      errors.textContent = `Vehicle ${twice[0]} is chosen for more than one UAV.`;
      return;
    }
    $("#upload").disabled = true;
    const job = this.job;
    await Promise.all(pairs.map(async ([uav, name]) => {
      const cell = document.querySelector(`#upload-table select[data-uav="${CSS.escape(uav)}"]`)
        .closest("tr").querySelector(".upload-result");
      cell.className = "upload-result muted";
      cell.textContent = `uploading to ${name}…`;
      try {
        const answer = await postJSON(`/plan/${job.id}/upload`, { vehicles: { [uav]: name } },
          { headers: { Authorization: `Bearer ${token}` } });
        const w = words(uav, answer.results[uav]);
        cell.className = `upload-result ${w.ok ? "feasible" : "error"}`;
        cell.textContent = w.text;
        for (const note of w.notes || []) {
          const p = document.createElement("div");
          p.className = "small muted";
          p.textContent = `warning: ${note}`;
          cell.append(p);
        }
      } catch (err) {
        cell.className = "upload-result error";
        cell.textContent = describe(err) + (err.errors && err.errors.length ? ` (${err.errors.join("; ")})` : "");
      }
    }));
    $("#upload").disabled = false;
  }
}
