// The 2-D map (Leaflet): terrain relief from the server, bounds, peaks, each UAV's
// start and target (draggable while editing) and, with a result, its flown path and
// waypoints in its colour. Geographic (Web Mercator) so that a site's tile layer
// (GCS_PLANNER_TILE_URL) lines up; the local frame is placed with GeographicLib.

import { formatLatLon } from "./geo.js";
import { esc } from "./html.js";
import { heightAt, makeTerrainLayer, rampCss } from "./terrain_layer.js";

// matplotlib's tab10, as in plot.png
export const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
export const colourOf = (i) => COLOURS[i % COLOURS.length];

function uavIcon(symbol, colour) {
  return L.divIcon({
    className: "uav-icon",
    html: `<span style="color:${colour}" aria-hidden="true">${symbol}</span>`,
    iconSize: [18, 18], iconAnchor: [9, 9],
  });
}

export class MapView {
  constructor(element, cursorOutput, legend, config) {
    this.map = L.map(element, { zoomSnap: 0.25, keyboard: true, attributionControl: true,
      worldCopyJump: false });
    this.map.setView([0, 0], 2);
    this.cursor = cursorOutput;
    this.legend = legend;
    this.frame = null;
    this.grid = null;
    this.terrain = null;
    this.scenarioLayer = L.layerGroup().addTo(this.map);
    this.pathLayer = L.layerGroup().addTo(this.map);
    this.onMove = null; // (uavIndex, "start" | "target", [x_km, y_km]) when a marker is dragged
    this.layers = L.control.layers(null, null, { collapsed: true }).addTo(this.map);
    this.hasTiles = Boolean(config.tile_url);
    if (this.hasTiles) {
      const tiles = L.tileLayer(config.tile_url, { attribution: config.tile_attribution || "",
        maxZoom: 19 });
      tiles.addTo(this.map);
      this.layers.addBaseLayer(tiles, "map tiles");
    }
    this.layers.addOverlay(this.pathLayer, "paths");
    this.map.on("mousemove", (e) => this._showCursor(e.latlng));
    this.map.on("mouseout", () => { this.cursor.textContent = "lat –, lon –"; });
    this.map.attributionControl.setPrefix("Leaflet");
  }

  invalidate() { this.map.invalidateSize(); }

  _showCursor(latlng) {
    let text = formatLatLon(latlng.lat, latlng.lng);
    if (this.frame) {
      const [x, y] = this.frame.toLocal(latlng.lat, latlng.lng);
      text += ` · x ${x.toFixed(2)} km, y ${y.toFixed(2)} km`;
      const z = this.grid ? heightAt(this.grid, x, y) : null;
      if (z !== null) text += ` · terrain ${z.toFixed(0)} m (${(z + this.frame.alt0).toFixed(0)} m AMSL)`;
    }
    this.cursor.textContent = text;
  }

  // The terrain of a scenario (grid from the server) in the scenario's frame.
  setTerrain(frame, grid) {
    this.frame = frame;
    this.grid = grid;
    if (this.terrain) {
      this.layers.removeLayer(this.terrain);
      this.map.removeLayer(this.terrain);
    }
    this.terrain = makeTerrainLayer(grid, frame, { opacity: this.hasTiles ? 0.6 : 1 });
    this.terrain.addTo(this.map);
    this.layers.addOverlay(this.terrain, "terrain relief");
    this.legend.innerHTML = `<div>terrain ${grid.z_min_m.toFixed(0)}–${grid.z_max_m.toFixed(0)} m
      (contours every ${this.terrain.contourStep} m)</div><div class="ramp" style="background:${rampCss()}"></div>
      <div>▲ start · ★ target · ● waypoint</div>`;
  }

  fit(scenario) {
    const b = scenario.bounds;
    const corners = [[b.x_km[0], b.y_km[0]], [b.x_km[1], b.y_km[1]]]
      .map(([x, y]) => this.frame.toLatLon(x, y));
    this.map.fitBounds(corners, { padding: [12, 12] });
  }

  // Bounds, peaks, starts and targets of the scenario being edited.
  setScenario(scenario, frame, { editable = true } = {}) {
    this.frame = frame;
    this.scenarioLayer.clearLayers();
    const b = scenario.bounds;
    const edge = [];
    const n = 24;
    const [x0, x1] = b.x_km, [y0, y1] = b.y_km;
    for (let k = 0; k <= n; k++) edge.push([x0 + (x1 - x0) * k / n, y0]);
    for (let k = 0; k <= n; k++) edge.push([x1, y0 + (y1 - y0) * k / n]);
    for (let k = 0; k <= n; k++) edge.push([x1 - (x1 - x0) * k / n, y1]);
    for (let k = 0; k <= n; k++) edge.push([x0, y1 - (y1 - y0) * k / n]);
    L.polygon(edge.map(([x, y]) => frame.toLatLon(x, y)), { color: "#14233a", weight: 2,
      fill: false, dashArray: "6 4", interactive: false, className: "bounds" })
      .addTo(this.scenarioLayer);
    this._airspace(scenario);
    ((scenario.terrain && scenario.terrain.peaks) || []).forEach((p, k) => {
      L.circleMarker(frame.toLatLon(p.center_km[0], p.center_km[1]), { radius: 4,
        color: "#3b2a1a", weight: 1, fillColor: "#fff", fillOpacity: 0.9, className: "peak" })
        .bindTooltip(esc(`peak ${k + 1}: ${p.height_m} m, slope ${p.slope_km.join(" × ")} km`))
        .addTo(this.scenarioLayer);
    });
    scenario.fleet.forEach((uav, i) => {
      for (const [which, symbol] of [["start", "▲"], ["target", "★"]]) {
        const pt = uav[which];
        if (!Array.isArray(pt) || !pt.every(Number.isFinite)) continue;
        const marker = L.marker(frame.toLatLon(pt[0], pt[1]), {
          icon: uavIcon(symbol, colourOf(i)), draggable: editable, keyboard: true,
          title: `${uav.id} ${which}`, alt: `${uav.id} ${which}${editable ? " (arrow keys move it)" : ""}`,
          riseOnHover: true,
        });
        marker.bindTooltip(esc(`${uav.id} ${which}: ${pt[0].toFixed(2)}, ${pt[1].toFixed(2)} km, ${pt[2]} m`));
        marker.on("dragend", () => {
          const ll = marker.getLatLng();
          const xy = frame.toLocal(ll.lat, ll.lng);
          if (this.onMove) this.onMove(i, which, xy);
        });
        marker.addTo(this.scenarioLayer);
        if (editable) this._keyboardMove(marker, i, which, pt, b);
      }
    });
  }

  // No-fly zones (GeoJSON, lon/lat) and threat cylinders, with their vertical extent.
  _airspace(scenario) {
    const amsl = (v, none) => (v === null || v === undefined ? none : `${v} m AMSL`);
    if (scenario.no_fly && Array.isArray(scenario.no_fly.features)) {
      L.geoJSON(scenario.no_fly, {
        style: { color: "#b00020", weight: 2, fillColor: "#b00020", fillOpacity: 0.18,
          className: "no-fly" },
        onEachFeature: (f, layer) => {
          const p = f.properties || {};
          layer.bindTooltip(esc(`no-fly ${p.name || f.id || ""}: ${amsl(p.floor_m, "ground")}`
            + ` to ${amsl(p.ceiling_m, "unlimited")}`));
        },
      }).addTo(this.scenarioLayer);
    }
    (scenario.threats || []).forEach((t, k) => {
      L.circle([t.center.lat_deg, t.center.lon_deg], { radius: t.radius_m, color: "#7a0019",
        weight: 2, dashArray: "4 3", fillColor: "#7a0019", fillOpacity: 0.15, className: "threat" })
        .bindTooltip(esc(`threat ${k + 1}: ${t.radius_m} m radius, ground to ${t.height_m} m AMSL`))
        .addTo(this.scenarioLayer);
    });
  }

  // Keyboard: a focused start or target moves with the arrow keys by 1 % of the
  // bounds (Shift: 10 %), as dragging it would; the map does not pan meanwhile.
  _keyboardMove(marker, i, which, pt, bounds) {
    const el = marker.getElement();
    const title = `${marker.options.title}`;
    el.addEventListener("keydown", (e) => {
      const dir = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, 1], ArrowDown: [0, -1] }[e.key];
      if (!dir || !this.onMove) return;
      e.preventDefault();
      e.stopPropagation();
      const k = e.shiftKey ? 0.1 : 0.01;
      const x = pt[0] + dir[0] * k * (bounds.x_km[1] - bounds.x_km[0]);
      const y = pt[1] + dir[1] * k * (bounds.y_km[1] - bounds.y_km[0]);
      this._refocus = title;
      this.onMove(i, which, [x, y]);
    });
    if (this._refocus === title) {
      this._refocus = null;
      el.focus();
    }
  }

  // A result's paths: the flown track as a line, the planned waypoints as dots.
  setPaths(paths, frame) {
    this.pathLayer.clearLayers();
    if (!paths) return;
    paths.uavs.forEach((u, i) => {
      const colour = colourOf(i);
      L.polyline(frame.latLngs(u.track_km), { color: "#000", weight: 5, opacity: 0.35,
        interactive: false }).addTo(this.pathLayer);
      L.polyline(frame.latLngs(u.track_km), { color: colour, weight: 3,
        className: `uav-path uav-path-${u.id}` }).bindTooltip(esc(u.id)).addTo(this.pathLayer);
      u.waypoints_km.slice(1, -1).forEach((p, k) => {
        L.circleMarker(frame.toLatLon(p[0], p[1]), { radius: 3.5, color: "#000", weight: 1,
          fillColor: colour, fillOpacity: 1, className: "waypoint" })
          .bindTooltip(esc(`${u.id} P${k + 1}: ${p[0].toFixed(2)}, ${p[1].toFixed(2)} km, ${p[2].toFixed(0)} m`))
          .addTo(this.pathLayer);
      });
    });
  }
}
