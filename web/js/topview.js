// The top view on a <canvas>: north up, east right, metres. Draws the boats (oriented by yaw)
// with their trails, the formation's desired points joined into its shape, the UAV with its
// trail and its target, a grid with a scale, and a north arrow. The view follows the fleet,
// growing at once and shrinking slowly so it does not jitter.

import { fitCanvas, niceStep } from "./plot.js";
import { usvName } from "./panels.js";

const TRAIL = 400;

export class TopView {
  constructor(canvas) {
    this.canvas = canvas;
    this.boats = new Map(); // sysid -> { pos, yaw, desired, trail, index }
    this.uav = null; // { pos, target, trail }
    this.view = null; // { n, e, span }
  }

  /** Takes one telemetry update. */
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

    // boats (their labels after the UAV's icon: see placeLabels)
    const placed = boats.filter((b) => b.pos);
    for (const b of placed) {
      ctx.save();
      ctx.translate(X(b.pos), Y(b.pos));
      ctx.rotate(b.yaw || 0);
      ctx.fillStyle = b.index === 0 ? "#0b4fb3" : "#1f6feb";
      ctx.beginPath(); ctx.moveTo(0, -9); ctx.lineTo(6, 7); ctx.lineTo(0, 4); ctx.lineTo(-6, 7); ctx.closePath(); ctx.fill();
      ctx.restore();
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
    }

    // labels: the boats' and the UAV's, placed together so that none covers another
    const points = placed.map((b) => ({ x: X(b.pos), y: Y(b.pos), text: usvName(b.index) }));
    if (this.uav && this.uav.pos) {
      const alt = this.uav.pos[2];
      const text = `UAV ${Number.isFinite(alt) ? alt.toFixed(1) + " m" : ""}`.trim();
      points.push({ x: X(this.uav.pos), y: Y(this.uav.pos), text, uav: true });
    }
    ctx.font = "11px system-ui, sans-serif";
    this.labels = placeLabels(ctx, points, w, h);
    ctx.fillStyle = "#1d2733";
    ctx.textAlign = "left";
    ctx.textBaseline = "alphabetic";
    for (const l of this.labels) {
      if (l.far) {
        ctx.strokeStyle = "rgba(29, 39, 51, 0.45)";
        ctx.lineWidth = 1;
        ctx.beginPath(); ctx.moveTo(l.ax, l.ay); ctx.lineTo(l.bx, l.by); ctx.stroke();
      }
      ctx.fillText(l.text, l.x, l.y + l.h - 2);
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

/**
 * Places one label per point ({x, y, text}, canvas pixels) so that no two labels overlap and
 * none covers a boat: candidate spots around the point at growing distances, those pointing
 * away from the points' centre first. Returns the label boxes ({text, x, y, w, h} with x, y
 * the top-left corner), with `far` and the line's ends (ax, ay to bx, by) when the label is
 * not next to its point.
 */
export function placeLabels(ctx, points, w, h) {
  const LH = 13; // label box height (11px font)
  const BOAT = 10; // half the size of a boat's icon
  const cx = points.reduce((a, p) => a + p.x, 0) / Math.max(1, points.length);
  const cy = points.reduce((a, p) => a + p.y, 0) / Math.max(1, points.length);
  const boxes = points.map((p) => ({ x: p.x - BOAT, y: p.y - BOAT, w: 2 * BOAT, h: 2 * BOAT }));
  const overlaps = (a, b) => a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h;
  const out = [];
  // The points furthest from the centre first: they have the most room outward.
  const order = points.map((p, i) => i)
    .sort((i, j) => Math.hypot(points[j].x - cx, points[j].y - cy) - Math.hypot(points[i].x - cx, points[i].y - cy));
  for (const i of order) {
    const p = points[i];
    const tw = Math.ceil(ctx.measureText(p.text).width) + 2;
    let ox = p.x - cx; let oy = p.y - cy;
    const d = Math.hypot(ox, oy);
    if (d < 3) { ox = 1; oy = -0.6; } else { ox /= d; oy /= d; }
    const dirs = [];
    for (let k = 0; k < 16; k++) {
      const a = (k * Math.PI) / 8;
      dirs.push([Math.cos(a), Math.sin(a)]);
    }
    dirs.sort((a, b) => (b[0] * ox + b[1] * oy) - (a[0] * ox + a[1] * oy));
    let best = null;
    for (const r of [14, 24, 36, 50, 66]) {
      for (const [dx, dy] of dirs) {
        // the box's nearest edge at distance r from the point, along (dx, dy)
        const bx = p.x + dx * r; const by = p.y + dy * r;
        const box = {
          x: bx - tw / 2 + (dx * tw) / 2,
          y: by - LH / 2 + (dy * LH) / 2,
          w: tw,
          h: LH,
        };
        if (box.x < 2 || box.y < 2 || box.x + box.w > w - 2 || box.y + box.h > h - 2) continue;
        if (boxes.some((o) => overlaps(box, o))) continue;
        best = { ...box, r, dx, dy };
        break;
      }
      if (best) break;
    }
    if (!best) {
      // no free spot: beside the point, inside the canvas
      const x = Math.min(Math.max(p.x + 12, 2), w - tw - 2);
      const y = Math.min(Math.max(p.y - LH / 2, 2), h - LH - 2);
      best = { x, y, w: tw, h: LH, r: 14, dx: 1, dy: 0 };
    }
    boxes.push(best);
    const far = best.r > 14;
    out[i] = {
      text: p.text, x: best.x, y: best.y, w: best.w, h: best.h, far,
      ax: p.x + best.dx * BOAT, ay: p.y + best.dy * BOAT,
      bx: Math.min(Math.max(p.x + best.dx * best.r, best.x), best.x + best.w),
      by: Math.min(Math.max(p.y + best.dy * best.r, best.y), best.y + best.h),
    };
  }
  return out;
}
