// The dashboard's live view: the service's stream (Server-Sent Events read with fetch, so the
// token goes in a header), a top-down map of the track and strip charts of the traces.

// Reads GET /api/live/stream; reconnects by itself (1 s, then up to 5 s between tries).
export class LiveStream {
  constructor(token, { onMessage, onState }) {
    this.token = token;
    this.onMessage = onMessage;
    this.onState = onState;
    this.stopped = false;
    this.ctl = null;
    this.lastData = 0;
    this.state = "connecting";
  }

  start() {
    this.loop();
    // a stream that went quiet (no health for 4 s) is dead even if the socket looks open
    this.watch = setInterval(() => {
      if (this.state === "open" && performance.now() - this.lastData > 4000) this.ctl?.abort();
    }, 1000);
  }

  stop() {
    this.stopped = true;
    clearInterval(this.watch);
    this.ctl?.abort();
  }

  setState(s, why = "") {
    if (s !== this.state) {
      this.state = s;
      this.onState(s, why);
    }
  }

  async loop() {
    let wait = 1000;
    while (!this.stopped) {
      this.ctl = new AbortController();
      let why = "";
      try {
        const r = await fetch("/api/live/stream", {
          headers: { Authorization: `Bearer ${this.token}`, Accept: "text/event-stream" },
          cache: "no-store", signal: this.ctl.signal,
        });
        if (r.status === 401 || r.status === 403) {
          this.setState("denied", "the token was refused");
          return;
        }
        if (!r.ok) throw new Error(`HTTP ${r.status}`);
        const reader = r.body.getReader();
        const dec = new TextDecoder();
        let buf = "";
        for (;;) {
          const { value, done } = await reader.read();
          if (done) break;
          buf += dec.decode(value, { stream: true });
          let i;
          while ((i = buf.indexOf("\n\n")) >= 0) {
            const block = buf.slice(0, i);
            buf = buf.slice(i + 2);
            const data = block.split("\n").filter((l) => l.startsWith("data:"))
              .map((l) => l.slice(5).trimStart()).join("\n");
            this.lastData = performance.now();
            if (!data) continue;
            const msg = JSON.parse(data);
            if (msg.type === "hello") {
              this.setState("open");
              wait = 1000;
            }
            this.onMessage(msg);
          }
        }
        why = "the stream ended";
      } catch (e) {
        why = e.name === "AbortError" ? "no data" : e.message;
      }
      if (this.stopped) return;
      this.setState("unreachable", why);
      await new Promise((res) => setTimeout(res, wait));
      wait = Math.min(5000, wait * 1.5);
    }
  }
}

function fitCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(10, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(10, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  return { w, h, dpr };
}

// The track from above: centre line and road, obstacles, the path so far, the vehicle.
export class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.track = null;
    this.path = [];
    this.vehicle = null;
    this.hits = [];
    this.vehiclePx = null;
  }

  setTrack(track) {
    this.track = track && track.x ? track : null;
    this.path = [];
    this.hits = [];
  }

  bounds() {
    const xs = this.track ? this.track.x : this.path.map((p) => p[0]);
    const ys = this.track ? this.track.y : this.path.map((p) => p[1]);
    if (!xs.length) return null;
    const m = this.track ? this.track.half_width_m + 4 : 10;
    return [Math.min(...xs) - m, Math.max(...xs) + m, Math.min(...ys) - m, Math.max(...ys) + m];
  }

  draw() {
    const { w, h, dpr } = fitCanvas(this.canvas);
    const g = this.canvas.getContext("2d");
    g.clearRect(0, 0, w, h);
    const b = this.bounds();
    if (!b) {
      g.fillStyle = "#4a5360";
      g.font = `${14 * dpr}px sans-serif`;
      g.fillText("no attempt on the bus yet", 12 * dpr, 24 * dpr);
      this.vehiclePx = null;
      return;
    }
    const [x0, x1, y0, y1] = b;
    const k = Math.min(w / (x1 - x0), h / (y1 - y0));
    const ox = (w - k * (x1 - x0)) / 2, oy = (h - k * (y1 - y0)) / 2;
    const px = (x, y) => [ox + k * (x - x0), h - (oy + k * (y - y0))];
    this.toPx = px;
    if (this.track) {
      const t = this.track;
      g.lineJoin = "round";
      g.lineCap = "round";
      g.strokeStyle = "#c3c9cf";
      g.lineWidth = Math.max(2 * dpr, 2 * t.half_width_m * k);
      g.beginPath();
      t.x.forEach((x, i) => { const [u, v] = px(x, t.y[i]); i ? g.lineTo(u, v) : g.moveTo(u, v); });
      g.stroke();
      g.strokeStyle = "#ffffff";
      g.lineWidth = 1 * dpr;
      g.setLineDash([4 * dpr, 4 * dpr]);
      g.stroke();
      g.setLineDash([]);
      const [su, sv] = px(t.x[0], t.y[0]);
      g.fillStyle = "#1e6b34";
      g.fillRect(su - 4 * dpr, sv - 4 * dpr, 8 * dpr, 8 * dpr);
      for (const [x, y] of t.obstacles) {
        const [u, v] = px(x, y);
        g.fillStyle = "#c8102e";
        g.beginPath();
        g.arc(u, v, Math.max(4 * dpr, t.obstacle_radius_m * k), 0, 2 * Math.PI);
        g.fill();
      }
    }
    if (this.path.length > 1) {
      g.strokeStyle = "#0b5cad";
      g.lineWidth = 2.5 * dpr;
      g.beginPath();
      this.path.forEach(([x, y], i) => { const [u, v] = px(x, y); i ? g.lineTo(u, v) : g.moveTo(u, v); });
      g.stroke();
    }
    for (const [x, y] of this.hits) {
      const [u, v] = px(x, y);
      g.strokeStyle = "#000000";
      g.lineWidth = 2 * dpr;
      g.beginPath();
      g.moveTo(u - 7 * dpr, v - 7 * dpr); g.lineTo(u + 7 * dpr, v + 7 * dpr);
      g.moveTo(u + 7 * dpr, v - 7 * dpr); g.lineTo(u - 7 * dpr, v + 7 * dpr);
      g.stroke();
    }
    this.vehiclePx = null;
    if (this.vehicle) {
      const { x, y, yaw } = this.vehicle;
      const [u, v] = px(x, y);
      const s = 9 * dpr;
      g.save();
      g.translate(u, v);
      g.rotate(-yaw);
      g.fillStyle = "#ff6a00";
      g.strokeStyle = "#000000";
      g.lineWidth = 1.5 * dpr;
      g.beginPath();
      g.moveTo(1.6 * s, 0); g.lineTo(-s, 0.85 * s); g.lineTo(-0.5 * s, 0); g.lineTo(-s, -0.85 * s);
      g.closePath();
      g.fill();
      g.stroke();
      g.restore();
      this.vehiclePx = [u / dpr, v / dpr];
    }
  }
}

// Strip charts over the last WINDOW_S seconds of trial time, one per quantity.
export const WINDOW_S = 40;
export const STRIPS = [
  { title: "speed (m/s)", series: [["speed_mps", "#0b5cad", "speed"], ["speed_limit_mps", "#c8102e", "speed limit"]], min: 0 },
  { title: "beta", series: [["beta", "#6a1b9a", "beta"]], min: 0, max: 1.2 },
  { title: "w (workload, 0-100)", series: [["w", "#1e6b34", "w"]], min: 0, max: 100 },
  { title: "e (gaze on the road, 0-1)", series: [["e", "#8a5a00", "e"]], min: 0, max: 1 },
  { title: "torque (N m)", series: [["tau_h_nm", "#c8102e", "tau_h (person)"], ["tau_a_nm", "#0b5cad", "tau_a (autonomy)"]] },
];

export class Traces {
  constructor(canvas) {
    this.canvas = canvas;
    this.samples = [];
  }

  clear() { this.samples = []; }

  add(s) {
    if (s.t_s === undefined || s.t_s === null) return;
    const last = this.samples[this.samples.length - 1];
    if (last && s.t_s < last.t_s) this.samples = []; // a new attempt's clock
    this.samples.push(s);
    const t0 = s.t_s - WINDOW_S - 2;
    while (this.samples.length && this.samples[0].t_s < t0) this.samples.shift();
  }

  draw() {
    const { w, h, dpr } = fitCanvas(this.canvas);
    const g = this.canvas.getContext("2d");
    g.clearRect(0, 0, w, h);
    const n = STRIPS.length, gap = 6 * dpr, left = 46 * dpr, right = 8 * dpr;
    const sh = (h - gap * (n + 1)) / n;
    const last = this.samples[this.samples.length - 1];
    // the window fills from the left until WINDOW_S have passed, then scrolls
    const first = this.samples[0];
    const t0 = last ? Math.max(first.t_s, last.t_s - WINDOW_S) : 0, t1 = t0 + WINDOW_S;
    g.font = `${11 * dpr}px sans-serif`;
    STRIPS.forEach((strip, i) => {
      const top = gap + i * (sh + gap);
      let lo = strip.min, hi = strip.max;
      if (lo === undefined || hi === undefined) {
        const vals = [];
        for (const s of this.samples) for (const [key] of strip.series) if (s[key] !== null && s[key] !== undefined) vals.push(s[key]);
        const vlo = vals.length ? Math.min(...vals) : 0, vhi = vals.length ? Math.max(...vals) : 1;
        if (lo === undefined) lo = Math.min(-0.5, vlo);
        if (hi === undefined) hi = Math.max(lo + 1, vhi * 1.1, lo === 0 ? 1 : 0.5);
      }
      g.fillStyle = "#ffffff";
      g.fillRect(left, top, w - left - right, sh);
      g.strokeStyle = "#c9d0d8";
      g.lineWidth = 1;
      g.strokeRect(left, top, w - left - right, sh);
      g.fillStyle = "#1b1f24";
      g.fillText(strip.title, left + 4 * dpr, top + 12 * dpr);
      g.fillStyle = "#4a5360";
      g.fillText(hi.toFixed(hi >= 10 ? 0 : 1), 4 * dpr, top + 10 * dpr);
      g.fillText(lo.toFixed(lo <= -10 || lo >= 10 ? 0 : 1), 4 * dpr, top + sh - 2 * dpr);
      const X = (t) => left + ((t - t0) / WINDOW_S) * (w - left - right);
      const Y = (v) => top + sh - ((v - lo) / (hi - lo)) * sh;
      if (lo < 0 && hi > 0) {
        g.strokeStyle = "#e1e5ea";
        g.beginPath(); g.moveTo(left, Y(0)); g.lineTo(w - right, Y(0)); g.stroke();
      }
      g.save();
      g.beginPath(); g.rect(left, top, w - left - right, sh); g.clip();
      for (const [key, colour] of strip.series) {
        g.strokeStyle = colour;
        g.lineWidth = 1.8 * dpr;
        g.beginPath();
        let pen = false;
        for (const s of this.samples) {
          const v = s[key];
          if (v === null || v === undefined) { pen = false; continue; }
          const u = X(s.t_s), y = Y(Math.max(lo, Math.min(hi, v)));
          pen ? g.lineTo(u, y) : g.moveTo(u, y);
          pen = true;
        }
        g.stroke();
      }
      g.restore();
    });
    g.fillStyle = "#4a5360";
    g.fillText(`trial time ${t0.toFixed(0)}–${t1.toFixed(0)} s`, left + 4 * dpr, h - 1 * dpr);
  }
}
