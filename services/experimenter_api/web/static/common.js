// Shared by the dashboard and the survey page: calls to the experimenter service with a bearer
// token (never in a URL), and whether the service can be reached.

export class Unreachable extends Error {}

export class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

function detailOf(body) {
  if (body && typeof body.detail === "string") return body.detail;
  if (body && Array.isArray(body.detail)) {
    return body.detail.map((d) => `${(d.loc || []).join(".")}: ${d.msg}`).join("; ");
  }
  return JSON.stringify(body);
}

// fetch with the token; JSON in and out. Throws Unreachable when the service does not answer,
// ApiError with the service's message for a 4xx/5xx.
export async function call(token, method, path, body, { raw = false, timeoutMs = 15000 } = {}) {
  const headers = {};
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const ctl = new AbortController();
  const timer = setTimeout(() => ctl.abort(), timeoutMs);
  let r;
  try {
    r = await fetch(path, {
      method, headers, body: body === undefined ? undefined : JSON.stringify(body),
      cache: "no-store", signal: ctl.signal,
    });
  } catch (e) {
    throw new Unreachable(`the experimenter service does not answer (${e.message})`);
  } finally {
    clearTimeout(timer);
  }
  if (!r.ok) {
    let b = null;
    try { b = await r.json(); } catch { b = { detail: r.statusText }; }
    throw new ApiError(r.status, detailOf(b));
  }
  if (raw) return r;
  const type = r.headers.get("content-type") || "";
  return type.includes("application/json") ? r.json() : r.text();
}

// A random idempotency key (the API takes 8-64 of [A-Za-z0-9_-]).
export function newKey() {
  const a = new Uint8Array(16);
  crypto.getRandomValues(a);
  return Array.from(a, (b) => b.toString(16).padStart(2, "0")).join("");
}

export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

export function fmt(v, digits = 2) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (typeof v === "number") return v.toFixed(digits);
  return String(v);
}
