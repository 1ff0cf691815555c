// Talking to the service: JSON in, JSON out, errors as ApiError with the API's lines.

export class ApiError extends Error {
  // status: HTTP status (0: the service could not be reached); errors: the API's
  // "field.path: reason" lines (422), detail: its one-line reason.
  constructor(status, detail, errors = []) {
    super(detail);
    this.status = status;
    this.detail = detail;
    this.errors = errors;
  }
}

async function problemOf(response) {
  let body = null;
  try { body = await response.json(); } catch { /* not JSON */ }
  const detail = body && typeof body.detail === "string" ? body.detail : response.statusText;
  const errors = body && Array.isArray(body.errors) ? body.errors.map(String) : [];
  return new ApiError(response.status, detail || `HTTP ${response.status}`, errors);
}

export async function request(method, url, { body, headers = {}, signal } = {}) {
  const init = { method, headers: { Accept: "application/json", ...headers }, signal };
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    init.headers["Content-Type"] = "application/json";
  }
  let response;
  try {
    response = await fetch(url, init);
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, `the service did not answer (${err.message})`);
  }
  if (!response.ok) throw await problemOf(response);
  return response.status === 204 ? null : response.json();
}

export const getJSON = (url, opts) => request("GET", url, opts);
export const postJSON = (url, body, opts) => request("POST", url, { ...opts, body });
export const del = (url, opts) => request("DELETE", url, opts);

// "fleet.0.speed_mps: vmin 60.0 m/s is greater than vmax 40.0 m/s" -> [path, reason]
export function splitErrorLine(line) {
  const m = /^([A-Za-z0-9_.\-]+): (.*)$/s.exec(line);
  return m ? [m[1], m[2]] : ["", line];
}

// Words for an HTTP failure, for the operator.
export function describe(err) {
  if (!(err instanceof ApiError)) return String(err && err.message || err);
  const what = {
    0: "The service cannot be reached",
    400: "The request was malformed",
    401: "The upload needs the token",
    403: "The token is wrong",
    404: "Not found",
    409: "Not possible now",
    413: "The scenario is too large",
    415: "Wrong content type",
    422: "The input is invalid",
    429: "The planner queue is full",
    502: "The upload failed",
    503: "The service cannot do this now",
  }[err.status] || `The service answered ${err.status}`;
  return `${what}: ${err.detail}`;
}
