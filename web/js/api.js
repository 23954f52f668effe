// The API client: JSON over fetch with the bearer token, and the telemetry WebSocket.
//
// The token comes from `?token=` in the URL (the service prints such a URL at start) or from
// the field the user pastes it into; it is kept in sessionStorage for this tab only and
// removed from the address bar.

const BASE = "/api/v1";
const KEY = "bridge.token";

let token = "";

/** The token now (the fleet's formation page puts it on its own WebSocket). */
export function currentToken() {
  return token;
}

/** Reads the token from the URL or the tab's storage and binds the input field to it. */
export function initToken(input) {
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    token = fromUrl;
    url.searchParams.delete("token");
    window.history.replaceState(null, "", url.pathname + url.search + url.hash);
  } else {
    token = window.sessionStorage.getItem(KEY) || "";
  }
  window.sessionStorage.setItem(KEY, token);
  input.value = token;
  input.addEventListener("input", () => {
    token = input.value.trim();
    window.sessionStorage.setItem(KEY, token);
  });
}

/**
 * Calls the API. Resolves to { ok, status, body } where body is the parsed JSON (an error is
 * { error, field }); never rejects: a network failure is status 0.
 */
export async function call(method, path, body) {
  const headers = {};
  if (method !== "GET") headers["Authorization"] = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  try {
    const resp = await fetch(BASE + path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      cache: "no-store",
    });
    let parsed = null;
    try { parsed = await resp.json(); } catch { parsed = null; }
    return { ok: resp.ok, status: resp.status, body: parsed };
  } catch (e) {
    return { ok: false, status: 0, body: { error: `network error: ${e.message}`, field: null } };
  }
}

/** Plain words for a failed call: "422 altitude: -5 m is not in (0, 120] m". */
export function describe(result) {
  if (result.ok) return "ok";
  const b = result.body || {};
  const what = b.error || "no details";
  if (result.status === 401) return "401: missing or wrong token (paste it in the Token field)";
  return `${result.status || "offline"}${b.field ? " " + b.field : ""}: ${what}`;
}

/**
 * Follows the telemetry WebSocket, reconnecting with back-off; calls onFrame(frame) per frame
 * and onLive(bool) when the connection opens or closes.
 */
export function telemetry(onFrame, onLive) {
  let delay = 500;
  const open = () => {
    const proto = window.location.protocol === "https:" ? "wss:" : "ws:";
    // Browsers cannot set headers on a WebSocket: the token goes in the query.
    const q = token ? `?token=${encodeURIComponent(token)}` : "";
    const ws = new WebSocket(`${proto}//${window.location.host}${BASE}/telemetry${q}`);
    ws.onopen = () => { delay = 500; onLive(true); };
    ws.onmessage = (ev) => {
      try { onFrame(JSON.parse(ev.data)); } catch (e) { console.warn("bad frame", e); }
    };
    ws.onclose = () => {
      onLive(false);
      window.setTimeout(open, delay);
      delay = Math.min(delay * 2, 5000);
    };
    ws.onerror = () => ws.close();
  };
  open();
}
