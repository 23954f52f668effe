// The dashboard's entry point: polls GET /status and /faults, follows the telemetry
// WebSocket into the plots and the top view, and wires the buttons and forms to the API.

import { call, describe, initToken, telemetry } from "./api.js";
import { TimePlot } from "./plot.js";
import { TopView } from "./topview.js";
import {
  clearSimForm, fillFormation, markField, readFormation, readSimFaults, renderFaults, renderLinks,
  usvName,
} from "./panels.js";

const $ = (id) => document.getElementById(id);
const WINDOW_S = 60;

const funnel = (axis, canvas) => new TimePlot(canvas, {
  label: `${axis}`,
  window: WINDOW_S,
  series: [
    { key: "e", name: `e${axis}`, color: "#1f6feb", width: 1.8 },
    { key: "up", name: "+p", color: "#c62828", dash: [4, 3], width: 1.2 },
    { key: "lo", name: "−p", color: "#c62828", dash: [4, 3], width: 1.2, legend: false },
  ],
  band: ["lo", "up", "rgba(198, 40, 40, 0.07)"],
  minSpan: 0.2,
});

const plots = {
  x: funnel("x", $("plot-ex")),
  y: funnel("y", $("plot-ey")),
  z: funnel("z", $("plot-ez")),
  // no label: the legend (one name per boat) takes the width
  usv: new TimePlot($("plot-usv"), { window: WINDOW_S, minSpan: 0.1 }),
  alt: new TimePlot($("plot-alt"), {
    label: "altitude",
    window: WINDOW_S,
    includeZero: false,
    minSpan: 1,
    series: [
      { key: "alt", name: "altitude", color: "#d9480f", width: 1.8 },
      { key: "target", name: "target", color: "#6b7785", dash: [4, 3], width: 1.2 },
    ],
  }),
};
const top = new TopView($("topview"));

const ui = { state: "unknown", simulated: false, formation: null, frames: 0, last: null, top };
window.dashboard = ui; // for the browser test and for people poking at it

// ---------------------------------------------------------------- telemetry

function onFrame(f) {
  ui.frames += 1;
  ui.last = f;
  top.update(f);
  if (f.uav) {
    ["x", "y", "z"].forEach((a, k) => {
      const p = f.uav.funnel[k];
      plots[a].push(f.t_s, { e: f.uav.error[k], up: p, lo: -p });
    });
    plots.alt.push(f.t_s, { alt: f.uav.position[2], target: f.uav.target[2] });
  }
  const norms = {};
  (f.usvs || []).forEach((u, i) => {
    const key = `u${i}`;
    plots.usv.ensure(key, usvName(i));
    norms[key] = u.error_m;
  });
  plots.usv.push(f.t_s, norms);
  dirty = true;
}

let dirty = true;
function frameLoop() {
  if (dirty) {
    dirty = false;
    for (const p of Object.values(plots)) p.draw();
    top.draw();
  }
  window.requestAnimationFrame(frameLoop);
}

// ---------------------------------------------------------------- polling

const ENABLED = {
  start: ["idle", "stopped"],
  hold: ["preparing", "running"],
  resume: ["holding"],
  stop: ["preparing", "running", "holding"],
};

function renderStatus(s) {
  ui.state = s.state;
  const badge = $("state");
  badge.textContent = s.state;
  badge.dataset.state = s.state;
  $("reason").textContent = s.reason || "";
  $("reason").title = s.reason || "";
  $("clock").textContent = `t ${s.t_s.toFixed(1)} s · loop ${s.control_rate_hz.toFixed(0)} Hz`;
  for (const [action, states] of Object.entries(ENABLED)) {
    $(`btn-${action}`).disabled = !states.includes(s.state);
  }
  if (s.simulated !== ui.simulated) {
    ui.simulated = s.simulated;
    $("sim-card").hidden = !s.simulated;
  }
  renderLinks(s);
  if (!ui.frames) { top.updateFromStatus(s); dirty = true; }
}

async function poll() {
  const [status, faults] = await Promise.all([call("GET", "/status"), call("GET", "/faults")]);
  if (status.ok) renderStatus(status.body);
  else { $("state").textContent = "offline"; $("state").dataset.state = "unknown"; }
  if (faults.ok) renderFaults(faults.body);
}

async function loadFormation() {
  const r = await call("GET", "/formation");
  if (r.ok) {
    ui.formation = r.body;
    fillFormation(r.body);
    markField($("formation-form"), null);
  }
  return r;
}

// ---------------------------------------------------------------- actions

function say(id, result, okText) {
  const m = $(id);
  m.textContent = result.ok ? okText : describe(result);
  m.className = `msg small ${result.ok ? "ok" : "error"}`;
}

async function action(name) {
  const r = await call("POST", `/mission/${name}`);
  const m = $("action-msg");
  m.textContent = r.ok ? "" : `${name}: ${describe(r)}`;
  m.title = m.textContent;
  poll();
}

async function applyFormation(ev) {
  ev.preventDefault();
  const count = ui.formation ? ui.formation.usv_offsets.length : 0;
  // The editor shows the offsets and the altitude; the formation's other members (its axes,
  // its minimum separation) are kept as they are, not reset to the API's defaults.
  const body = { ...(ui.formation || {}), ...readFormation(count) };
  const r = await call("PUT", "/formation", body);
  say("formation-msg", r, "sent: the boats re-form");
  markField($("formation-form"), r.ok ? null : r.body && r.body.field);
  if (r.ok) ui.formation = body;
}

async function injectFaults(ev) {
  ev.preventDefault();
  const r = await call("POST", "/sim/faults", readSimFaults());
  say("sim-msg", r, "injected");
  markField($("sim-form"), r.ok ? null : r.body && r.body.field);
}

async function clearFaults() {
  clearSimForm();
  const r = await call("POST", "/sim/faults", readSimFaults());
  say("sim-msg", r, "faults cleared");
  markField($("sim-form"), null);
}

// ---------------------------------------------------------------- start-up

function main() {
  initToken($("token"));
  for (const b of document.querySelectorAll("[data-action]")) {
    b.addEventListener("click", () => action(b.dataset.action));
  }
  $("formation-form").addEventListener("submit", applyFormation);
  $("formation-reset").addEventListener("click", loadFormation);
  $("sim-form").addEventListener("submit", injectFaults);
  $("sim-clear").addEventListener("click", clearFaults);
  telemetry(onFrame, (live) => {
    $("live").dataset.live = String(live);
    $("live").textContent = live ? "live" : "offline";
  });
  loadFormation();
  poll();
  window.setInterval(poll, 500);
  window.addEventListener("resize", () => { dirty = true; });
  window.requestAnimationFrame(frameLoop);
}

main();
