// The scenario's local frame <-> WGS84, as the server does it (mission_export.geodesy):
// a local point lies at geodesic distance hypot(x, y) from the origin at azimuth
// atan2(x, y) from north (azimuthal equidistant on the ellipsoid), solved with
// GeographicLib's geodesics (window.geodesic, vendored).

const WGS84 = () => window.geodesic.Geodesic.WGS84;

export class LocalFrame {
  constructor(origin) {
    this.lat0 = origin.lat_deg;
    this.lon0 = origin.lon_deg;
    this.alt0 = origin.alt_amsl_m;
  }

  // [x_km, y_km] -> [lat_deg, lon_deg]
  toLatLon(xKm, yKm) {
    const s = Math.hypot(xKm, yKm) * 1000;
    if (s === 0) return [this.lat0, this.lon0];
    const azi = Math.atan2(xKm, yKm) * 180 / Math.PI;
    const g = WGS84().Direct(this.lat0, this.lon0, azi, s);
    // continuous around the origin's longitude (Leaflet takes any longitude), so a
    // scenario across the antimeridian is not torn apart
    const d = ((g.lon2 - this.lon0 + 540) % 360 + 360) % 360 - 180;
    return [g.lat2, this.lon0 + d];
  }

  // [lat_deg, lon_deg] -> [x_km, y_km]
  toLocal(lat, lon) {
    if (lat === this.lat0 && lon === this.lon0) return [0, 0];
    const g = WGS84().Inverse(this.lat0, this.lon0, lat, lon);
    const azi = g.azi1 * Math.PI / 180;
    const s = g.s12 / 1000;
    return [s * Math.sin(azi), s * Math.cos(azi)];
  }

  latLngs(pointsKm) {
    return pointsKm.map((p) => this.toLatLon(p[0], p[1]));
  }
}

export function formatLatLon(lat, lon) {
  const ns = lat >= 0 ? "N" : "S";
  const ew = lon >= 0 ? "E" : "W";
  return `${Math.abs(lat).toFixed(6)}° ${ns}, ${Math.abs(lon).toFixed(6)}° ${ew}`;
}
