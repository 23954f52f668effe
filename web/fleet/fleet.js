// The fleet page: polls GET /api/v1/formations every 500 ms into the table (alive or gone by
// liveliness, state, vehicles, worst error, alarms) and sends Start / Stop per formation,
// which the fleet server signs and relays to its bridge.

import { call, describe, initToken } from "../js/api.js";

const $ = (id) => document.getElementById(id);
const ui = { snapshot: null, polls: 0 };
window.fleet = ui; // for the browser test and for people poking at it

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  for (const c of children) e.append(c);
  return e;
}

const fmt = (x, digits) => (x == null ? "–" : x.toFixed(digits));

// One row per formation, made once and updated in place on every poll, so that a button or
// a link keeps its element (a click is never lost to a re-render).
const rows = new Map();

function makeRow(name) {
  const link = el("a", { href: `formation.html?name=${encodeURIComponent(name)}`, id: `link-${name}` }, name);
  const start = el("button", { "data-action": "start", "data-formation": name, class: "primary", id: `start-${name}` }, "Start");
  const stop = el("button", { "data-action": "stop", "data-formation": name, class: "danger", id: `stop-${name}` }, "Stop");
  const dot = el("span", { class: "dot" });
  const aliveText = document.createTextNode("");
  const badge = el("span", { class: "badge", id: `state-${name}` });
  const reason = el("span", { class: "muted small" });
  const vehicles = el("td", { class: "mono" });
  const worst = el("td", { class: "mono" });
  const alarms = el("td", { class: "small" });
  const tr = el("tr", { "data-formation": name },
    el("td", {}, link),
    el("td", {}, dot, aliveText),
    el("td", {}, badge, reason),
    vehicles, worst, alarms,
    el("td", {}, el("span", { class: "actions" }, start, stop)));
  return { tr, start, stop, dot, aliveText, badge, reason, vehicles, worst, alarms };
}

function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

function updateRow(r, f) {
  const state = f.alive ? (f.state || "unknown") : "gone";
  r.tr.dataset.alive = String(f.alive);
  r.dot.className = `dot ${f.alive ? "ok" : "bad"}`;
  setText(r.aliveText, f.alive ? "alive" : "gone");
  r.badge.dataset.state = state;
  setText(r.badge, state);
  setText(r.reason, f.reason ? " " + f.reason.slice(0, 40) : "");
  r.reason.title = f.reason || "";
  setText(r.vehicles, `${f.vehicles}${f.armed ? ` · ${f.armed} armed` : ""}${f.lost ? ` · ${f.lost} lost` : ""}`);
  setText(r.worst, f.worst_error_m == null ? "–" : `${fmt(f.worst_error_m, 3)} m`);
  setText(r.alarms, f.alarms.length ? f.alarms.join(", ") : "none");
  r.start.disabled = !f.alive || !["idle", "stopped"].includes(f.state);
  r.stop.disabled = !f.alive;
}

function render(s) {
  ui.snapshot = s;
  const router = $("router");
  router.textContent = s.router_connected ? "router connected" : "router unreachable";
  router.dataset.state = s.router_connected ? "connected" : "gone";
  const alive = s.formations.filter((f) => f.alive).length;
  $("summary").textContent = `${alive} alive of ${s.formations.length} seen`;
  const tbody = document.querySelector("#formations tbody");
  if (!s.formations.length) {
    rows.clear();
    tbody.replaceChildren(el("tr", {}, el("td", { colspan: "7", class: "muted" }, "no formation seen yet")));
    return;
  }
  const order = s.formations.map((f) => {
    let r = rows.get(f.name);
    if (!r) {
      r = makeRow(f.name);
      rows.set(f.name, r);
    }
    updateRow(r, f);
    return r.tr;
  });
  const names = new Set(s.formations.map((f) => f.name));
  for (const name of [...rows.keys()]) if (!names.has(name)) rows.delete(name);
  // Re-order only when the order changed (moving a row would drop a click in flight).
  const current = [...tbody.children];
  if (current.length !== order.length || current.some((tr, i) => tr !== order[i])) {
    tbody.replaceChildren(...order);
  }
}

async function poll() {
  const r = await call("GET", "/formations");
  ui.polls += 1;
  if (r.ok) render(r.body);
  else { $("router").textContent = "fleet server offline"; $("router").dataset.state = "unknown"; }
}

async function action(name, formation) {
  const r = await call("POST", `/formations/${encodeURIComponent(formation)}/${name}`);
  const m = $("action-msg");
  m.textContent = r.ok ? `${formation}: ${name} accepted` : `${formation} ${name}: ${describe(r)}`;
  m.title = m.textContent;
  ui.last = { formation, name, status: r.status, body: r.body };
  poll();
}

function main() {
  initToken($("token"));
  document.querySelector("#formations").addEventListener("click", (ev) => {
    const b = ev.target.closest("button[data-action]");
    if (b && !b.disabled) action(b.dataset.action, b.dataset.formation);
  });
  poll();
  window.setInterval(poll, 500);
}

main();
