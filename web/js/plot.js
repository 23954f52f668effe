// A small live time-series plot on a <canvas>: a sliding time window, auto-scaled y axis with
// round ticks, optional shaded band between two series (a funnel +-p(t)), and a legend.

const DPR = () => window.devicePixelRatio || 1;

/** Round tick step for a span, about `n` ticks. */
export function niceStep(span, n = 4) {
  const raw = span / Math.max(n, 1);
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const f = raw / mag;
  return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
}

/** Formats a tick value compactly. */
export function fmt(v, step) {
  const digits = Math.max(0, -Math.floor(Math.log10(step || 1)));
  return v.toFixed(Math.min(digits, 3));
}

/** Sizes a canvas's drawing buffer to its CSS size; returns the 2-D context in CSS pixels. */
export function fitCanvas(canvas) {
  const dpr = DPR();
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return { ctx, w: canvas.clientWidth, h: canvas.clientHeight };
}

export class TimePlot {
  /**
   * @param canvas the element
   * @param opts { label, window (s), series: [{ key, name, color, dash, legend }],
   *               band: [lowerKey, upperKey, color], minSpan, includeZero }
   */
  constructor(canvas, opts) {
    this.canvas = canvas;
    this.label = opts.label || "";
    this.window = opts.window || 60;
    this.series = opts.series ? opts.series.map((s) => ({ ...s })) : [];
    this.band = opts.band || null;
    this.minSpan = opts.minSpan || 0.1;
    this.includeZero = opts.includeZero !== false;
    this.palette = opts.palette || ["#1f6feb", "#1a7f37", "#8250df", "#d9480f", "#0a7ea4", "#bf3989"];
    this.t = [];
    this.data = new Map(this.series.map((s) => [s.key, []]));
    this.samples = 0;
  }

  /** Adds a series on first sight of its key (e.g. one per USV). */
  ensure(key, name) {
    if (this.data.has(key)) return;
    const color = this.palette[this.series.length % this.palette.length];
    this.series.push({ key, name: name || key, color });
    this.data.set(key, new Array(this.t.length).fill(null));
  }

  /** Appends one sample: values is { key: number }. */
  push(t, values) {
    if (this.t.length && t < this.t[this.t.length - 1]) this.clear(); // service restarted
    this.t.push(t);
    for (const [key, arr] of this.data) {
      const v = values[key];
      arr.push(Number.isFinite(v) ? v : null);
    }
    this.samples += 1;
    const cut = t - this.window * 1.1;
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < cut) drop += 1;
    if (drop > 0) {
      this.t.splice(0, drop);
      for (const arr of this.data.values()) arr.splice(0, drop);
    }
  }

  clear() {
    this.t = [];
    for (const key of this.data.keys()) this.data.set(key, []);
  }

  draw() {
    const { ctx, w, h } = fitCanvas(this.canvas);
    ctx.clearRect(0, 0, w, h);
    const pad = { l: 44, r: 8, t: 14, b: 16 };
    const pw = w - pad.l - pad.r;
    const ph = h - pad.t - pad.b;
    // The time axis grows with the data up to the window, then slides.
    const tNow = this.t.length ? this.t[this.t.length - 1] : 0;
    const tFirst = this.t.length ? this.t[0] : 0;
    const span = Math.min(this.window, Math.max(20, (tNow - tFirst) * 1.15));
    const t0 = Math.max(tFirst, tNow - span);
    const t1 = t0 + span;

    let lo = Infinity;
    let hi = -Infinity;
    for (const arr of this.data.values()) {
      for (let i = 0; i < arr.length; i += 1) {
        if (this.t[i] < t0 || arr[i] === null) continue;
        lo = Math.min(lo, arr[i]);
        hi = Math.max(hi, arr[i]);
      }
    }
    if (!Number.isFinite(lo)) { lo = -this.minSpan / 2; hi = this.minSpan / 2; }
    if (this.includeZero) { lo = Math.min(lo, 0); hi = Math.max(hi, 0); }
    if (hi - lo < this.minSpan) { const c = (hi + lo) / 2; lo = c - this.minSpan / 2; hi = c + this.minSpan / 2; }
    const m = (hi - lo) * 0.08;
    lo -= m; hi += m;
    const x = (t) => pad.l + ((t - t0) / (t1 - t0)) * pw;
    const y = (v) => pad.t + (1 - (v - lo) / (hi - lo)) * ph;

    // grid and ticks
    ctx.font = "10px system-ui, sans-serif";
    ctx.fillStyle = "#6b7785";
    ctx.strokeStyle = "#e6eaef";
    ctx.lineWidth = 1;
    const ys = niceStep(hi - lo, Math.max(2, Math.floor(ph / 28)));
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (let v = Math.ceil(lo / ys) * ys; v <= hi; v += ys) {
      const py = Math.round(y(v)) + 0.5;
      ctx.beginPath(); ctx.moveTo(pad.l, py); ctx.lineTo(pad.l + pw, py); ctx.stroke();
      ctx.fillText(fmt(v, ys), pad.l - 4, py);
    }
    const xs = niceStep(t1 - t0, Math.max(2, Math.floor(pw / 70)));
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (let t = Math.ceil(t0 / xs) * xs; t <= t1; t += xs) {
      const px = Math.round(x(t)) + 0.5;
      ctx.beginPath(); ctx.moveTo(px, pad.t); ctx.lineTo(px, pad.t + ph); ctx.stroke();
      ctx.fillText(`${fmt(t, xs)} s`, px, pad.t + ph + 3);
    }
    if (lo < 0 && hi > 0) {
      ctx.strokeStyle = "#aab4bf";
      ctx.beginPath(); ctx.moveTo(pad.l, y(0)); ctx.lineTo(pad.l + pw, y(0)); ctx.stroke();
    }

    ctx.save();
    ctx.beginPath(); ctx.rect(pad.l, pad.t, pw, ph); ctx.clip();
    // the band (funnel)
    if (this.band) {
      const [loKey, hiKey, color] = this.band;
      const a = this.data.get(loKey);
      const b = this.data.get(hiKey);
      if (a && b) {
        ctx.fillStyle = color || "rgba(198, 40, 40, 0.08)";
        ctx.beginPath();
        let started = false;
        for (let i = 0; i < this.t.length; i += 1) {
          if (b[i] === null) continue;
          if (!started) { ctx.moveTo(x(this.t[i]), y(b[i])); started = true; } else ctx.lineTo(x(this.t[i]), y(b[i]));
        }
        for (let i = this.t.length - 1; i >= 0; i -= 1) {
          if (a[i] === null) continue;
          ctx.lineTo(x(this.t[i]), y(a[i]));
        }
        ctx.closePath();
        if (started) ctx.fill();
      }
    }
    // the lines
    for (const s of this.series) {
      const arr = this.data.get(s.key);
      ctx.strokeStyle = s.color;
      ctx.lineWidth = s.width || 1.5;
      ctx.setLineDash(s.dash || []);
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < this.t.length; i += 1) {
        if (arr[i] === null) { pen = false; continue; }
        const px = x(this.t[i]);
        const py = y(arr[i]);
        if (pen) ctx.lineTo(px, py); else { ctx.moveTo(px, py); pen = true; }
      }
      ctx.stroke();
    }
    ctx.restore();
    ctx.setLineDash([]);

    // frame, label, legend
    ctx.strokeStyle = "#c9d1da";
    ctx.strokeRect(pad.l + 0.5, pad.t + 0.5, pw, ph);
    ctx.textBaseline = "alphabetic";
    ctx.textAlign = "left";
    ctx.fillStyle = "#1d2733";
    ctx.font = "600 11px system-ui, sans-serif";
    ctx.fillText(this.label, pad.l + 4, pad.t - 3);
    ctx.font = "10px system-ui, sans-serif";
    let lx = pad.l + pw;
    ctx.textAlign = "right";
    for (const s of [...this.series].reverse()) {
      if (s.legend === false) continue;
      const arr = this.data.get(s.key);
      const last = arr.length ? arr[arr.length - 1] : null;
      const text = `${s.name}${last === null ? "" : " " + last.toFixed(3)}`;
      ctx.fillStyle = s.color;
      ctx.fillText(text, lx, pad.t - 3);
      lx -= ctx.measureText(text).width + 12;
    }
  }
}
