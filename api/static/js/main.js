// The operator page: pick or load a scenario, edit it, plan it with live progress,
// inspect the result (map, 3-D, convergence, tables), download, upload, history.

import { ScenarioEditor } from "./editor.js";
import { LocalFrame } from "./geo.js";
import { History } from "./history.js";
import { ApiError, del, describe, getJSON, postJSON } from "./http.js";
import { MapView } from "./map.js";
import { draw3d, drawConvergence, loadPlotly, resize } from "./plots.js";
import { clearResult, showResult } from "./result.js";
import { Uploader } from "./upload.js";

const $ = (sel) => document.querySelector(sel);
const GRID = 121; // terrain grid nodes per side for the map and the 3-D surface

const state = {
  config: null,
  frame: null, // LocalFrame of what the map shows
  job: null, // the job followed or shown (GET /plan/{id})
  paths: null,
  grid: null,
  terrainKey: null, // which scenario's terrain the map shows (origin, bounds, terrain)
  submitted: null, // the scenario of the job last submitted from this page
  events: null, // EventSource of the followed job
  drawn: { "3d": null, conv: null }, // which job each plot shows
};

// -- tabs (arrow keys move between tabs, as the ARIA tabs pattern has it) -----------

function setupTabs(tablist, onSelect) {
  const tabs = [...tablist.querySelectorAll('[role="tab"]')];
  const select = (tab, focus = false) => {
    for (const t of tabs) {
      const on = t === tab;
      t.setAttribute("aria-selected", String(on));
      t.tabIndex = on ? 0 : -1;
      document.getElementById(t.getAttribute("aria-controls")).hidden = !on;
    }
    if (focus) tab.focus();
    if (onSelect) onSelect(tab.id);
  };
  tablist.addEventListener("click", (e) => {
    const tab = e.target.closest('[role="tab"]');
    if (tab) select(tab);
  });
  tablist.addEventListener("keydown", (e) => {
    const k = tabs.indexOf(document.activeElement);
    if (k < 0) return;
    const next = { ArrowRight: k + 1, ArrowLeft: k - 1, Home: 0, End: tabs.length - 1 }[e.key];
    if (next === undefined) return;
    e.preventDefault();
    select(tabs[(next + tabs.length) % tabs.length], true);
  });
  return (id) => select(document.getElementById(id));
}

let showPane = () => {};
let showView = () => {};

// -- messages -------------------------------------------------------------------

function message(el, text) {
  el.hidden = !text;
  el.textContent = text || "";
}

function showApiErrors(err, generalEl) {
  const lines = err instanceof ApiError ? err.errors : [];
  const { unplaced, first } = editor.showErrors(lines);
  const general = [describe(err), ...unplaced];
  generalEl.hidden = false;
  generalEl.innerHTML = "";
  const p = document.createElement("p");
  p.textContent = general[0];
  generalEl.append(p);
  if (general.length > 1) {
    const ul = document.createElement("ul");
    for (const line of general.slice(1)) {
      const li = document.createElement("li");
      li.textContent = line;
      ul.append(li);
    }
    generalEl.append(ul);
  }
  if (first) {
    const pane = first.closest('[role="tabpanel"]');
    if (pane && pane.closest("#panel")) showPane(pane.getAttribute("aria-labelledby"));
    const details = first.closest("details");
    if (details) details.open = true;
    first.scrollIntoView({ block: "nearest" });
  }
}

// -- scenario ---------------------------------------------------------------------

const editor = new ScenarioEditor({
  onChange: () => {
    if (state.frame) mapView.setScenario(editor.scenario, state.frame);
    mapView.setPaths(null); // the drawn paths are of another scenario now
  },
});
let mapView = null;

const terrainKey = (s) => JSON.stringify([s.origin, s.bounds, s.terrain]);

function setTerrain(scenario, grid) {
  state.grid = grid;
  state.frame = new LocalFrame(scenario.origin);
  state.terrainKey = terrainKey(scenario);
  mapView.setTerrain(state.frame, grid);
}

async function loadScenario(raw) {
  message($("#scenario-error"), "");
  // the form the service plans: geodetic starts and targets made local, defaults filled
  let scenario;
  try {
    scenario = await postJSON("/scenarios/validate", raw);
  } catch (err) {
    editor.load(raw);
    mapView.setPaths(null);
    showApiErrors(err, $("#scenario-error"));
    return;
  }
  editor.load(scenario);
  const planner = scenario.planner || {};
  $("#algorithm").value = planner.algorithm || "mp-cgwo";
  $("#seed").value = planner.seed ?? 0;
  $("#iterations").value = planner.iterations ?? 150;
  mapView.setPaths(null);
  try {
    setTerrain(scenario, await postJSON(`/terrain/grid?n=${GRID}`, scenario));
    mapView.setScenario(editor.scenario, state.frame);
    mapView.fit(scenario);
  } catch (err) {
    showApiErrors(err, $("#scenario-error"));
  }
}

async function loadBundled() {
  const name = $("#bundled").value;
  if (!name) return;
  try {
    await loadScenario(await getJSON(`/scenarios/${encodeURIComponent(name)}`));
  } catch (err) {
    message($("#scenario-error"), describe(err));
  }
}

async function loadFile(file) {
  let scenario;
  try {
    scenario = JSON.parse(await file.text());
  } catch (err) {
    message($("#scenario-error"), `${file.name} is not JSON: ${err.message}`);
    return;
  }
  if (!scenario || typeof scenario !== "object" || !Array.isArray(scenario.fleet)) {
    message($("#scenario-error"), `${file.name} is not a scenario: it has no "fleet" list`);
    return;
  }
  await loadScenario(scenario);
}

// -- run --------------------------------------------------------------------------

function intOrRaw(text) {
  const v = Number(text);
  return text.trim() !== "" && Number.isInteger(v) ? v : text;
}

function scenarioToRun() {
  const s = structuredClone(editor.scenario);
  s.planner = { ...(s.planner || {}), algorithm: $("#algorithm").value,
    seed: intOrRaw($("#seed").value), iterations: intOrRaw($("#iterations").value) };
  return s;
}

function setRunning(running) {
  $("#run").disabled = running;
  $("#cancel").disabled = !running;
}

function stopFollowing() {
  if (state.events) state.events.close();
  state.events = null;
}

async function run() {
  if (!editor.scenario) {
    message($("#run-errors"), "Load a scenario first.");
    return;
  }
  message($("#run-errors"), "");
  message($("#scenario-error"), "");
  editor.clearErrors();
  stopFollowing();
  try {
    const scenario = scenarioToRun();
    const accepted = await postJSON("/plan", scenario);
    state.submitted = { id: accepted.id, scenario };
    follow(accepted.id);
  } catch (err) {
    if (err instanceof ApiError && err.status === 429) {
      message($("#run-errors"), `${describe(err)}. Try again in a moment.`);
    } else {
      showApiErrors(err, $("#run-errors"));
    }
  }
}

function progressText(p) {
  if (p.status === "queued") return p.attempts ? `Queued again (attempt ${p.attempts + 1}).` : "Queued: waiting for a worker.";
  if (p.status === "running") return `Running: iteration ${p.iteration} of ${p.total}.`;
  return `${p.status}.`;
}

function follow(id) {
  state.job = { id };
  history.replaceState(null, "", `#plan=${id}`);
  setRunning(true);
  $("#progress").value = 0;
  $("#run-status").textContent = "Submitted.";
  showPane("tab-run");
  const es = new EventSource(`/plan/${id}/events`);
  state.events = es;
  es.addEventListener("progress", (e) => {
    const p = JSON.parse(e.data);
    $("#progress").max = Math.max(1, p.total);
    $("#progress").value = p.iteration;
    $("#run-status").textContent = progressText(p);
  });
  es.addEventListener("end", () => {
    es.close();
    if (state.events === es) state.events = null;
    finish(id);
  });
  es.onerror = () => {
    // closed for good (not the reconnect after a stream's end): long-poll instead
    if (es.readyState === EventSource.CLOSED && state.events === es) {
      state.events = null;
      longPoll(id);
    }
  };
}

async function longPoll(id) {
  for (;;) {
    if (state.job?.id !== id) return;
    try {
      const job = await getJSON(`/plan/${id}?wait_s=${state.config.max_wait_s}`);
      $("#progress").max = Math.max(1, job.progress.total);
      $("#progress").value = job.progress.iteration;
      if (["done", "failed", "cancelled"].includes(job.status)) return finish(id);
    } catch (err) {
      message($("#run-errors"), describe(err));
      await new Promise((r) => setTimeout(r, 2000));
    }
  }
}

async function finish(id) {
  setRunning(false);
  let job;
  try {
    job = await getJSON(`/plan/${id}`);
  } catch (err) {
    message($("#run-errors"), describe(err));
    return;
  }
  if (state.job?.id !== id) return;
  state.job = job;
  $("#progress").max = Math.max(1, job.progress.total);
  $("#progress").value = job.progress.iteration;
  if (job.status === "done") {
    $("#run-status").textContent = `Done: ${job.result.verification.feasible ? "feasible" : "not feasible"}, fleet cost ${job.result.cost.toFixed(4)}.`;
    await openResult(job);
  } else if (job.status === "failed") {
    $("#run-status").textContent = "Failed.";
    message($("#run-errors"), `The plan failed: ${job.error}`);
  } else if (job.status === "cancelled") {
    // a running job's worker stops at its next iteration: wait a little for that outcome
    for (let k = 0; k < 20 && job.cancel && job.cancel.outcome.startsWith("stopping"); k++) {
      $("#run-status").textContent = `Cancelled: ${job.cancel.outcome}`;
      await new Promise((r) => setTimeout(r, 250));
      try { job = await getJSON(`/plan/${id}`); } catch { break; }
    }
    $("#run-status").textContent = `Cancelled: ${job.cancel ? job.cancel.outcome : ""}`;
  }
  historyView.refresh();
}

async function cancel() {
  const id = state.job?.id;
  if (!id) return;
  try {
    const answer = await del(`/plan/${id}`);
    if (!$("#cancel").disabled) $("#run-status").textContent = `Cancelling: ${answer.outcome}`;
  } catch (err) {
    message($("#run-errors"), describe(err));
  }
}

// -- result -----------------------------------------------------------------------

async function openResult(job, scenario) {
  scenario = scenario || (state.submitted?.id === job.id ? state.submitted.scenario : null);
  const sameTerrain = scenario && terrainKey(scenario) === state.terrainKey;
  const [paths, grid] = await Promise.all([getJSON(`/plan/${job.id}/paths`),
    sameTerrain ? state.grid : getJSON(`/plan/${job.id}/terrain?n=${GRID}`)]);
  state.paths = paths;
  if (!sameTerrain) {
    setTerrain(scenario || { ...paths, terrain: null }, grid);
    mapView.fit(paths);
  }
  if (editor.scenario) mapView.setScenario(editor.scenario, state.frame);
  mapView.setPaths(paths, state.frame);
  document.body.dataset.pathsDrawnMs = String(Math.round(performance.now()));
  showResult(job, paths);
  uploader.setJob(job);
  showPane("tab-result");
  refreshPlots();
  // Plotly for the 3-D view and the curves, fetched once the map is on screen
  (window.requestIdleCallback || setTimeout)(() => loadPlotly().catch(() => {}));
}

async function refreshPlots() {
  const job = state.job;
  if (!job || job.status !== "done" || !state.paths) return;
  const view = document.querySelector('.views [role="tab"][aria-selected="true"]').id;
  try {
    if (view === "tab-3d" && state.drawn["3d"] !== job.id) {
      state.drawn["3d"] = job.id;
      await draw3d($("#plot3d"), state.grid, state.paths, { bounds: state.paths.bounds });
    } else if (view === "tab-conv" && state.drawn.conv !== job.id) {
      state.drawn.conv = job.id;
      await drawConvergence($("#conv-uav"), $("#conv-fleet"), job.result);
    }
  } catch (err) {
    state.drawn = { "3d": null, conv: null };
    $(view === "tab-3d" ? "#plot3d" : "#conv-uav").textContent = `Cannot draw: ${err.message}`;
  }
}

async function openJob(id) {
  stopFollowing();
  try {
    const [scenario, job] = await Promise.all([
      getJSON(`/plan/${id}/scenario`), getJSON(`/plan/${id}`)]);
    editor.load(scenario);
    const planner = scenario.planner || {};
    $("#algorithm").value = job.algorithm || planner.algorithm || "mp-cgwo";
    $("#seed").value = job.seed ?? planner.seed ?? 0;
    $("#iterations").value = planner.iterations ?? 150;
    state.job = job;
    history.replaceState(null, "", `#plan=${id}`);
    if (job.status === "queued" || job.status === "running") {
      clearResult();
      follow(id);
    } else if (job.status === "done") {
      $("#run-status").textContent = `Done (job ${id}).`;
      await openResult(job, scenario);
    } else {
      clearResult();
      mapView.setPaths(null);
      $("#run-status").textContent = `${job.status}: ${job.error || (job.cancel && job.cancel.outcome) || ""}`;
      showPane("tab-run");
      if (terrainKey(scenario) !== state.terrainKey) {
        setTerrain(scenario, await getJSON(`/plan/${id}/terrain?n=${GRID}`));
      }
      mapView.setScenario(editor.scenario, state.frame);
      mapView.fit(scenario);
    }
  } catch (err) {
    message($("#history-errors"), describe(err));
  }
}

// -- start ------------------------------------------------------------------------

let uploader = null;
const historyView = new History({ onOpen: openJob });

async function health() {
  try {
    const h = await getJSON("/healthz");
    $("#service-status").textContent = `service ${h.status} · ${h.workers} workers · ${h.in_flight} in flight`;
  } catch (err) {
    $("#service-status").textContent = describe(err);
  }
}

async function start() {
  const [config, scenarios] = await Promise.all([getJSON("/config"),
    getJSON("/scenarios").catch((err) => {
      // the page still works with a scenario file and the history
      message($("#scenario-error"), `The bundled scenarios cannot be listed: ${describe(err)}`);
      return { data: [] };
    })]);
  state.config = config;
  mapView = new MapView($("#map"), $("#cursor"), $("#legend"), config);
  mapView.onMove = (i, which, xy) => editor.movePoint(i, which, xy);
  uploader = new Uploader(config);
  $("#algorithm").replaceChildren(...config.algorithms.map((a) => new Option(a, a)));
  $("#bundled").replaceChildren(...scenarios.data.map((s) => new Option(
    s.error ? `${s.name} (invalid: ${s.error})` : `${s.name} (${s.uavs} UAVs)`, s.name)));
  showPane = setupTabs($("#panel .tabs"), (id) => { if (id === "tab-history") historyView.refresh(); });
  showView = setupTabs($(".views .tabs"), (id) => {
    if (id === "tab-map") mapView.invalidate();
    refreshPlots().then(() => resize($("#plot3d"), $("#conv-uav"), $("#conv-fleet")));
  });
  $("#load-bundled").addEventListener("click", loadBundled);
  $("#scenario-file").addEventListener("change", (e) => { if (e.target.files[0]) loadFile(e.target.files[0]); });
  $("#run-form").addEventListener("submit", (e) => { e.preventDefault(); run(); });
  $("#cancel").addEventListener("click", cancel);
  window.addEventListener("resize", () => resize($("#plot3d"), $("#conv-uav"), $("#conv-fleet")));
  health();
  setInterval(health, 15000);
  const planInAddress = () => /^#plan=([0-9a-f]{32})$/.exec(location.hash)?.[1];
  // an address with #plan=<id> (a bookmark, a link, back/forward) opens that job
  window.addEventListener("hashchange", () => {
    const id = planInAddress();
    if (id && id !== state.job?.id) openJob(id);
  });
  if (planInAddress()) await openJob(planInAddress());
  document.body.dataset.ready = "true";
}

start().catch((err) => {
  $("#service-status").textContent = `The page could not start: ${describe(err)}`;
});
