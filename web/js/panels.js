// The dashboard's panels built from the API's JSON: the fault panel (estimates against the
// thresholds, alarms in plain words, USV disturbance estimates), the link table, the
// formation editor and the fault-injection form.

const AXES = ["x", "y", "z"];

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k === "style") e.style.cssText = v;
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

const num = (v, d = 3) => (Number.isFinite(v) ? v.toFixed(d) : "–");
const clamp01 = (v) => Math.min(1, Math.max(0, v));

/** A meter 0..1 with a threshold mark (efficiency). */
function rhoMeter(value, threshold) {
  const bad = value < threshold;
  return el("div", { class: "meter-row" },
    el("div", { class: "meter", title: `threshold ${threshold}` },
      el("div", { class: `fill${bad ? " bad" : ""}`, style: `left:0;width:${clamp01(value) * 100}%` }),
      el("div", { class: "mark", style: `left:calc(${clamp01(threshold) * 100}% - 1px)` })),
    el("span", { class: `val mono${bad ? " bad" : ""}` }, num(value)));
}

/** A symmetric meter -2T..2T around zero with marks at +-T (bias). */
function biasMeter(value, threshold) {
  const range = Math.max(threshold * 2, Math.abs(value), 1e-9);
  const pos = (v) => 50 + (v / range) * 50;
  const bad = Math.abs(value) > threshold;
  const a = pos(Math.min(0, value));
  const b = pos(Math.max(0, value));
  return el("div", { class: "meter-row" },
    el("div", { class: "meter", title: `threshold ±${threshold} N` },
      el("div", { class: "zero" }),
      el("div", { class: `fill${bad ? " bad" : ""}`, style: `left:${a}%;width:${b - a}%` }),
      el("div", { class: "mark", style: `left:calc(${pos(-threshold)}% - 1px)` }),
      el("div", { class: "mark", style: `left:calc(${pos(threshold)}% - 1px)` })),
    el("span", { class: `val mono${bad ? " bad" : ""}` }, num(value)));
}

/** An alarm in plain words, with the time it started if the message does not say. */
function alarmText(a) {
  const since = Number.isFinite(a.since_s) && !/\bsince\b/.test(a.message)
    ? ` since ${a.since_s.toFixed(1)} s` : "";
  return a.message + since;
}

/** GET /faults -> the fault panel. */
export function renderFaults(report) {
  const u = report.uav || {};
  const tbody = document.querySelector("#fault-axes tbody");
  tbody.replaceChildren(...AXES.map((axis, k) => {
    const sum = (u.c_plus_d_hat || [])[k];
    return el("tr", { "data-axis": axis },
      el("th", {}, axis),
      el("td", {}, rhoMeter((u.rho_hat || [])[k], u.rho_threshold ?? 0.95)),
      el("td", {},
        biasMeter(sum, u.bias_threshold ?? 1),
        el("div", { class: "sub mono" }, `ĉ ${num((u.c_hat || [])[k])} · d̂ ${num((u.d_hat || [])[k])}`)));
  }));
  const alarms = document.getElementById("alarms");
  const list = report.alarms || [];
  alarms.replaceChildren(...(list.length
    ? list.map((a) => el("li", { "data-id": a.id, title: a.id }, alarmText(a)))
    : [el("li", { class: "ok" }, "no alarms")]));
  const dist = document.querySelector("#usv-dist tbody");
  dist.replaceChildren(...(report.usvs || []).map((s) => el("tr", {},
    el("td", {}, usvName(s.index)),
    el("td", { class: "mono" }, s.d_hat_p.map((v) => num(v, 2)).join(", ")),
    el("td", { class: "mono" }, s.d_hat_v.map((v) => num(v, 2)).join(", ")))));
}

/**
 * A boat's name from its formation index: the JSON's `index` counts from 0, the names from 1
 * as everywhere else (CSV columns usv1_*, the plots): index 0 is "USV 1 (leader)".
 */
export function usvName(index) {
  if (index == null) return "USV ?";
  return index === 0 ? "USV 1 (leader)" : `USV ${index + 1}`;
}

function vehicleName(v) {
  if (v.kind === "uav") return `UAV (${v.sysid})`;
  return `${usvName(v.index)} (${v.sysid})`;
}

/** GET /status -> the link table. */
export function renderLinks(status) {
  const tbody = document.querySelector("#links tbody");
  const vs = status.vehicles || [];
  if (!vs.length) {
    tbody.replaceChildren(el("tr", {}, el("td", { colspan: "6", class: "muted" }, "no vehicles yet")));
    return;
  }
  tbody.replaceChildren(...vs.map((v) => {
    const l = v.link || {};
    const age = l.heartbeat_age_s;
    const health = l.lost || !l.connected ? "bad" : age == null || age > 3 ? "warn" : "ok";
    const word = l.lost ? "lost" : !l.connected ? "down" : health === "ok" ? "ok" : "stale";
    return el("tr", { title: l.endpoint || "" },
      el("td", {}, vehicleName(v)),
      el("td", {}, `${v.mode || "–"}${v.armed ? " · armed" : ""}`),
      el("td", {}, el("span", { class: `dot ${health}` }), word),
      el("td", { class: "mono" }, age == null ? "never" : `${age.toFixed(1)} s`),
      el("td", { class: "mono" }, `${num(l.message_rate_hz, 0)}/s`),
      el("td", { class: "mono" }, String(l.dropped ?? 0)));
  }));
}

/** Builds the formation editor's rows for `formation`. */
export function fillFormation(formation) {
  const rows = formation.usv_offsets.map((o, i) => el("tr", {},
    el("th", {}, usvName(i)),
    el("td", {}, el("input", { type: "number", step: "0.5", id: `off-${i}-n`, "data-field": `usv_offsets[${i}][0]`, value: String(o[0]) })),
    el("td", {}, el("input", { type: "number", step: "0.5", id: `off-${i}-e`, "data-field": `usv_offsets[${i}][1]`, value: String(o[1]) }))));
  rows.push(el("tr", {},
    el("th", {}, "UAV offset"),
    el("td", {}, el("input", { type: "number", step: "0.5", id: "uav-n", "data-field": "uav_offset[0]", value: String(formation.uav_offset[0]) })),
    el("td", {}, el("input", { type: "number", step: "0.5", id: "uav-e", "data-field": "uav_offset[1]", value: String(formation.uav_offset[1]) }))));
  rows.push(el("tr", {},
    el("th", {}, "UAV altitude (m)"),
    el("td", {}, el("input", { type: "number", step: "0.5", id: "altitude", "data-field": "altitude", value: String(formation.altitude) })),
    el("td", {})));
  document.getElementById("offsets").replaceChildren(...rows);
}

const val = (id) => {
  const s = document.getElementById(id).value.trim();
  return s === "" ? NaN : Number(s);
};

/** Reads the editor back into a FormationDef (numbers as typed; the API validates). */
export function readFormation(count) {
  const usv_offsets = [];
  for (let i = 0; i < count; i += 1) usv_offsets.push([val(`off-${i}-n`), val(`off-${i}-e`)]);
  return { usv_offsets, uav_offset: [val("uav-n"), val("uav-e")], altitude: val("altitude") };
}

/** Marks the input the API named in its error (field paths like `usv_offsets[2]`). */
export function markField(form, field) {
  for (const input of form.querySelectorAll("input")) {
    const f = input.dataset.field || "";
    input.classList.toggle("invalid", !!field && (f === field || f.startsWith(field + "[")));
  }
}

/** Reads the fault-injection form into a SimFaults body. */
export function readSimFaults() {
  return {
    uav_efficiency: AXES.map((a) => val(`eff-${a}`)),
    uav_bias: AXES.map((a) => val(`bias-${a}`)),
  };
}

/** Resets the fault-injection form to no fault. */
export function clearSimForm() {
  for (const a of AXES) {
    document.getElementById(`eff-${a}`).value = "1";
    document.getElementById(`bias-${a}`).value = "0";
  }
}
