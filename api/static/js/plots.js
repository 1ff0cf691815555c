// The 3-D view (terrain surface and flown paths, rotatable) and the convergence curves,
// with Plotly's gl3d bundle. Plotly is 1.7 MB: loaded on first use, never before the
// map is drawn.

import { colourOf } from "./map.js";
import { rampColorscale } from "./terrain_layer.js";

const PLOTLY_SRC = "/static/vendor/plotly/plotly-gl3d.min.js";
let loading = null;

export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = PLOTLY_SRC;
      script.onload = () => resolve(window.Plotly);
      script.onerror = () => { loading = null; reject(new Error("could not load Plotly")); };
      document.head.append(script);
    });
  }
  return loading;
}

export function hasWebGL() {
  try {
    const canvas = document.createElement("canvas");
    return Boolean(canvas.getContext("webgl2") || canvas.getContext("webgl"));
  } catch {
    return false;
  }
}

const CONFIG = { responsive: true, displaylogo: false };

// every n-th node of the grid, the last one always kept
function thin(values, every) {
  const out = values.filter((_, k) => k % every === 0);
  if ((values.length - 1) % every) out.push(values[values.length - 1]);
  return out;
}

export async function draw3d(element, grid, paths, scenario) {
  if (!hasWebGL()) {
    element.innerHTML = '<p class="pane muted">The 3-D view needs WebGL, which this browser does not offer.'
      + " The map and the convergence curves work without it.</p>";
    return false;
  }
  const Plotly = await loadPlotly();
  const every = Math.max(1, Math.ceil(grid.x_km.length / 70));
  const rows = thin(grid.z_m.map((_, j) => j), every);
  const cols = thin(grid.x_km.map((_, i) => i), every);
  const traces = [{
    type: "surface", name: "terrain", x: cols.map((i) => grid.x_km[i]),
    y: rows.map((j) => grid.y_km[j]), z: rows.map((j) => cols.map((i) => grid.z_m[j][i])),
    colorscale: rampColorscale(), showscale: false, opacity: 0.9, hoverinfo: "skip",
    contours: { z: { show: false } },
  }];
  paths.uavs.forEach((u, i) => {
    const colour = colourOf(i);
    traces.push({
      type: "scatter3d", mode: "lines", name: u.id, line: { color: colour, width: 6 },
      x: u.track_km.map((p) => p[0]), y: u.track_km.map((p) => p[1]),
      z: u.track_km.map((p) => p[2]),
      hovertemplate: `${u.id}<br>x %{x:.2f} km, y %{y:.2f} km<br>z %{z:.0f} m<extra></extra>`,
    });
    const w = u.waypoints_km;
    traces.push({
      type: "scatter3d", mode: "markers", name: `${u.id} waypoints`, showlegend: false,
      marker: { color: colour, size: 3, line: { color: "#000", width: 1 } },
      x: w.map((p) => p[0]), y: w.map((p) => p[1]), z: w.map((p) => p[2]),
      hovertemplate: `${u.id} waypoint<br>%{x:.2f}, %{y:.2f} km, %{z:.0f} m<extra></extra>`,
    });
  });
  const b = scenario.bounds;
  const layout = {
    margin: { l: 0, r: 0, t: 30, b: 0 }, title: { text: "Terrain and flown paths (drag to rotate)", font: { size: 14 } },
    legend: { x: 0, y: 1 },
    scene: {
      xaxis: { title: { text: "x (km)" }, range: b.x_km },
      yaxis: { title: { text: "y (km)" }, range: b.y_km },
      zaxis: { title: { text: "z (m)" }, range: b.z_m },
      aspectmode: "manual", aspectratio: { x: 1, y: (b.y_km[1] - b.y_km[0]) / (b.x_km[1] - b.x_km[0]), z: 0.45 },
      camera: { eye: { x: -1.3, y: -1.5, z: 0.9 } },
    },
  };
  await Plotly.react(element, traces, layout, CONFIG);
  return true;
}

export async function drawConvergence(uavElement, fleetElement, result) {
  const Plotly = await loadPlotly();
  const it = (n) => Array.from({ length: n }, (_, k) => k + 1);
  const perUav = result.uavs.map((u, i) => ({
    type: "scatter", mode: "lines", name: `${u.id} (${u.costs.total.toFixed(3)})`,
    x: it(u.convergence.length), y: u.convergence, line: { color: colourOf(i), width: 2 },
  }));
  const axes = (ytitle) => ({
    xaxis: { title: { text: "iteration" }, zeroline: false },
    yaxis: { title: { text: ytitle }, zeroline: false },
    margin: { l: 60, r: 10, t: 36, b: 44 },
  });
  await Plotly.react(uavElement, perUav, {
    title: { text: "Path cost per UAV (eq. 4)", font: { size: 14 } }, ...axes("J"),
  }, CONFIG);
  await Plotly.react(fleetElement, [{
    type: "scatter", mode: "lines", name: "fleet", x: it(result.convergence.length),
    y: result.convergence, line: { color: "#000", width: 2 },
  }], { title: { text: `Fleet cost: ${result.cost.toFixed(3)}`, font: { size: 14 } },
    ...axes("sum of J") }, CONFIG);
}

export function resize(...elements) {
  if (!window.Plotly) return;
  for (const el of elements) if (el && el.data) window.Plotly.Plots.resize(el);
}
