// The terrain the server renders from the scenario's terrain model (GET .../terrain):
// shaded relief (hypsometric tint x hill shade) with contour lines, drawn on a canvas
// above the map. Each grid cell is a quadrilateral between its four nodes' map
// positions, so the local frame (azimuthal equidistant) lies exactly where the
// missions' latitudes and longitudes put it, on any base layer.

// terrain colours by normalised height (0 lowest, 1 highest)
const RAMP = [
  [0.0, [46, 110, 62]], [0.25, [120, 168, 84]], [0.5, [214, 200, 120]],
  [0.75, [170, 120, 70]], [0.92, [140, 110, 95]], [1.0, [245, 245, 245]],
];

export function rampColour(t) {
  t = Math.min(1, Math.max(0, t));
  for (let k = 1; k < RAMP.length; k++) {
    const [t1, c1] = RAMP[k];
    const [t0, c0] = RAMP[k - 1];
    if (t <= t1) {
      const u = (t - t0) / (t1 - t0 || 1);
      return c0.map((v, i) => v + u * (c1[i] - v));
    }
  }
  return RAMP[RAMP.length - 1][1];
}

export function rampColorscale() {
  return RAMP.map(([t, c]) => [t, `rgb(${c.join(",")})`]);
}

export function rampCss() {
  return `linear-gradient(to right, ${RAMP.map(([t, c]) => `rgb(${c.join(",")}) ${t * 100}%`).join(", ")})`;
}

// a round contour interval giving ~8-15 lines over the range
export function contourStep(range) {
  if (!(range > 0)) return 0;
  const raw = range / 12;
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

// Cells' colours: the tint of the cell's mean height times a hill shade from the NW.
function cellColours(grid) {
  const { x_km: xs, y_km: ys, z_m: z, z_min_m: lo, z_max_m: hi } = grid;
  const nx = xs.length, ny = ys.length;
  const span = hi - lo || 1;
  const dx = (xs[nx - 1] - xs[0]) / (nx - 1) * 1000;
  const dy = (ys[ny - 1] - ys[0]) / (ny - 1) * 1000;
  // light from azimuth 315 deg, 45 deg up; heights exaggerated so gentle relief shows
  const extent = Math.max(dx * (nx - 1), dy * (ny - 1));
  const exaggeration = Math.min(50, Math.max(1, extent / span / 20));
  const lx = -Math.SQRT1_2 * Math.SQRT1_2, ly = Math.SQRT1_2 * Math.SQRT1_2, lz = Math.SQRT1_2;
  const out = new Array((nx - 1) * (ny - 1));
  for (let j = 0; j < ny - 1; j++) {
    for (let i = 0; i < nx - 1; i++) {
      const a = z[j][i], b = z[j][i + 1], c = z[j + 1][i], d = z[j + 1][i + 1];
      const gx = ((b + d) - (a + c)) / 2 / dx * exaggeration;
      const gy = ((c + d) - (a + b)) / 2 / dy * exaggeration;
      const norm = Math.hypot(gx, gy, 1);
      const shade = Math.max(0, (-gx * lx - gy * ly + lz) / norm);
      const [r, g, bl] = rampColour(((a + b + c + d) / 4 - lo) / span);
      const k = 0.55 + 0.6 * shade;
      out[j * (nx - 1) + i] = `rgb(${Math.min(255, r * k) | 0},${Math.min(255, g * k) | 0},${Math.min(255, bl * k) | 0})`;
    }
  }
  return out;
}

// Marching squares: contour segments in grid index space [[i0, j0, i1, j1], ...]
function contourSegments(grid, step) {
  const z = grid.z_m, ny = z.length, nx = z[0].length;
  const segs = [];
  if (!step) return segs;
  const first = Math.ceil(grid.z_min_m / step) * step;
  for (let level = first; level < grid.z_max_m; level += step) {
    for (let j = 0; j < ny - 1; j++) {
      for (let i = 0; i < nx - 1; i++) {
        const v = [z[j][i], z[j][i + 1], z[j + 1][i + 1], z[j + 1][i]];
        const corners = [[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]];
        const pts = [];
        for (let e = 0; e < 4; e++) {
          const a = v[e], b = v[(e + 1) % 4];
          if ((a < level) !== (b < level)) {
            const u = (level - a) / (b - a);
            const [ia, ja] = corners[e], [ib, jb] = corners[(e + 1) % 4];
            pts.push([ia + u * (ib - ia), ja + u * (jb - ja)]);
          }
        }
        if (pts.length === 2) segs.push([...pts[0], ...pts[1]]);
        else if (pts.length === 4) segs.push([...pts[0], ...pts[1]], [...pts[2], ...pts[3]]);
      }
    }
  }
  return segs;
}

// The nodes' latitudes and longitudes: exact (GeographicLib) on a mesh of at most
// MESH x MESH nodes, bilinear in between. The projection is smooth: over a mesh cell
// of a 100 km square the interpolation is off by metres, far below a screen pixel.
const MESH = 33;

function nodeLatLngs(grid, frame) {
  const xs = grid.x_km, ys = grid.y_km, nx = xs.length, ny = ys.length;
  const mx = Math.min(nx, MESH), my = Math.min(ny, MESH);
  const exact = [];
  for (let b = 0; b < my; b++) {
    const y = ys[0] + (ys[ny - 1] - ys[0]) * b / (my - 1);
    for (let a = 0; a < mx; a++) exact.push(frame.toLatLon(xs[0] + (xs[nx - 1] - xs[0]) * a / (mx - 1), y));
  }
  const out = new Array(nx * ny);
  for (let j = 0; j < ny; j++) {
    const fb = (ys[j] - ys[0]) / (ys[ny - 1] - ys[0]) * (my - 1);
    const b = Math.min(my - 2, Math.floor(fb)), v = fb - b;
    for (let i = 0; i < nx; i++) {
      const fa = (xs[i] - xs[0]) / (xs[nx - 1] - xs[0]) * (mx - 1);
      const a = Math.min(mx - 2, Math.floor(fa)), u = fa - a;
      const p00 = exact[b * mx + a], p10 = exact[b * mx + a + 1];
      const p01 = exact[(b + 1) * mx + a], p11 = exact[(b + 1) * mx + a + 1];
      out[j * nx + i] = [0, 1].map((k) => (1 - u) * (1 - v) * p00[k] + u * (1 - v) * p10[k]
        + (1 - u) * v * p01[k] + u * v * p11[k]);
    }
  }
  return out;
}

export function makeTerrainLayer(grid, frame, { opacity = 1 } = {}) {
  const nx = grid.x_km.length, ny = grid.y_km.length;
  const latlngs = nodeLatLngs(grid, frame);
  const colours = cellColours(grid);
  const step = contourStep(grid.z_max_m - grid.z_min_m);
  const segments = contourSegments(grid, step);

  const Layer = L.Layer.extend({
    onAdd(map) {
      this._map = map;
      this._canvas = L.DomUtil.create("canvas", "leaflet-layer terrain-canvas");
      this._canvas.style.opacity = opacity;
      this._canvas.setAttribute("aria-hidden", "true");
      map.getPanes().overlayPane.appendChild(this._canvas);
      map.on("zoomstart", this._hide, this);
      map.on("moveend zoomend resize viewreset", this._redraw, this);
      this._redraw();
    },
    onRemove(map) {
      map.off("zoomstart", this._hide, this);
      map.off("moveend zoomend resize viewreset", this._redraw, this);
      this._canvas.remove();
    },
    _hide() { this._canvas.style.visibility = "hidden"; },
    _redraw() {
      const map = this._map;
      const size = map.getSize();
      const ratio = window.devicePixelRatio || 1;
      const canvas = this._canvas;
      L.DomUtil.setPosition(canvas, map.containerPointToLayerPoint([0, 0]));
      canvas.width = size.x * ratio;
      canvas.height = size.y * ratio;
      canvas.style.width = `${size.x}px`;
      canvas.style.height = `${size.y}px`;
      const ctx = canvas.getContext("2d");
      ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
      const px = new Float64Array(nx * ny), py = new Float64Array(nx * ny);
      for (let k = 0; k < latlngs.length; k++) {
        const p = map.latLngToContainerPoint(latlngs[k]);
        px[k] = p.x; py[k] = p.y;
      }
      ctx.lineWidth = 0.6;
      for (let j = 0; j < ny - 1; j++) {
        for (let i = 0; i < nx - 1; i++) {
          const a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
          ctx.beginPath();
          ctx.moveTo(px[a], py[a]); ctx.lineTo(px[b], py[b]);
          ctx.lineTo(px[c], py[c]); ctx.lineTo(px[d], py[d]);
          ctx.closePath();
          ctx.fillStyle = ctx.strokeStyle = colours[j * (nx - 1) + i];
          ctx.fill();
          ctx.stroke();
        }
      }
      // contours: a point at fractional (i, j) is placed bilinearly between nodes
      const at = (fi, fj) => {
        const i = Math.min(nx - 2, Math.floor(fi)), j = Math.min(ny - 2, Math.floor(fj));
        const u = fi - i, v = fj - j;
        const a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
        return [
          (1 - u) * (1 - v) * px[a] + u * (1 - v) * px[b] + u * v * px[c] + (1 - u) * v * px[d],
          (1 - u) * (1 - v) * py[a] + u * (1 - v) * py[b] + u * v * py[c] + (1 - u) * v * py[d],
        ];
      };
      ctx.strokeStyle = "rgba(40, 30, 20, 0.45)";
      ctx.lineWidth = 0.8;
      ctx.beginPath();
      for (const [i0, j0, i1, j1] of segments) {
        const [x0, y0] = at(i0, j0), [x1, y1] = at(i1, j1);
        ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
      }
      ctx.stroke();
      canvas.style.visibility = "visible";
    },
  });
  const layer = new Layer();
  layer.contourStep = step;
  return layer;
}

// Terrain height at local (x, y) by bilinear interpolation of the grid; null outside.
export function heightAt(grid, xKm, yKm) {
  const xs = grid.x_km, ys = grid.y_km;
  const nx = xs.length, ny = ys.length;
  const fi = (xKm - xs[0]) / (xs[nx - 1] - xs[0]) * (nx - 1);
  const fj = (yKm - ys[0]) / (ys[ny - 1] - ys[0]) * (ny - 1);
  if (!(fi >= 0 && fj >= 0 && fi <= nx - 1 && fj <= ny - 1)) return null;
  const i = Math.min(nx - 2, Math.floor(fi)), j = Math.min(ny - 2, Math.floor(fj));
  const u = fi - i, v = fj - j, z = grid.z_m;
  return (1 - u) * (1 - v) * z[j][i] + u * (1 - v) * z[j][i + 1]
    + u * v * z[j + 1][i + 1] + (1 - u) * v * z[j + 1][i];
}
