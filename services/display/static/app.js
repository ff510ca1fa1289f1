// The driver view: draws each frame the server sends (the server decides the frames: the
// trial's refresh rate, sample-and-hold, services/display/frames.py) and nothing in between,
// measures what it shows (frames drawn, distinct frames presented, the achieved rate, the
// renderer), and sends the steering keys, the gamepad and, on the combined page, the
// surveillance answers. docs/display.md describes the page.
import * as THREE from "three";
import { World } from "/static/scene.js";

const q = new URLSearchParams(location.search);
const role = q.get("role") === "observer" ? "observer" : "driver";
const layout = q.get("layout") === "combined" ? "combined" : "single";
const body = document.body;
body.dataset.role = role;
body.dataset.layout = layout;
body.dataset.photodiode = q.get("photodiode") === "1" ? "1" : "0";
body.dataset.hud = q.get("hud") === "1" || role === "observer" ? "1" : "0";

const canvas = document.getElementById("view");
const alertBox = document.getElementById("alert");
const banner = document.getElementById("banner");
const hud = document.getElementById("hud");
const patch = document.getElementById("photodiode");
const message = document.getElementById("message");

const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, powerPreference: "high-performance" });
renderer.setPixelRatio(1);
const gl = renderer.getContext();
const dbg = gl.getExtension("WEBGL_debug_renderer_info");
const rendererName = String(dbg ? gl.getParameter(dbg.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));

// What the page did, for the tests and the benchmark (window.mascDisplay) and the status.
const log = { frames: [], drawn: 0, presented: 0, dropped: 0, renderer: rendererName, hits: 0 };
window.mascDisplay = log;
const LOG_MAX = 50000;

let hello = null;
let world = null;
let current = null; // the frame on screen
let pending = null; // drawn, not yet presented (the next animation frame shows it)
let waiting = null; // arrived while `pending` was not shown yet: drawn at the next animation frame
let seenHits = new Set();
let audio = null;
const presentTimes = [];
const rafTimes = [];

const wsUrl = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws?role=${role}` +
  (q.get("theme") ? `&theme=${encodeURIComponent(q.get("theme"))}` : "");
const ws = new WebSocket(wsUrl);
const send = (m) => { if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(m)); };

function resize() {
  if (!world) return;
  const r = canvas.getBoundingClientRect();
  const w = Math.max(1, Math.round(r.width)), h = Math.max(1, Math.round(r.height));
  renderer.setSize(w, h, false);
  world.setSize(w, h);
  if (current) renderer.render(world.scene, world.camera); // same picture, new size
}
window.addEventListener("resize", resize);

function ensureAudio() {
  if (!audio && window.AudioContext) audio = new AudioContext();
  if (audio && audio.state === "suspended") audio.resume().catch(() => {});
}

function tone() {
  const a = hello.alert;
  if (!audio || audio.state !== "running" || a.tone_s <= 0) return;
  const t = audio.currentTime, osc = audio.createOscillator(), g = audio.createGain();
  osc.type = "square";
  osc.frequency.setValueAtTime(a.tone_hz, t);
  osc.frequency.setValueAtTime(a.tone_hz * 0.75, t + a.tone_s / 2);
  g.gain.setValueAtTime(a.tone_gain, t);
  g.gain.exponentialRampToValueAtTime(0.0001, t + a.tone_s);
  osc.connect(g).connect(audio.destination);
  osc.start(t);
  osc.stop(t + a.tone_s + 0.02);
}

// One frame: everything that changes on screen changes here, at the refresh instants only.
function show(f) {
  world.update(f);
  const recent = f.hits.filter((h) => f.t - h.t <= hello.alert.hit_alert_s);
  body.dataset.alert = recent.length ? "1" : "0";
  body.dataset.hits = String(f.hits.length);
  log.hits = f.hits.length;
  for (const h of f.hits) {
    if (!seenHits.has(h.index)) {
      seenHits.add(h.index);
      if (f.t - h.t <= hello.alert.hit_alert_s) tone();
    }
  }
  const end = f.rollover ? "ROLLOVER" : f.finished ? "FINISHED" : "";
  banner.textContent = end;
  banner.classList.toggle("on", end !== "");
  patch.classList.toggle("white", f.n % 2 === 0);
  if (body.dataset.hud === "1") {
    hud.textContent = `t ${f.t.toFixed(2)} s  s ${f.s.toFixed(1)} m  ${f.u.toFixed(1)} m/s  ` +
      `lat ${f.lat >= 0 ? "+" : ""}${f.lat.toFixed(2)} m  refresh ${hello.refresh_hz} Hz ` +
      `(shown ${achievedHz().toFixed(2)} Hz)  ${log.renderer}`;
  }
  const t0 = performance.now();
  renderer.render(world.scene, world.camera);
  gl.finish(); // the frame is complete when this returns: the latency counts the whole draw
  const now = performance.now();
  pending = { n: f.n, t: now };
  current = f;
  log.drawn += 1;
  body.dataset.frames = String(log.drawn);
  log.frames.push({ n: f.n, seq: f.seq, t_sim: f.t, drawn_ms: now, render_ms: now - t0, presented_ms: null });
  if (log.frames.length > LOG_MAX) log.frames.splice(0, log.frames.length - LOG_MAX);
}

function achievedHz() {
  const now = performance.now(), win = hello.status.rate_window_s * 1000;
  while (presentTimes.length && presentTimes[0] < now - win) presentTimes.shift();
  const n = presentTimes.length;
  return n >= 2 ? ((n - 1) * 1000) / (presentTimes[n - 1] - presentTimes[0]) : 0;
}

// A frame that arrives while the previous one is drawn but not yet on the monitor waits for the
// next animation frame instead of overwriting it (bursts of delivery would otherwise hide
// frames); only one waits: a renderer slower than the refresh rate drops the older one.
function receive(f) {
  if (!pending) show(f);
  else {
    if (waiting) log.dropped += 1;
    waiting = f;
  }
}

// The animation frame after a draw presents it: a new picture on the monitor.
function animation(ts) {
  const now = performance.now();
  rafTimes.push(now);
  while (rafTimes.length && rafTimes[0] < now - 1000) rafTimes.shift();
  if (pending) {
    log.presented += 1;
    presentTimes.push(now);
    const entry = log.frames[log.frames.length - 1];
    if (entry && entry.n === pending.n) entry.presented_ms = now;
    if (role === "driver") send({ type: "drawn", n: pending.n, since_draw_ms: now - pending.t, since_present_ms: 0 });
    pending = null;
  }
  if (waiting) {
    const f = waiting;
    waiting = null;
    show(f);
  }
  pollGamepad();
  requestAnimationFrame(animation);
}

// ---- steering: keys and gamepad -> the server, which publishes the torque at 100 Hz ----------
const held = { left: false, right: false };
let padAxis = null;
let steerKeys = { left: new Set(), right: new Set() };
let answerKeys = { danger: new Set(), clear: new Set() };

function sendInput() {
  if (!hello || !hello.steering.enabled) return;
  send({ type: "input", left: held.left, right: held.right, axis: padAxis });
}

function pollGamepad() {
  if (!hello || !hello.steering.enabled || !navigator.getGamepads) return;
  const pads = [...navigator.getGamepads()].filter((p) => p && p.connected);
  const ax = hello.steering.gamepad_axis;
  const pad = pads.find((p) => p.axes.length > ax);
  padAxis = pad ? Math.max(-1, Math.min(1, pad.axes[ax])) : null;
}

function releaseAll() {
  held.left = held.right = false;
  sendInput();
}

document.addEventListener("keydown", (ev) => {
  ensureAudio();
  const key = ev.key.toLowerCase();
  if (hello && hello.mode === "replay") {
    if (key === " ") { ev.preventDefault(); replayCmd(replayState.playing ? "pause" : "play"); }
    else if (key === "arrowleft") { ev.preventDefault(); replayCmd("seek", Math.max(0, replayState.t_s - 5)); }
    else if (key === "arrowright") { ev.preventDefault(); replayCmd("seek", replayState.t_s + 5); }
    return;
  }
  if (steerKeys.left.has(key) || steerKeys.right.has(key)) {
    ev.preventDefault();
    if (ev.repeat) return;
    if (steerKeys.left.has(key)) held.left = true;
    if (steerKeys.right.has(key)) held.right = true;
    sendInput();
  } else if (layout === "combined" && !ev.repeat && (answerKeys.danger.has(key) || answerKeys.clear.has(key))) {
    ev.preventDefault();
    send({ type: "answer", answer: answerKeys.danger.has(key) ? "danger" : "clear" });
  } else if (key === "f" && !ev.repeat) {
    if (document.fullscreenElement) document.exitFullscreen().catch(() => {});
    else document.documentElement.requestFullscreen().catch(() => {});
  }
});
document.addEventListener("keyup", (ev) => {
  const key = ev.key.toLowerCase();
  if (steerKeys.left.has(key)) held.left = false;
  if (steerKeys.right.has(key)) held.right = false;
  if (steerKeys.left.has(key) || steerKeys.right.has(key)) sendInput();
});
window.addEventListener("blur", releaseAll); // a key released elsewhere never comes back here
document.addEventListener("visibilitychange", () => { if (document.hidden) releaseAll(); });
document.addEventListener("pointerdown", ensureAudio);

// ---- replay controls ------------------------------------------------------------------------
let replayState = { playing: false, t_s: 0, t_end_s: 1 };
const playBtn = document.getElementById("play"), seek = document.getElementById("seek");
const clock = document.getElementById("clock");
function replayCmd(command, t_s) { send(t_s === undefined ? { type: "replay", command } : { type: "replay", command, t_s }); }
function showReplay(r) {
  replayState = r;
  playBtn.textContent = r.playing ? "pause" : "play";
  seek.min = String(r.t_start_s);
  seek.max = String(r.t_end_s);
  if (document.activeElement !== seek) seek.value = String(r.t_s);
  clock.textContent = `${r.t_s.toFixed(1)} / ${r.t_end_s.toFixed(1)} s`;
  body.dataset.playing = r.playing ? "1" : "0";
}
playBtn.addEventListener("click", () => replayCmd(replayState.playing ? "pause" : "play"));
seek.addEventListener("change", () => replayCmd("seek", Number(seek.value)));

// ---- the connection -------------------------------------------------------------------------
ws.addEventListener("open", () => { body.dataset.connected = "1"; });
ws.addEventListener("close", () => {
  body.dataset.connected = "0";
  body.dataset.ready = "0";
  message.textContent = "display server gone";
});
ws.addEventListener("message", (ev) => {
  const m = JSON.parse(ev.data);
  if (m.type === "frame") {
    if (world) receive(m);
    else current = m; // drawn once the scene is built
  } else if (m.type === "replay") {
    showReplay(m);
  } else if (m.type === "hello") {
    start(m);
  } else if (m.type === "trial" && hello && m.trial_id !== hello.trial_id) {
    location.reload(); // the session's next attempt: its track, refresh rate and steering
  }
});

function start(h) {
  hello = h;
  const theme = h.theme;
  body.dataset.theme = theme;
  body.dataset.mode = h.mode;
  body.dataset.steering = h.steering.enabled ? "on" : "off";
  steerKeys = { left: new Set(h.steering.left_keys.map((k) => k.toLowerCase())),
                right: new Set(h.steering.right_keys.map((k) => k.toLowerCase())) };
  answerKeys = { danger: new Set(h.surveillance.danger.map((k) => k.toLowerCase())),
                 clear: new Set(h.surveillance.clear.map((k) => k.toLowerCase())) };
  patch.style.width = patch.style.height = `${h.photodiode.patch_px}px`;
  // without the surveillance task the road takes the whole page
  if (layout === "combined" && h.surveillance.url) document.getElementById("surveillance").src = h.surveillance.url;
  else body.dataset.layout = "single";
  if (h.replay) showReplay(h.replay);
  world = new World(h, theme);
  resize();
  const first = current || h.frame;
  current = null;
  if (first) show(first);
  body.dataset.ready = "1";
  const r = canvas.getBoundingClientRect();
  send({ type: "ready", renderer: rendererName.slice(0, 256), theme, width_px: Math.round(r.width) || 1, height_px: Math.round(r.height) || 1 });
  // input: repeated while any is held, so that a page that stops talking is hands off
  setInterval(() => {
    pollGamepad();
    if (held.left || held.right || padAxis !== null) sendInput();
  }, h.steering.heartbeat_s * 1000);
  setInterval(() => {
    if (role !== "driver") return;
    send({
      type: "status",
      achieved_hz: Math.min(1000, achievedHz()),
      frames_drawn: log.drawn,
      frames_presented: log.presented,
      visible: document.visibilityState === "visible",
      animation_hz: Math.min(1000, rafTimes.length),
    });
  }, h.status.period_s * 1000);
  requestAnimationFrame(animation);
}
