// One formation's page on the fleet server: its latest status and alarms (polled), its live
// telemetry over the broker (the fleet server's WebSocket) into the top view and the error
// plot, and its commands, signed and relayed by the fleet server.

import { call, currentToken, describe, initToken } from "../js/api.js";
import { TimePlot } from "../js/plot.js";
import { TopView } from "../js/topview.js";
import { renderLinks, usvName } from "../js/panels.js";

const $ = (id) => document.getElementById(id);
const name = new URL(window.location.href).searchParams.get("name") || "";
const path = `/formations/${encodeURIComponent(name)}`;
const top = new TopView($("topview"));
const plot = new TimePlot($("plot-err"), { window: 60, minSpan: 0.1 });
const ui = { name, frames: 0, last: null, state: "unknown" };
window.formation = ui; // for the browser test

const ENABLED = {
  start: ["idle", "stopped"],
  hold: ["preparing", "running"],
  resume: ["holding"],
  stop: ["preparing", "running", "holding"],
};

let dirty = true;
function onFrame(f) {
  ui.frames += 1;
  ui.last = f;
  top.update(f);
  const errs = {};
  (f.usvs || []).forEach((u, i) => {
    plot.ensure(`u${i}`, usvName(i));
    errs[`u${i}`] = u.error_m;
  });
  if (f.uav) {
    plot.ensure("uav", "UAV");
    errs.uav = Math.hypot(...f.uav.error);
  }
  plot.push(f.t_s, errs);
  dirty = true;
}

function frameLoop() {
  if (dirty) { dirty = false; plot.draw(); top.draw(); }
  window.requestAnimationFrame(frameLoop);
}

function follow() {
  let delay = 500;
  const open = () => {
    const t = currentToken();
    const q = t ? `?token=${encodeURIComponent(t)}` : "";
    const ws = new WebSocket(`ws://${window.location.host}/api/v1${path}/telemetry${q}`);
    ws.onopen = () => { delay = 500; $("live").dataset.live = "true"; $("live").textContent = "live"; };
    ws.onmessage = (ev) => { try { onFrame(JSON.parse(ev.data)); } catch (e) { console.warn(e); } };
    ws.onclose = () => {
      $("live").dataset.live = "false"; $("live").textContent = "offline";
      window.setTimeout(open, delay);
      delay = Math.min(delay * 2, 5000);
    };
    ws.onerror = () => ws.close();
  };
  open();
}

function renderAlarms(ids, faults) {
  const ul = $("alarms");
  const messages = new Map(((faults && faults.alarms) || []).map((a) => [a.id, a.message]));
  if (!ids.length) { ul.replaceChildren(Object.assign(document.createElement("li"), { className: "ok", textContent: "no alarms" })); return; }
  ul.replaceChildren(...ids.map((id) => Object.assign(document.createElement("li"), { textContent: messages.get(id) || id })));
}

async function poll() {
  const r = await call("GET", path);
  if (!r.ok) { $("state").textContent = r.status === 404 ? "unknown" : "offline"; return; }
  const { summary, status, faults } = r.body;
  const state = summary.alive ? (summary.state || "unknown") : "gone";
  ui.state = state;
  $("state").textContent = state;
  $("state").dataset.state = state;
  $("alive").textContent = summary.alive ? "alive" : "gone";
  $("alive").dataset.live = String(summary.alive);
  $("reason").textContent = summary.reason || "";
  for (const [a, states] of Object.entries(ENABLED)) {
    $(`btn-${a}`).disabled = !summary.alive || !states.includes(summary.state);
  }
  if (status) {
    renderLinks(status);
    if (!ui.frames) { top.updateFromStatus(status); dirty = true; }
    const area = $("formation-json");
    if (!area.value) {
      const n = status.vehicles.filter((v) => v.kind === "usv").length;
      const offsets = Array.from({ length: n }, (_, i) => [0, 2 * i]);
      area.value = JSON.stringify({ usv_offsets: offsets, uav_offset: [0, 0], altitude: 5 });
    }
  }
  renderAlarms(summary.alarms, faults);
}

async function action(a) {
  const r = await call("POST", `${path}/${a}`);
  $("action-msg").textContent = r.ok ? "" : `${a}: ${describe(r)}`;
  poll();
}

async function applyFormation(ev) {
  ev.preventDefault();
  let body;
  try { body = JSON.parse($("formation-json").value); } catch (e) {
    $("formation-msg").textContent = `not JSON: ${e.message}`;
    $("formation-msg").className = "msg small error";
    return;
  }
  const r = await call("PUT", `${path}/formation`, body);
  $("formation-msg").textContent = r.ok ? "sent: the boats re-form" : describe(r);
  $("formation-msg").className = `msg small ${r.ok ? "ok" : "error"}`;
}

function main() {
  document.title = `${name} · formation`;
  $("name").textContent = name;
  initToken($("token"));
  for (const b of document.querySelectorAll("[data-action]")) {
    b.addEventListener("click", () => action(b.dataset.action));
  }
  $("formation-form").addEventListener("submit", applyFormation);
  follow();
  poll();
  window.setInterval(poll, 500);
  window.addEventListener("resize", () => { dirty = true; });
  window.requestAnimationFrame(frameLoop);
}

main();
