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

function row(f) {
  const state = f.alive ? (f.state || "unknown") : "gone";
  const link = el("a", { href: `formation.html?name=${encodeURIComponent(f.name)}`, id: `link-${f.name}` }, f.name);
  const start = el("button", { "data-action": "start", "data-formation": f.name, class: "primary", id: `start-${f.name}` }, "Start");
  const stop = el("button", { "data-action": "stop", "data-formation": f.name, class: "danger", id: `stop-${f.name}` }, "Stop");
  start.disabled = !f.alive || !["idle", "stopped"].includes(f.state);
  stop.disabled = !f.alive;
  const badge = el("span", { class: "badge", "data-state": state, id: `state-${f.name}` }, state);
  const vehicles = `${f.vehicles}${f.armed ? ` · ${f.armed} armed` : ""}${f.lost ? ` · ${f.lost} lost` : ""}`;
  return el("tr", { "data-formation": f.name, "data-alive": String(f.alive) },
    el("td", {}, link),
    el("td", {}, el("span", { class: `dot ${f.alive ? "ok" : "bad"}` }), f.alive ? "alive" : "gone"),
    el("td", {}, badge, f.reason ? el("span", { class: "muted small", title: f.reason }, " " + f.reason.slice(0, 40)) : ""),
    el("td", { class: "mono" }, vehicles),
    el("td", { class: "mono" }, f.worst_error_m == null ? "–" : `${fmt(f.worst_error_m, 3)} m`),
    el("td", { class: "small" }, f.alarms.length ? f.alarms.join(", ") : "none"),
    el("td", {}, el("span", { class: "actions" }, start, stop)));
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
    tbody.replaceChildren(el("tr", {}, el("td", { colspan: "7", class: "muted" }, "no formation seen yet")));
    return;
  }
  tbody.replaceChildren(...s.formations.map(row));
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
