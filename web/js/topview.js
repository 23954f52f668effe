// The top view on a <canvas>: north up, east right, metres. Draws the boats (oriented by yaw)
// with their trails, the formation's desired points joined into its shape, the UAV with its
// trail and its target, a grid with a scale, and a north arrow. The view follows the fleet,
// growing at once and shrinking slowly so it does not jitter.

import { fitCanvas, niceStep } from "./plot.js";

const TRAIL = 400;

export class TopView {
  constructor(canvas) {
    this.canvas = canvas;
    this.boats = new Map(); // sysid -> { pos, yaw, desired, trail, index }
    this.uav = null; // { pos, target, trail }
    this.view = null; // { n, e, span }
  }

  /** Takes one telemetry frame. */
  update(frame) {
    const seen = new Set();
    (frame.usvs || []).forEach((u, i) => {
      seen.add(u.sysid);
      let b = this.boats.get(u.sysid);
      if (!b) { b = { trail: [] }; this.boats.set(u.sysid, b); }
      b.index = i;
      b.fromFrames = true;
      b.pos = u.position_ned;
      b.yaw = u.yaw;
      b.desired = u.desired_ned;
      b.error = u.error_m;
      pushTrail(b.trail, u.position_ned);
    });
    for (const id of [...this.boats.keys()]) if (!seen.has(id)) this.boats.delete(id);
    if (frame.uav) {
      if (!this.uav) this.uav = { trail: [] };
      this.uav.pos = frame.uav.position;
      this.uav.target = frame.uav.target;
      pushTrail(this.uav.trail, frame.uav.position);
    }
  }

  /** Without telemetry (before a mission), places the vehicles from GET /status. */
  updateFromStatus(status) {
    for (const v of status.vehicles || []) {
      if (!v.position_ned) continue;
      if (v.kind === "usv") {
        let b = this.boats.get(v.sysid);
        if (!b) { b = { trail: [] }; this.boats.set(v.sysid, b); }
        if (b.fromFrames) continue;
        b.index = v.index;
        b.pos = [v.position_ned[0], v.position_ned[1]];
        b.yaw = v.yaw || 0;
      } else if (!this.uav) {
        this.uav = { trail: [], pos: [v.position_ned[0], v.position_ned[1], -v.position_ned[2]] };
      }
    }
  }

  fit(w, h) {
    const pts = [];
    for (const b of this.boats.values()) {
      if (b.pos) pts.push(b.pos);
      if (b.desired) pts.push(b.desired);
    }
    if (this.uav && this.uav.pos) pts.push(this.uav.pos);
    if (this.uav && this.uav.target) pts.push(this.uav.target);
    if (!pts.length) return { n: 0, e: 0, span: 40 };
    let n0 = Infinity; let n1 = -Infinity; let e0 = Infinity; let e1 = -Infinity;
    for (const p of pts) {
      n0 = Math.min(n0, p[0]); n1 = Math.max(n1, p[0]);
      e0 = Math.min(e0, p[1]); e1 = Math.max(e1, p[1]);
    }
    const target = {
      n: (n0 + n1) / 2,
      e: (e0 + e1) / 2,
      span: Math.max(20, (Math.max(n1 - n0, (e1 - e0) * (h / w)) * 1.35)),
    };
    if (!this.view) this.view = target;
    const v = this.view;
    const k = 0.15;
    v.n += (target.n - v.n) * k;
    v.e += (target.e - v.e) * k;
    v.span = target.span > v.span ? target.span : v.span + (target.span - v.span) * 0.02;
    return v;
  }

  draw() {
    const { ctx, w, h } = fitCanvas(this.canvas);
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#f3f7fb";
    ctx.fillRect(0, 0, w, h);
    const v = this.fit(w, h);
    const s = h / v.span; // px per metre
    const X = (p) => w / 2 + (p[1] - v.e) * s;
    const Y = (p) => h / 2 - (p[0] - v.n) * s;

    // grid
    const step = niceStep(v.span, 6);
    ctx.strokeStyle = "#e1e8ef";
    ctx.lineWidth = 1;
    ctx.font = "10px system-ui, sans-serif";
    ctx.fillStyle = "#8896a4";
    const eMin = v.e - w / (2 * s); const eMax = v.e + w / (2 * s);
    const nMin = v.n - h / (2 * s); const nMax = v.n + h / (2 * s);
    for (let e = Math.ceil(eMin / step) * step; e <= eMax; e += step) {
      const px = Math.round(X([0, e])) + 0.5;
      ctx.beginPath(); ctx.moveTo(px, 0); ctx.lineTo(px, h); ctx.stroke();
    }
    for (let n = Math.ceil(nMin / step) * step; n <= nMax; n += step) {
      const py = Math.round(Y([n, 0])) + 0.5;
      ctx.beginPath(); ctx.moveTo(0, py); ctx.lineTo(w, py); ctx.stroke();
    }

    const boats = [...this.boats.values()].sort((a, b) => (a.index ?? 0) - (b.index ?? 0));

    // formation shape: the outline (convex hull) of the desired points, spokes to the centre
    const desired = boats.filter((b) => b.desired);
    if (desired.length > 1) {
      const pts = desired.map((b) => b.desired);
      const cn = pts.reduce((a, p) => a + p[0], 0) / pts.length;
      const ce = pts.reduce((a, p) => a + p[1], 0) / pts.length;
      ctx.strokeStyle = "rgba(26, 127, 55, 0.55)";
      ctx.lineWidth = 1.2;
      ctx.setLineDash([5, 4]);
      ctx.beginPath();
      hull(pts).forEach((p, i) => (i ? ctx.lineTo(X(p), Y(p)) : ctx.moveTo(X(p), Y(p))));
      ctx.closePath();
      ctx.stroke();
      ctx.strokeStyle = "rgba(26, 127, 55, 0.25)";
      ctx.setLineDash([2, 3]);
      for (const p of pts) {
        ctx.beginPath(); ctx.moveTo(X([cn, ce]), Y([cn, ce])); ctx.lineTo(X(p), Y(p)); ctx.stroke();
      }
      ctx.setLineDash([]);
    }

    // trails
    ctx.lineWidth = 1.2;
    for (const b of boats) drawTrail(ctx, b.trail, X, Y, "rgba(31, 111, 235, 0.35)");
    if (this.uav) drawTrail(ctx, this.uav.trail, X, Y, "rgba(217, 72, 15, 0.45)");

    // desired points
    for (const b of desired) {
      ctx.strokeStyle = "#1a7f37";
      ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(X(b.desired), Y(b.desired), 6, 0, 2 * Math.PI); ctx.stroke();
    }

    // boats, labelled away from the fleet's centre so the labels do not overlap
    const placed = boats.filter((b) => b.pos);
    const cx = placed.reduce((a, b) => a + X(b.pos), 0) / Math.max(1, placed.length);
    const cy = placed.reduce((a, b) => a + Y(b.pos), 0) / Math.max(1, placed.length);
    for (const b of placed) {
      const px = X(b.pos); const py = Y(b.pos);
      ctx.save();
      ctx.translate(px, py);
      ctx.rotate(b.yaw || 0);
      ctx.fillStyle = b.index === 0 ? "#0b4fb3" : "#1f6feb";
      ctx.beginPath(); ctx.moveTo(0, -9); ctx.lineTo(6, 7); ctx.lineTo(0, 4); ctx.lineTo(-6, 7); ctx.closePath(); ctx.fill();
      ctx.restore();
      let dx = px - cx; let dy = py - cy;
      const d = Math.hypot(dx, dy);
      if (d < 3) { dx = 1; dy = -0.6; } else { dx /= d; dy /= d; }
      ctx.fillStyle = "#1d2733";
      ctx.font = "11px system-ui, sans-serif";
      const label = b.index === 0 ? "USV 0 leader" : `USV ${b.index}`;
      const tw = ctx.measureText(label).width;
      // anchor the label's box beside the boat, kept inside the canvas
      let lx = px + dx * 12 - (dx < -0.3 ? tw : dx > 0.3 ? 0 : tw / 2);
      let ly = py + dy * 12 + (dy < -0.3 ? -2 : dy > 0.3 ? 10 : 4);
      lx = Math.min(Math.max(lx, 2), w - tw - 2);
      ly = Math.min(Math.max(ly, 12), h - 4);
      ctx.textAlign = "left";
      ctx.fillText(label, lx, ly);
    }
    // UAV and its target
    if (this.uav && this.uav.pos) {
      if (this.uav.target) {
        ctx.strokeStyle = "#d9480f";
        ctx.setLineDash([3, 3]);
        ctx.beginPath(); ctx.arc(X(this.uav.target), Y(this.uav.target), 9, 0, 2 * Math.PI); ctx.stroke();
        ctx.setLineDash([]);
      }
      const px = X(this.uav.pos); const py = Y(this.uav.pos);
      ctx.fillStyle = "#d9480f";
      ctx.beginPath(); ctx.moveTo(px, py - 7); ctx.lineTo(px + 7, py); ctx.lineTo(px, py + 7); ctx.lineTo(px - 7, py); ctx.closePath(); ctx.fill();
      ctx.fillStyle = "#1d2733";
      ctx.font = "11px system-ui, sans-serif";
      ctx.textAlign = "left";
      const alt = this.uav.pos[2];
      const label = `UAV ${Number.isFinite(alt) ? alt.toFixed(1) + " m" : ""}`;
      const tw = ctx.measureText(label).width;
      const lx = px + 10 + tw + 2 > w ? px - 10 - tw : px + 10;
      ctx.fillText(label, lx, Math.min(py + 12, h - 4));
    }

    // scale bar and north arrow
    const bar = niceStep(v.span, 4);
    const bw = bar * s;
    ctx.strokeStyle = "#1d2733"; ctx.fillStyle = "#1d2733"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(12, h - 14); ctx.lineTo(12 + bw, h - 14); ctx.stroke();
    ctx.font = "10px system-ui, sans-serif"; ctx.textAlign = "left";
    ctx.fillText(`${bar} m`, 12, h - 20);
    ctx.beginPath(); ctx.moveTo(w - 18, 10); ctx.lineTo(w - 12, 26); ctx.lineTo(w - 24, 26); ctx.closePath(); ctx.fill();
    ctx.textAlign = "center"; ctx.fillText("N", w - 18, 38);
    if (!boats.length && !this.uav) {
      ctx.fillStyle = "#8896a4"; ctx.font = "12px system-ui, sans-serif";
      ctx.fillText("waiting for vehicles", w / 2, h / 2);
    }
  }
}

/** Convex hull of 2-D points (monotone chain), counter-clockwise. */
function hull(points) {
  const p = [...points].sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (p.length < 3) return p;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const half = (list) => {
    const out = [];
    for (const q of list) {
      while (out.length >= 2 && cross(out[out.length - 2], out[out.length - 1], q) <= 0) out.pop();
      out.push(q);
    }
    out.pop();
    return out;
  };
  return [...half(p), ...half([...p].reverse())];
}

function pushTrail(trail, p) {
  const last = trail[trail.length - 1];
  if (last && Math.hypot(last[0] - p[0], last[1] - p[1]) < 0.05) return;
  trail.push([p[0], p[1]]);
  if (trail.length > TRAIL) trail.shift();
}

function drawTrail(ctx, trail, X, Y, color) {
  if (trail.length < 2) return;
  ctx.strokeStyle = color;
  ctx.beginPath();
  trail.forEach((p, i) => (i ? ctx.lineTo(X(p), Y(p)) : ctx.moveTo(X(p), Y(p))));
  ctx.stroke();
}
