// The terrain the server computes from the scenario's terrain model (GET .../terrain):
// shaded relief (hypsometric tint x hill shade) with contour lines, drawn on a canvas
// above the map, placed through the local frame (azimuthal equidistant) where the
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
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= raw * 0.9) return m * p;
  return 10 * p;
}

// The relief as an image, one pixel per grid node (row j = y_km[j]): the tint of the
// node's height times a hill shade lit from the north-west.
function reliefImage(grid) {
  const { x_km: xs, y_km: ys, z_m: z, z_min_m: lo, z_max_m: hi } = grid;
  const nx = xs.length, ny = ys.length;
  const span = hi - lo || 1;
  const dx = (xs[nx - 1] - xs[0]) / (nx - 1) * 1000;
  const dy = (ys[ny - 1] - ys[0]) / (ny - 1) * 1000;
  // heights exaggerated so that gentle relief shows: a 100 km square with 300 m hills
  // is otherwise flat to the eye
  const extent = Math.max(dx * (nx - 1), dy * (ny - 1));
  const exaggeration = Math.min(50, Math.max(1, extent / span / 20));
  const lx = -0.5, ly = 0.5, lz = Math.SQRT1_2; // from azimuth 315 deg, 45 deg up
  const canvas = document.createElement("canvas");
  canvas.width = nx;
  canvas.height = ny;
  const ctx = canvas.getContext("2d");
  const image = ctx.createImageData(nx, ny);
  const px = image.data;
  for (let j = 0; j < ny; j++) {
    const jm = Math.max(0, j - 1), jp = Math.min(ny - 1, j + 1);
    for (let i = 0; i < nx; i++) {
      const im = Math.max(0, i - 1), ip = Math.min(nx - 1, i + 1);
      const gx = (z[j][ip] - z[j][im]) / ((ip - im) * dx) * exaggeration;
      const gy = (z[jp][i] - z[jm][i]) / ((jp - jm) * dy) * exaggeration;
      const shade = Math.max(0, (-gx * lx - gy * ly + lz) / Math.hypot(gx, gy, 1));
      const [r, g, b] = rampColour((z[j][i] - lo) / span);
      const k = 0.55 + 0.6 * shade;
      const o = 4 * (j * nx + i);
      px[o] = Math.min(255, r * k);
      px[o + 1] = Math.min(255, g * k);
      px[o + 2] = Math.min(255, b * k);
      px[o + 3] = 255;
    }
  }
  ctx.putImageData(image, 0, 0);
  return canvas;
}

// Marching squares: contour segments in grid index space, flat [i0, j0, i1, j1, ...]
function contourSegments(grid, step) {
  const z = grid.z_m, ny = z.length, nx = z[0].length;
  const segs = [];
  if (!step) return segs;
  const first = Math.ceil(grid.z_min_m / step) * step;
  const edge = (level, a, b, ia, ja, ib, jb, out) => {
    if ((a < level) !== (b < level)) {
      const u = (level - a) / (b - a);
      out.push(ia + u * (ib - ia), ja + u * (jb - ja));
    }
  };
  const pts = [];
  for (let j = 0; j < ny - 1; j++) {
    for (let i = 0; i < nx - 1; i++) {
      const a = z[j][i], b = z[j][i + 1], c = z[j + 1][i + 1], d = z[j + 1][i];
      const lo = Math.min(a, b, c, d), hi = Math.max(a, b, c, d);
      for (let level = Math.max(first, Math.ceil(lo / step) * step); level < hi; level += step) {
        pts.length = 0;
        edge(level, a, b, i, j, i + 1, j, pts);
        edge(level, b, c, i + 1, j, i + 1, j + 1, pts);
        edge(level, c, d, i + 1, j + 1, i, j + 1, pts);
        edge(level, d, a, i, j + 1, i, j, pts);
        for (let k = 0; k + 3 < pts.length; k += 4) segs.push(pts[k], pts[k + 1], pts[k + 2], pts[k + 3]);
      }
    }
  }
  return segs;
}

// An exact (GeographicLib) mesh of at most MESH x MESH nodes over the grid; the relief
// image is drawn one mesh cell at a time with the affine map of the cell's corners.
// The projection is smooth: over a mesh cell of a 100 km square (3 km) the affine
// approximation is off by metres at most, far below a screen pixel.
const MESH = 33;

function exactMesh(grid, frame) {
  const xs = grid.x_km, ys = grid.y_km, nx = xs.length, ny = ys.length;
  const mx = Math.min(nx, MESH), my = Math.min(ny, MESH);
  const latlngs = [];
  for (let b = 0; b < my; b++) {
    const y = ys[0] + (ys[ny - 1] - ys[0]) * b / (my - 1);
    for (let a = 0; a < mx; a++) latlngs.push(frame.toLatLon(xs[0] + (xs[nx - 1] - xs[0]) * a / (mx - 1), y));
  }
  return { mx, my, latlngs };
}

export function makeTerrainLayer(grid, frame, { opacity = 1 } = {}) {
  const nx = grid.x_km.length, ny = grid.y_km.length;
  const image = reliefImage(grid);
  const mesh = exactMesh(grid, frame);
  const { mx, my } = mesh;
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
      const px = new Float64Array(mx * my), py = new Float64Array(mx * my);
      mesh.latlngs.forEach((ll, k) => {
        const p = map.latLngToContainerPoint(ll);
        px[k] = p.x; py[k] = p.y;
      });
      // image pixel (i, j) is node (i, j): node coordinates run from pixel centre to centre
      const sw = (nx - 1) / (mx - 1), sh = (ny - 1) / (my - 1);
      ctx.imageSmoothingEnabled = true;
      // each cell drawn with a margin of half a node on every side (source and
      // destination alike, so it stays registered): neighbours overlap and no
      // antialiased seam shows the background
      const m = 0.5, mu = m / sw, mv = m / sh;
      for (let b = 0; b < my - 1; b++) {
        for (let a = 0; a < mx - 1; a++) {
          const k00 = b * mx + a, k10 = k00 + 1, k01 = k00 + mx;
          ctx.setTransform(ratio * (px[k10] - px[k00]), ratio * (py[k10] - py[k00]),
            ratio * (px[k01] - px[k00]), ratio * (py[k01] - py[k00]),
            ratio * px[k00], ratio * py[k00]);
          ctx.drawImage(image, 0.5 + a * sw - m, 0.5 + b * sh - m, sw + 2 * m, sh + 2 * m,
            -mu, -mv, 1 + 2 * mu, 1 + 2 * mv);
        }
      }
      ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
      // contours: a point at fractional node (fi, fj) is placed bilinearly on the mesh
      const at = (fi, fj) => {
        const fa = fi / sw, fb = fj / sh;
        const a = Math.min(mx - 2, Math.floor(fa)), b = Math.min(my - 2, Math.floor(fb));
        const u = fa - a, v = fb - b;
        const k00 = b * mx + a, k10 = k00 + 1, k01 = k00 + mx, k11 = k01 + 1;
        return [
          (1 - u) * (1 - v) * px[k00] + u * (1 - v) * px[k10] + (1 - u) * v * px[k01] + u * v * px[k11],
          (1 - u) * (1 - v) * py[k00] + u * (1 - v) * py[k10] + (1 - u) * v * py[k01] + u * v * py[k11],
        ];
      };
      ctx.strokeStyle = "rgba(40, 30, 20, 0.45)";
      ctx.lineWidth = 0.8;
      ctx.beginPath();
      for (let k = 0; k < segments.length; k += 4) {
        const [x0, y0] = at(segments[k], segments[k + 1]);
        const [x1, y1] = at(segments[k + 2], segments[k + 3]);
        ctx.moveTo(x0, y0);
        ctx.lineTo(x1, y1);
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
