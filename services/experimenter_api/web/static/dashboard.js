// The experimenter's dashboard: studies, participants, sessions, trial control, the emergency
// stop, the live view of the bus and the health of every process (docs/dashboard.md).
import { ApiError, Unreachable, call, el, fmt } from "/ui/static/common.js";
import { LiveStream, MapView, STRIPS, Traces } from "/ui/static/live.js";

const TOKEN_KEY = "masc-experimenter-token";
const $ = (id) => document.getElementById(id);
const ui = {
  token: sessionStorage.getItem(TOKEN_KEY),
  sid: null,
  state: null,
  studies: [],
  health: null,
  stream: null,
  streamState: "closed",
  pollOk: true,
  trial: "",
  pending: [],          // trace samples received and not drawn yet
  drawnAt: new Map(),   // sample id -> performance.now() when drawn, until reported
  dirty: true,
  recentHits: [],
  attemptsKey: "",
  lastResultKey: "",
};
const map = new MapView($("map"));
const traces = new Traces($("traces"));
// what the page drew, for the browser tests and the benchmark
const probe = { drawn: 0, samples: [], last: null, vehiclePx: null, health: null, stream: "closed" };
window.mascDashboard = probe;

const api = (method, path, body, opts) => call(ui.token, method, path, body, opts)
  .then((r) => { setPollOk(true); return r; })
  .catch((e) => { if (e instanceof Unreachable) setPollOk(false); throw e; });

// -- sign in --------------------------------------------------------------------------------------

async function signIn(token) {
  try {
    await call(token, "GET", "/api/studies");
  } catch (e) {
    if (e instanceof ApiError && (e.status === 401 || e.status === 403)) return "this token is not the experimenter's";
    return e.message;
  }
  ui.token = token;
  sessionStorage.setItem(TOKEN_KEY, token);
  enterApp();
  return "";
}

$("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  $("login-error").textContent = "";
  const err = await signIn($("token").value.trim());
  $("login-error").textContent = err;
});

$("signout").addEventListener("click", () => {
  sessionStorage.removeItem(TOKEN_KEY);
  location.reload();
});

function enterApp() {
  document.body.dataset.signedIn = "1";
  ui.streamState = "connecting";
  $("estop").disabled = false;
  $("login-panel").hidden = true;
  $("app").hidden = false;
  $("signout").hidden = false;
  $("token").value = "";
  ui.stream = new LiveStream(ui.token, { onMessage, onState: onStreamState });
  ui.stream.start();
  legend();
  refreshAll();
  setInterval(pollSession, 1000);
  setInterval(() => refreshLists().catch(() => {}), 10000);
  requestAnimationFrame(frame);
  setInterval(reportDrawn, 1000);
}

// -- reachability ---------------------------------------------------------------------------------

function setPollOk(ok) {
  if (ui.pollOk !== ok) {
    ui.pollOk = ok;
    showReach();
  }
}

function onStreamState(s, why) {
  ui.streamState = s;
  probe.stream = s;
  document.body.dataset.stream = s;
  if (s === "denied") {
    sessionStorage.removeItem(TOKEN_KEY);
    location.reload();
    return;
  }
  if (s === "open") refreshAll();
  showReach(why);
}

function showReach(why = "") {
  if (document.body.dataset.signedIn !== "1") return;
  const svc = ui.streamState === "open" && ui.pollOk;
  const bus = ui.health ? ui.health.bus : "–";
  const off = $("offline");
  if (!svc && ui.streamState !== "connecting") {
    off.textContent = "The experimenter service cannot be reached: live data, trial control and the " +
      "emergency stop button do not work until it is back (use the wheel's stop or `masc estop`). " +
      "Reconnecting…" + (why ? ` (${why})` : "");
    off.hidden = false;
    off.dataset.what = "service";
  } else if (svc && bus === "unreachable") {
    off.textContent = "The bus (Zenoh router) cannot be reached: no live data, trials cannot run. " +
      "Waiting for it to come back…";
    off.hidden = false;
    off.dataset.what = "bus";
  } else {
    off.hidden = true;
    off.dataset.what = "";
  }
  pill($("conn-service"), `service: ${svc ? "ok" : "unreachable"}`, svc ? "ok" : "crit");
  pill($("conn-bus"), `bus: ${svc ? bus : "?"}`, !svc ? "warn" : bus === "ok" ? "ok" : bus === "none" ? "warn" : "crit");
}

function pill(node, text, level) {
  node.textContent = text;
  node.className = `pill ${level || ""}`;
}

// -- live data ------------------------------------------------------------------------------------

function onMessage(m) {
  switch (m.type) {
    case "hello":
      setTrial(m.trial, m.track);
      map.path = (m.path || []).slice();
      onHealth(m.health);
      break;
    case "trace":
      onTrace(m);
      break;
    case "health":
      onHealth(m);
      break;
    case "trial":
      setTrial(m.trial, m.track);
      logEvent(`attempt ${m.trial} on the bus`);
      break;
    case "event":
      if (m.kind === "obstacle_hit") {
        map.hits.push([m.x_m, m.y_m]);
        ui.recentHits.push({ at: performance.now(), text: `obstacle hit${m.obstacle_index !== null ? ` (obstacle ${m.obstacle_index + 1})` : ""} at ${fmt(m.s_m, 0)} m` });
        renderAlerts();
      }
      logEvent(`${m.trial}: ${m.kind.replace("_", " ")} at s = ${fmt(m.s_m, 0)} m${m.detail ? ` (${m.detail})` : ""}`);
      ui.dirty = true;
      break;
    case "estop":
      setEstop(m.active, m.reason);
      logEvent(m.active ? `EMERGENCY STOP (${m.reason || "no reason"})` : "emergency stop released");
      break;
    case "surveillance":
      if (m.trial === ui.trial) $("r-surv").textContent = surv(m);
      break;
    default:
      break;
  }
}

function setTrial(trial, track) {
  if (trial !== ui.trial) {
    traces.clear();
    map.path = [];
  }
  ui.trial = trial || "";
  if (track !== undefined) {
    const keep = map.path;
    map.setTrack(track);
    map.path = keep;
  }
  $("r-trial").textContent = ui.trial || "–";
  pill($("conn-trial"), ui.trial ? `attempt ${ui.trial}` : "no attempt", "");
  ui.dirty = true;
}

function onTrace(s) {
  if (s.trial !== ui.trial) setTrial(s.trial);
  traces.add(s);
  if (s.x_m !== undefined) {
    map.vehicle = { x: s.x_m, y: s.y_m, yaw: s.yaw_rad };
    map.path.push([s.x_m, s.y_m]);
  }
  ui.pending.push(s);
  ui.dirty = true;
}

function frame() {
  if (ui.dirty) {
    ui.dirty = false;
    map.draw();
    traces.draw();
    const s = ui.pending[ui.pending.length - 1];
    if (s) readouts(s);
    const now = performance.now();
    for (const p of ui.pending) {
      ui.drawnAt.set(p.id, now);
      probe.drawn += 1;
      probe.samples.push(p);
      probe.last = p;
    }
    if (probe.samples.length > 400) probe.samples.splice(0, probe.samples.length - 400);
    ui.pending = [];
    probe.vehiclePx = map.vehiclePx;
  }
  requestAnimationFrame(frame);
}

async function reportDrawn() {
  if (!ui.drawnAt.size || ui.streamState !== "open") return;
  const now = performance.now();
  const frames = [...ui.drawnAt.entries()].slice(-500).map(([id, t]) => [id, Math.min(60000, now - t)]);
  ui.drawnAt.clear();
  try {
    await call(ui.token, "POST", "/api/live/drawn", { frames });
  } catch { /* a lost report only loses figures */ }
}

function readouts(s) {
  $("r-s").textContent = fmt(s.s_m, 1);
  $("r-speed").textContent = fmt(s.speed_mps, 2);
  $("r-limit").textContent = fmt(s.speed_limit_mps, 2);
  $("r-beta").textContent = fmt(s.beta, 3);
  $("r-w").textContent = fmt(s.w, 1);
  $("r-e").textContent = fmt(s.e, 3);
  $("r-tauh").textContent = fmt(s.tau_h_nm, 3);
  $("r-taua").textContent = fmt(s.tau_a_nm, 3);
  $("r-flags").textContent = (s.flags || []).join(", ") || "none";
}

function legend() {
  const box = $("legend");
  box.replaceChildren();
  for (const strip of STRIPS) {
    for (const [, colour, label] of strip.series) {
      box.append(el("span", {}, el("i", { style: `background:${colour}` }), label));
    }
  }
}

function surv(sv) {
  return sv && sv.n ? `${fmt(sv.accuracy_pct, 0)} % of ${sv.n}` : "–";
}

// a long name (surveillance_page) may wrap after its underscores, never inside a word
const breakable = (name) => name.split("_").flatMap((part, i) => (i ? [el("wbr"), `_${part}`] : [part]));

function onHealth(h) {
  if (!h) return;
  ui.health = h;
  probe.health = h;
  showReach();
  setEstop(h.estop.active, h.estop.reason);
  $("h-estop").textContent = h.estop.active ? `ACTIVE${h.estop.reason ? ` (${h.estop.reason})` : ""}` : "released";
  const eyes = h.eyes;
  $("h-eyes").textContent = eyes ? `${eyes.device || "tracker"}: ${eyes.link || "no status"}${eyes.detail ? ` (${eyes.detail})` : ""}` : "no eye tracker on the bus";
  $("h-estimator").textContent = eyes && eyes.estimator ? `${eyes.estimator} (${eyes.source})` : "–";
  $("r-surv").textContent = surv(h.surveillance);
  const body = $("processes").tBodies[0];
  body.replaceChildren(...h.processes.map((p) => {
    const bad = p.launcher === "crashed" || p.alive === false;
    const warn = p.launcher === "restarting" || p.status_stale || p.stale_inputs.length;
    return el("tr", { class: bad ? "bad" : "" },
      el("th", { scope: "row" }, ...breakable(p.name)),
      el("td", {}, el("span", { class: `pill ${p.alive ? "ok" : p.alive === false ? "crit" : ""}` }, p.alive === null ? "?" : p.alive ? "yes" : "no")),
      el("td", {}, el("span", { class: `pill ${p.launcher === "crashed" ? "crit" : p.launcher === "restarting" ? "warn" : ""}` }, p.launcher || "–"),
        p.restarts ? ` ${p.restarts}×` : ""),
      el("td", {}, p.status_stale ? el("span", { class: "pill warn" }, "silent") : (p.state || "–"),
        warn && p.stale_inputs.length ? el("div", { class: "pill warn" }, `stale ${p.stale_inputs.join(", ")}`) : ""));
  }));
  renderAlerts();
}

function renderAlerts() {
  const now = performance.now();
  ui.recentHits = ui.recentHits.filter((a) => now - a.at < 10000);
  const list = ui.health ? ui.health.alerts.slice() : [];
  if (!list.some((a) => a.id.startsWith("hit-"))) {
    for (const a of ui.recentHits) list.unshift({ id: "hit-now", level: "critical", text: a.text });
  }
  const box = $("alerts");
  box.replaceChildren(...list.map((a) => el("div", { class: `alert ${a.level}`, "data-alert": a.id, role: a.level === "critical" ? "alert" : "status" },
    a.level === "critical" ? "⚠" : "•", a.text)));
}

function logEvent(text) {
  const ul = $("events");
  ul.prepend(el("li", {}, `${new Date().toLocaleTimeString()} ${text}`));
  while (ul.children.length > 50) ul.lastChild.remove();
}

// -- emergency stop -------------------------------------------------------------------------------

function setEstop(active, reason) {
  const b = $("estop");
  b.setAttribute("aria-pressed", active ? "true" : "false");
  b.firstChild.textContent = active ? "STOPPED" : "EMERGENCY STOP";
  $("estop-release").hidden = !active;
  document.body.dataset.estop = active ? "1" : "0";
  if (reason !== undefined) b.title = active ? `emergency stop active: ${reason}` : "Emergency stop: torque to zero at once (key Esc)";
}

async function estop() {
  if (!ui.token) return;
  try {
    await api("POST", "/api/estop", { reason: "experimenter (dashboard)" });
    setEstop(true, "experimenter (dashboard)");
    logEvent("emergency stop sent");
  } catch (e) {
    alertNow(`EMERGENCY STOP NOT SENT: ${e.message}. Use the wheel's stop or masc estop.`);
  }
}

function alertNow(text) {
  $("alerts").prepend(el("div", { class: "alert critical", role: "alert" }, "⚠", text));
}

$("estop").addEventListener("click", estop);
$("estop-release").addEventListener("click", async () => {
  const why = await confirmAction("Release the emergency stop? The wheel assists again only after the driver's resume button or Resume torque.", "Release");
  if (why === null) return;
  try {
    await api("POST", "/api/estop/release");
    setEstop(false);
  } catch (e) {
    controlMsg(e.message, true);
  }
});

// -- confirmation ---------------------------------------------------------------------------------

function confirmAction(text, ok = "Yes") {
  const d = $("confirm");
  $("confirm-text").textContent = text;
  $("confirm-ok").textContent = ok;
  $("confirm-reason").value = "";
  d.returnValue = "";
  d.showModal();
  $("confirm-cancel").focus();
  return new Promise((resolve) => {
    d.addEventListener("close", () => resolve(d.returnValue === "ok" ? $("confirm-reason").value : null), { once: true });
  });
}

// -- lists ----------------------------------------------------------------------------------------

async function refreshAll() {
  if (!ui.token) return;
  try {
    await refreshLists();
    await pollSession();
  } catch { /* shown by the reachability banner */ }
}

async function refreshLists() {
  const [studies, participants, sessions] = await Promise.all([
    api("GET", "/api/studies"), api("GET", "/api/participants"), api("GET", "/api/sessions"),
  ]);
  ui.studies = studies;
  fillSelect($("study-select"), studies.map((s) => [s.name, `${s.name}: ${s.title || ""}`]), $("study-select").value || "demo");
  showStudy();
  const ptable = $("participants").tBodies[0];
  ptable.replaceChildren(...participants.map((p) => el("tr", {},
    el("th", { scope: "row" }, p.code),
    el("td", {}, p.sessions.map((s) => `#${s.id} ${s.study} (${s.kind}${s.ended ? `, ${s.ended}` : ""})`).join("; ") || "no session"))));
  fillSelect($("ns-participant"), participants.map((p) => [p.code, p.code]), $("ns-participant").value || (participants.length ? participants[participants.length - 1].code : ""));
  const cur = ui.sid !== null ? String(ui.sid) : sessions.length ? String(sessions[sessions.length - 1].id) : "";
  fillSelect($("session-select"), sessions.map((s) => [String(s.id), `#${s.id} ${s.participant} ${s.study} (${s.kind}, ${s.executor})${s.ended ? ` – ${s.ended}` : ""}`]), cur);
  if (sessions.length && ui.sid === null) selectSession(Number(cur));
  $("session-none").hidden = sessions.length > 0;
}

function fillSelect(sel, items, value) {
  const old = [...sel.options].map((o) => `${o.value}|${o.text}`).join(",");
  const now = items.map(([v, t]) => `${v}|${t}`).join(",");
  if (old !== now) sel.replaceChildren(...items.map(([v, t]) => el("option", { value: v }, t)));
  if (items.some(([v]) => v === value)) sel.value = value;
}

$("study-select").addEventListener("change", showStudy);

async function showStudy() {
  const name = $("study-select").value;
  const st = ui.studies.find((s) => s.name === name);
  if (!st) return;
  $("study-info").textContent = `${st.conditions.length} conditions, ${st.participants} participants, surveys ${st.surveys.join(", ") || "none"}${st.surveys_per_half.length ? `, per half ${st.surveys_per_half.join(", ")}` : ""}${st.expected_minutes ? `; about ${st.expected_minutes} min a session` : ""}`;
  if (ui.scheduleOf === name) return;
  ui.scheduleOf = name;
  try {
    const sched = await api("GET", `/api/studies/${encodeURIComponent(name)}/schedule`);
    if (ui.scheduleOf !== name) return; // another study was chosen meanwhile
    const rows = Object.entries(sched);
    const n = rows.length ? rows[0][1].length : 0;
    const head = el("tr", {}, el("th", { scope: "col" }, "participant"), ...Array.from({ length: n }, (_, i) => el("th", { scope: "col" }, `${i + 1}`)));
    $("schedule").tBodies[0].replaceChildren(head, ...rows.map(([code, order]) => el("tr", {}, el("th", { scope: "row" }, code), ...order.map((c) => el("td", {}, c)))));
  } catch (e) {
    $("schedule").tBodies[0].replaceChildren(el("tr", {}, el("td", {}, e.message)));
  }
}

$("study-template").addEventListener("click", async () => {
  const name = $("study-select").value;
  try {
    const st = await api("GET", `/api/studies/${encodeURIComponent(name)}`);
    const def = { ...st.definition, name: `${name}-custom` };
    $("study-json").value = JSON.stringify(def, null, 2);
  } catch (e) {
    msg($("study-msg"), e.message, true);
  }
});

$("study-create").addEventListener("click", async () => {
  let def;
  try {
    def = JSON.parse($("study-json").value);
  } catch (e) {
    msg($("study-msg"), `not JSON: ${e.message}`, true);
    return;
  }
  try {
    const st = await api("POST", "/api/studies", def);
    msg($("study-msg"), `study ${st.name} created: ${st.conditions.length} conditions`);
    ui.scheduleOf = null;
    await refreshLists();
    $("study-select").value = st.name;
    showStudy();
  } catch (e) {
    msg($("study-msg"), e.message, true);
  }
});

function msg(node, text, bad = false) {
  node.textContent = text;
  node.className = bad ? "error" : "okmsg";
  node.setAttribute("role", bad ? "alert" : "status");
}

$("participant-add").addEventListener("click", async () => {
  const code = $("participant-code").value.trim();
  try {
    const p = await api("POST", "/api/participants", code ? { code } : {});
    msg($("participant-msg"), `participant ${p.code} added`);
    $("participant-code").value = "";
    await refreshLists();
    $("ns-participant").value = p.code;
  } catch (e) {
    msg($("participant-msg"), e.message, true);
  }
});

$("session-create").addEventListener("click", async () => {
  const body = {
    participant: $("ns-participant").value,
    study: $("study-select").value,
    kind: $("ns-kind").value,
    executor: $("ns-executor").value,
    seed: Number($("ns-seed").value || 0),
    training: $("ns-training").checked,
  };
  try {
    const s = await api("POST", "/api/sessions", body);
    msg($("session-msg"), `session #${s.id} created: ${body.participant} in ${body.study}`);
    ui.sid = s.id;
    await refreshLists();
    selectSession(s.id);
  } catch (e) {
    msg($("session-msg"), e.message, true);
  }
});

$("session-select").addEventListener("change", () => selectSession(Number($("session-select").value)));
$("session-refresh").addEventListener("click", refreshAll);

function selectSession(sid) {
  if (ui.sid !== sid) {
    $("pair").hidden = true;
    $("plot").hidden = true;
    ui.attemptsKey = "";
    ui.lastResultKey = "";
    ui.attempts = [];
  }
  ui.sid = sid;
  $("session-select").value = String(sid);
  pollSession();
}

// -- the session ----------------------------------------------------------------------------------

async function pollSession() {
  if (ui.sid === null || !ui.token) return;
  let st;
  try {
    st = await api("GET", `/api/sessions/${ui.sid}`);
  } catch (e) {
    if (!(e instanceof Unreachable)) $("s-error").textContent = e.message;
    return;
  }
  ui.state = st;
  renderSession(st);
  const key = `${st.progress.attempts}|${st.phase}|${st.progress.step}`;
  if (key !== ui.attemptsKey) {
    ui.attemptsKey = key;
    loadAttempts();
  }
}

function dueText(d, st) {
  switch (d.kind) {
    case "consent": return "Waiting for the participant's consent (survey page)";
    case "survey": return `Survey ${d.step} on the participant's page: ${d.pages.map((p) => `${p.survey}${p.half ? ` (half ${p.half})` : ""}${p.pairwise ? " + pairs" : ""}`).join(", ")}`;
    case "setup": return `Set-up: ${d.step.replace("_", " ")}`;
    case "trial": return `${d.phase === "training" ? "Training" : "Trial"} ${d.position}: ${d.label}, track ${d.track}, attempt ${st.running ? d.attempt : d.attempt + 1}${st.running ? ` (${st.phase})` : ""}`;
    case "break": return `Break after trial ${d.after}`;
    case "done": return `Session done: ${d.reason}${d.detail ? ` (${d.detail})` : ""}`;
    default: return d.kind;
  }
}

function renderSession(st) {
  $("session-view").hidden = false;
  const d = st.due;
  $("due").textContent = dueText(d, st);
  document.body.dataset.due = d.kind;
  document.body.dataset.phase = st.phase;
  $("s-participant").textContent = st.participant;
  $("s-study").textContent = st.study;
  $("s-kind").textContent = `${st.kind}, ${st.executor}`;
  $("s-consent").textContent = st.consent;
  $("s-phase").textContent = st.phase + (st.running ? ` ${st.running}` : "");
  $("s-order").textContent = st.order.join(" → ");
  const p = st.progress;
  $("p-training").max = Math.max(1, p.training_total);
  $("p-training").value = p.training_done;
  $("p-training-text").textContent = `${p.training_done} of ${p.training_total}`;
  $("p-trials").max = Math.max(1, p.trials_total);
  $("p-trials").value = p.trials_done;
  $("p-trials-text").textContent = `${p.trials_done} of ${p.trials_total}, ${p.attempts} attempts`;
  $("s-error").textContent = st.error || "";
  const idle = st.phase === "idle";
  const live = st.executor === "realtime";
  const running = st.running !== null;
  const done = d.kind === "done";
  $("btn-start").disabled = !(d.kind === "trial" && idle && live);
  $("btn-go").disabled = !running;
  $("btn-restart").disabled = !(d.kind === "trial" && live);
  $("btn-stop").disabled = !running;
  $("btn-resume").disabled = !running;
  $("btn-next").disabled = done || d.kind === "consent" || running || st.phase === "simulating" || st.phase === "measuring";
  $("btn-next").firstChild.textContent = d.kind === "break" ? "Break done" : "Next (skip)";
  $("btn-abort").disabled = done || st.phase === "simulating";
  $("btn-simulate").hidden = !(st.kind === "simulated" && st.executor === "inprocess");
  $("btn-simulate").disabled = done || st.phase === "simulating";
  $("setup-due").hidden = d.kind !== "setup";
  if (d.kind === "setup") {
    $("setup-text").textContent = d.step === "wheel"
      ? "Hands off the wheel, wheel centred: measure the torque sensor's zero and drift, the range and autocentre."
      : d.step === "eye_calibration" ? "Calibrate the eye tracker with its own software, then mark it done."
        : `Pupil baseline: the participant looks at the road, no task, while the eye tracker records ${d.detail.recordings || 2} × ${d.detail.seconds || 30} s.`;
    $("btn-measure").hidden = !(d.step === "wheel" || d.step === "pupil_baseline");
    $("btn-measure").firstChild.textContent = d.step === "pupil_baseline" ? "Record the pupil baseline" : "Measure the wheel";
    const m = st.measuring || {};
    $("btn-measure").disabled = st.phase === "measuring";
    $("btn-setup-done").disabled = st.phase === "measuring";
    $("btn-setup-failed").disabled = st.phase === "measuring";
    $("setup-progress").hidden = !m.step;
    if (m.step) {
      $("setup-progress").textContent = m.recording
        ? `Recording ${m.recording} of ${m.of}: ${fmt(m.elapsed_s, 1)} of ${m.seconds} s, ${m.samples} samples`
        : m.readings !== undefined
          ? `Measuring the wheel, hands off: ${fmt(m.elapsed_s, 1)} of ${m.seconds} s, ${m.readings} readings`
          : "Starting…";
    }
  }
  // a measurement's "under way" line goes when it has ended (its result is in the table)
  if (!(st.measuring || {}).step && $("control-msg").dataset.measuring) controlMsg("");
  const rows = Object.entries(st.setup || {}).map(([step, r]) => el("tr", {},
    el("th", { scope: "row" }, step.replace("_", " ")),
    el("td", {}, el("span", { class: `pill ${r.ok ? "ok" : "crit"}` }, r.ok ? "ok" : "failed")),
    el("td", { class: "mono" }, Object.entries(r).filter(([k]) => k !== "ok").map(([k, v]) => `${k} ${setupValue(k, v)}`).join(", "))));
  $("setup-results").tBodies[0].replaceChildren(...rows);
  if (st.last_result && st.last_result.trial) renderResult(st.last_result);
  else if (!ui.attempts || !ui.attempts.length) renderResult(null);
}

// a set-up result's value: counts as they are, other numbers to 3 decimals, the pupil
// recordings as valid/samples each
function setupValue(k, v) {
  if (typeof v === "number") return /samples|readings|valid/.test(k) ? String(v) : fmt(v, 3);
  if (Array.isArray(v)) return v.map((x) => (x && typeof x === "object" ? `${x.valid}/${x.samples} valid` : String(x))).join(" · ");
  return String(v);
}

function controlMsg(text, bad = false, measuring = false) {
  const n = $("control-msg");
  n.textContent = text;
  n.className = bad ? "error" : "muted";
  if (measuring) n.dataset.measuring = "1";
  else delete n.dataset.measuring;
}

async function act(label, method, path, body) {
  controlMsg(`${label}…`);
  try {
    const r = await api(method, path, body);
    controlMsg(`${label}: done`);
    await pollSession();
    return r;
  } catch (e) {
    controlMsg(`${label}: ${e.message}`, true);
    return null;
  }
}

const S = () => `/api/sessions/${ui.sid}`;
const actions = {
  start: () => act("start", "POST", `${S()}/trial/start`, { start_on: $("start-on").value }),
  go: () => act("go", "POST", `${S()}/trial/go`),
  restart: async () => {
    const why = await confirmAction("Restart this trial? The attempt under way is ended and kept, flagged: its data is not used for the trial's results.", "Restart");
    if (why !== null) await act("restart", "POST", `${S()}/trial/restart`, { reason: why });
  },
  stop: () => act("stop", "POST", `${S()}/trial/stop`, { reason: "" }),
  resume: () => act("resume", "POST", `${S()}/trial/resume`),
  next: async () => {
    const d = ui.state && ui.state.due;
    if (!d) return;
    if (d.kind === "break") return act("break done", "POST", `${S()}/break-done`);
    const why = await confirmAction(`Skip ${d.kind === "trial" ? "this trial and its surveys" : `this ${d.kind}`}? Nothing of it will be in trials.csv.`, "Skip");
    if (why !== null) await act("skip", "POST", `${S()}/skip`, { reason: why });
  },
  abort: async () => {
    const why = await confirmAction("Abort the session (the participant withdraws)? The data so far is kept; nothing more is run.", "Abort session");
    if (why !== null) await act("abort", "POST", `${S()}/abort`, { reason: why });
  },
  simulate: () => act("simulate", "POST", `${S()}/simulate`),
  measure: async () => {
    // measured in the background: the session's state shows its progress, then its result
    // (a failed check names its reason under the session and stays due)
    const d = ui.state && ui.state.due;
    const pupil = d && d.kind === "setup" && d.step === "pupil_baseline";
    const what = pupil ? "record the pupil baseline" : "measure the wheel";
    const r = await act(what, "POST", `${S()}/setup/${pupil ? "pupil_baseline" : "wheel"}`, { measure: true });
    if (r) controlMsg(`${pupil ? "recording the pupil baseline" : "measuring the wheel"}: its progress is under Set-up`, false, true);
  },
};
const setupMark = (ok) => {
  const d = ui.state && ui.state.due;
  if (d && d.kind === "setup") act(`set-up ${d.step}`, "POST", `${S()}/setup/${d.step}`, { ok, result: { marked_by: "experimenter" } });
};
$("btn-start").addEventListener("click", actions.start);
$("btn-go").addEventListener("click", actions.go);
$("btn-restart").addEventListener("click", actions.restart);
$("btn-stop").addEventListener("click", actions.stop);
$("btn-resume").addEventListener("click", actions.resume);
$("btn-next").addEventListener("click", actions.next);
$("btn-abort").addEventListener("click", actions.abort);
$("btn-simulate").addEventListener("click", actions.simulate);
$("btn-measure").addEventListener("click", actions.measure);
$("btn-setup-done").addEventListener("click", () => setupMark(true));
$("btn-setup-failed").addEventListener("click", () => setupMark(false));

// keys: Esc always stops; the others only outside text fields and with no modifier
const KEYS = { s: "btn-start", g: "btn-go", r: "btn-restart", t: "btn-stop", u: "btn-resume", n: "btn-next", a: "btn-abort", m: "btn-measure" };
document.addEventListener("keydown", (ev) => {
  if (ev.key === "Escape") {
    if (ui.token) {
      ev.preventDefault();
      estop();
    }
    return;
  }
  if (ev.repeat || ev.ctrlKey || ev.metaKey || ev.altKey || !ui.token) return;
  const tag = (ev.target.tagName || "").toLowerCase();
  if (["input", "textarea", "select"].includes(tag) || $("confirm").open) return;
  const id = KEYS[ev.key.toLowerCase()];
  const b = id && $(id);
  if (b && !b.disabled && !b.hidden && !$("session-view").hidden) {
    ev.preventDefault();
    b.click();
  }
});

// -- the participant's page -------------------------------------------------------------------------

$("btn-pair").addEventListener("click", async () => {
  if (ui.sid === null) return;
  try {
    const p = await api("POST", `${S()}/pairing`);
    const url = `${location.origin}${p.path}`;
    $("pair-code").textContent = p.code;
    $("pair-link").href = url;
    $("pair-expiry").textContent = `works once, for ${Math.round(p.expires_in_s / 60)} minutes`;
    const box = $("pair-qr");
    box.replaceChildren();
    if (window.qrcode) {
      const q = window.qrcode(0, "M");
      q.addData(url);
      q.make();
      box.innerHTML = q.createSvgTag({ cellSize: 4, margin: 2, scalable: true });
    } else {
      box.textContent = "(no QR code module)";
    }
    $("pair").hidden = false;
  } catch (e) {
    controlMsg(e.message, true);
  }
});

// -- attempts and results -------------------------------------------------------------------------

async function loadAttempts() {
  let list;
  try {
    list = await api("GET", `${S()}/attempts`);
  } catch { return; }
  ui.attempts = list;
  const ended = list.filter((a) => a.state !== "running");
  if (ui.state && !(ui.state.last_result && ui.state.last_result.trial) && ended.length) {
    // an in-silico session reports no last result: its last attempt is the one to show
    const a = ended[ended.length - 1];
    renderResult({ trial: a.trial_id, ended_by: a.state, reason: a.flags.join(", "), metrics: a.metrics });
  }
  const body = $("attempts").tBodies[0];
  body.replaceChildren(...list.map((a) => {
    const [, participant, trial] = a.log.split("/");
    const m = a.metrics || {};
    return el("tr", { "data-trial": a.trial_id },
      el("th", { scope: "row" }, `${a.phase} ${a.position}.${a.attempt + 1}`),
      el("td", {}, a.label),
      el("td", {}, a.state),
      el("td", {}, a.flags.join(", ") || "–"),
      el("td", {}, fmt(m.lane_keeping_error_m, 3)),
      el("td", {}, fmt(m.obstacles_hit, 0)),
      el("td", {}, fmt(m.detection_accuracy_pct, 0)),
      el("td", {},
        el("button", { type: "button", class: "secondary", onclick: () => showPlot(participant, trial), "aria-label": `figure of ${a.trial_id}` }, "figure"), " ",
        el("button", { type: "button", class: "secondary", onclick: () => download(`/api/exports/logs/${participant}/${trial}/trial.mcap`, `${trial}.mcap`), "aria-label": `log of ${a.trial_id}` }, "log")));
  }));
}

function renderResult(r) {
  const key = JSON.stringify(r || {});
  if (key === ui.lastResultKey) return;
  ui.lastResultKey = key;
  if (!r || !r.trial) {
    $("last-result").textContent = "no attempt has ended yet";
    $("last-metrics").replaceChildren();
    return;
  }
  $("last-result").textContent = `${r.trial}: ended by ${r.ended_by}${r.reason ? ` (${r.reason})` : ""}`;
  const m = r.metrics || {};
  $("last-metrics").replaceChildren(...Object.entries(m).filter(([, v]) => v !== null && typeof v !== "object")
    .flatMap(([k, v]) => [el("dt", {}, k), el("dd", { class: "mono" }, typeof v === "number" ? fmt(v, 3) : String(v))]));
  const st = ui.state;
  if (st) showPlot(st.participant, r.trial);
}

async function showPlot(participant, trial) {
  const img = $("plot");
  try {
    const r = await api("GET", `/api/exports/logs/${participant}/${trial}/plot.png`, undefined, { raw: true, timeoutMs: 60000 });
    const blob = await r.blob();
    if (img.src.startsWith("blob:")) URL.revokeObjectURL(img.src);
    img.src = URL.createObjectURL(blob);
    img.alt = `figure of ${trial}: path, lateral error, torques, beta, w and speed`;
    img.dataset.trial = trial;
    img.hidden = false;
  } catch (e) {
    img.hidden = true;
    $("last-result").textContent += ` (no figure: ${e.message})`;
  }
}

async function download(path, name) {
  try {
    const r = await api("GET", path, undefined, { raw: true, timeoutMs: 120000 });
    const blob = await r.blob();
    const a = el("a", { href: URL.createObjectURL(blob), download: name });
    document.body.append(a);
    a.click();
    setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
    msg($("export-msg"), `${name} downloaded`);
  } catch (e) {
    msg($("export-msg"), `${name}: ${e.message}`, true);
  }
}

$("dl-trials").addEventListener("click", () => {
  const s = $("study-select").value;
  download(`/api/exports/${encodeURIComponent(s)}/trials.csv`, `${s}-trials.csv`);
});
$("dl-surveys").addEventListener("click", () => {
  const s = $("study-select").value;
  download(`/api/exports/${encodeURIComponent(s)}/surveys.csv`, `${s}-surveys.csv`);
});

// -- start ----------------------------------------------------------------------------------------

window.addEventListener("resize", () => { ui.dirty = true; });
if (ui.token) {
  signIn(ui.token).then((err) => {
    if (err) {
      $("login-error").textContent = err;
      sessionStorage.removeItem(TOKEN_KEY);
    }
  });
} else {
  $("token").focus();
}
