// The participant's survey page: consent, questionnaires and surveys, one page at a time, from
// the definitions the service sends (schemas/survey.py). Opened with a one-time pairing code; the
// participant token is kept for this tab only (docs/dashboard.md).
import { ApiError, Unreachable, call, el, newKey } from "/ui/static/common.js";

const TOKEN_KEY = "masc-participant-token";
const main = document.getElementById("main");
const offline = document.getElementById("offline");
const ui = { token: sessionStorage.getItem(TOKEN_KEY), view: "", step: "", busy: false, polling: false, last: null };
const probe = { view: "", step: "", submitted: [], lastBody: null, reachable: true };
window.mascSurvey = probe;

function setView(view, step = "") {
  ui.view = view;
  ui.step = step;
  probe.view = view;
  probe.step = step;
  document.body.dataset.view = view;
}

function reachable(ok) {
  probe.reachable = ok;
  offline.hidden = ok;
  offline.textContent = ok ? "" : "Cannot reach the experimenter's computer. Your answers on this page are kept; " +
    "it goes on by itself when the connection is back.";
}

const api = (method, path, body) => call(ui.token, method, path, body)
  .then((r) => { reachable(true); return r; })
  .catch((e) => { if (e instanceof Unreachable) reachable(false); throw e; });

// -- pairing ----------------------------------------------------------------------------------------

async function pair(code) {
  try {
    const r = await call(null, "POST", "/api/participant/pair", { code });
    reachable(true);
    ui.token = r.participant_token;
    sessionStorage.setItem(TOKEN_KEY, ui.token);
    return "";
  } catch (e) {
    if (e instanceof Unreachable) reachable(false);
    return e instanceof ApiError ? e.message : "the experimenter's computer cannot be reached: try again";
  }
}

function showPairing(problem = "") {
  setView("pair");
  const input = el("input", { id: "code", autocomplete: "off", autocapitalize: "characters", spellcheck: "false", required: true, "aria-describedby": "code-help" });
  const err = el("p", { class: "problem", role: "alert" }, problem);
  const form = el("form", { class: "card" },
    el("h1", {}, "Questionnaires"),
    el("p", { id: "code-help" }, "Please enter the code the experimenter gives you."),
    el("label", { for: "code" }, "Code"), " ", input,
    el("div", { class: "nav" }, el("span"), el("button", { type: "submit" }, "Open")),
    err);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const msg = await pair(input.value);
    if (msg) err.textContent = msg;
    else poll();
  });
  main.replaceChildren(form);
  input.focus();
}

// -- what is due --------------------------------------------------------------------------------------

async function poll() {
  if (!ui.token) {
    if (ui.view !== "pair") showPairing();
    return;
  }
  if (ui.polling) return;
  ui.polling = true;
  try {
    const st = await api("GET", "/api/participant/state");
    ui.last = st;
    render(st);
  } catch (e) {
    if (e instanceof ApiError && (e.status === 401 || e.status === 403)) {
      sessionStorage.removeItem(TOKEN_KEY);
      ui.token = null;
      showPairing("This page's code is no longer valid: please ask the experimenter for a new one.");
    }
  } finally {
    ui.polling = false;
  }
}

function render(st) {
  const d = st.due;
  if (ui.busy) return;
  if (d.kind === "consent") {
    if (ui.view !== "consent") showConsent(st.surveys.consent);
  } else if (d.kind === "survey") {
    if (ui.view !== "survey" || ui.step !== d.step) showSurvey(d, st.surveys, st.tlx_pairs || []);
  } else if (d.kind === "done") {
    if (ui.view !== "done") showDone(d);
  } else if (ui.view !== "wait" || ui.waitKind !== d.kind) {
    if (ui.view !== "thanks" || performance.now() - ui.thanksAt > 2500) showWait(d, st.progress);
  }
}

function showWait(d, progress) {
  setView("wait");
  ui.waitKind = d.kind;
  const hint = { trial: "The next drive starts soon.", setup: "The experimenter is setting up the equipment.",
    break: "Time for a break. The experimenter will tell you when to go on." }[d.kind] || "";
  main.replaceChildren(el("div", { class: "card wait" },
    el("h1", {}, "Please wait for the experimenter."),
    el("p", {}, hint),
    progress && progress.trials_total ? el("p", { class: "muted" }, `Drives done: ${progress.trials_done} of ${progress.trials_total}`) : null));
}

function showDone(d) {
  setView("done");
  const text = d.reason === "completed" ? "The session is complete. Thank you for taking part!" : "The session has ended. Thank you.";
  main.replaceChildren(el("div", { class: "card wait" }, el("h1", {}, text), el("p", {}, "Please tell the experimenter.")));
}

function showThanks() {
  setView("thanks");
  ui.thanksAt = performance.now();
  main.replaceChildren(el("div", { class: "card wait" }, el("h1", {}, "Thank you: your answers are saved."), el("p", {}, "Please wait for the experimenter.")));
}

// -- consent ------------------------------------------------------------------------------------------

function showConsent(def) {
  setView("consent");
  const item = def.items[0];
  const box = el("input", { type: "checkbox", id: "agree" });
  const go = el("button", { type: "submit", disabled: true }, "Continue");
  const no = el("button", { type: "button", class: "secondary" }, "I do not want to take part");
  const err = el("p", { class: "problem", role: "alert" });
  box.addEventListener("change", () => { go.disabled = !box.checked; });
  const form = el("form", { class: "card" },
    el("h1", {}, def.title),
    el("p", {}, def.instructions),
    el("label", { class: "check", for: "agree" }, box, item.text),
    el("div", { class: "nav" }, no, go), err);
  let declining = false;
  no.addEventListener("click", async () => {
    if (!declining) {
      declining = true;
      no.textContent = "Press again to confirm: this ends the session";
      return;
    }
    await sendConsent(false, [go, no], err);
  });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (box.checked) await sendConsent(true, [go, no, box], err);
  });
  main.replaceChildren(form);
}

async function sendConsent(agree, controls, err) {
  ui.busy = true;
  controls.forEach((c) => { c.disabled = true; });
  try {
    await api("POST", "/api/participant/consent", { agree });
    probe.submitted.push("consent");
    ui.busy = false;
    if (agree) showThanks();
    poll();
  } catch (e) {
    ui.busy = false;
    controls.forEach((c) => { c.disabled = false; });
    if (e instanceof ApiError && e.status === 409) return poll();
    err.textContent = e instanceof Unreachable ? "Not sent: the experimenter's computer cannot be reached. Please try again in a moment." : e.message;
  }
}

// -- surveys ------------------------------------------------------------------------------------------

function keyOf(step) {
  const k = `masc-survey-key-${step}`;
  let key = sessionStorage.getItem(k);
  if (!key) {
    key = newKey();
    sessionStorage.setItem(k, key);
  }
  return key;
}

function nameOf(item) {
  const i = item.text.indexOf(": ");
  return i > 0 ? [item.text.slice(0, i), item.text.slice(i + 2)] : [item.text, ""];
}

function points(item) {
  if (item.min === null || item.max === null || !item.step) return [];
  const n = Math.round((item.max - item.min) / item.step);
  return Array.from({ length: n + 1 }, (_, i) => +(item.min + i * item.step).toFixed(6));
}

function showSurvey(due, defs, pairs) {
  setView("survey", due.step);
  // one screen per page, and one more for the pairs of a TLX page that asks for them
  const answers = due.pages.map((p) => ({ survey: p.survey, half: p.half, answers: {}, pairwise: [] }));
  const screens = [];
  due.pages.forEach((p, i) => {
    screens.push({ page: i, kind: "items" });
    if (p.pairwise) screens.push({ page: i, kind: "pairs" });
  });
  let at = 0;
  const draw = () => {
    const sc = screens[at];
    const page = due.pages[sc.page];
    const def = defs[page.survey];
    const ans = answers[sc.page];
    const half = page.half ? ` (${page.half === 1 ? "first" : "second"} half of the track)` : "";
    const err = el("p", { class: "problem", role: "alert", id: "problem" });
    const body = sc.kind === "items" ? def.items.map((it) => itemView(it, ans)) : pairsView(def, pairs, ans);
    const back = at > 0 ? el("button", { type: "button", class: "secondary", onclick: () => { at -= 1; draw(); } }, "Back") : el("span");
    const last = at === screens.length - 1;
    const next = el("button", { type: "submit", id: last ? "submit" : "next" }, last ? "Submit" : "Next");
    const fs = el("fieldset", { id: "screen" }, ...body);
    const form = el("form", { class: "card", "data-survey": page.survey, "data-screen": sc.kind, novalidate: true },
      el("p", { class: "muted" }, `Page ${at + 1} of ${screens.length}`),
      el("h1", {}, `${sc.kind === "pairs" ? "Which contributed more to your workload?" : def.title}${half}`),
      el("p", {}, sc.kind === "pairs" ? "For each pair, choose the one that contributed more to the workload of the trial you just drove." : def.instructions),
      fs, el("div", { class: "nav" }, back, next), err);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const missing = sc.kind === "items" ? missingItems(def, ans) : missingPairs(pairs, ans);
      if (missing.length) {
        err.textContent = `Please answer: ${missing.map((m) => m[0]).join(", ")}`;
        const first = document.getElementById(missing[0][1]);
        if (first) first.focus();
        return;
      }
      if (!last) {
        at += 1;
        draw();
        window.scrollTo(0, 0);
        return;
      }
      fs.disabled = true;
      next.disabled = true;
      back.disabled = true;
      next.textContent = "Sending…";
      const ok = await submit(due.step, answers, err);
      if (!ok) {
        fs.disabled = false;
        next.disabled = false;
        back.disabled = false;
        next.textContent = "Submit";
      }
    });
    main.replaceChildren(form);
    const firstInput = form.querySelector("input");
    if (firstInput) firstInput.focus({ preventScroll: true });
  };
  draw();
}

function missingItems(def, ans) {
  const out = [];
  for (const it of def.items) {
    const v = ans.answers[it.id];
    const ok = it.kind === "number" ? typeof v === "number" && Number.isFinite(v) && v >= it.min && v <= it.max && onStep(v, it) : v !== undefined;
    if (!ok) out.push([nameOf(it)[0], `i-${it.id}`]);
  }
  return out;
}

function onStep(v, it) {
  if (!it.step) return true;
  const k = (v - (it.min || 0)) / it.step;
  return Math.abs(k - Math.round(k)) < 1e-6;
}

function missingPairs(pairs, ans) {
  return pairs.map((_, i) => i).filter((i) => !ans.pairwise[i]).map((i) => [`pair ${i + 1}`, `pair-${i}-0`]);
}

function itemView(it, ans) {
  const id = `i-${it.id}`;
  const [name, question] = nameOf(it);
  if (it.kind === "number") {
    const input = el("input", { type: "number", id, min: it.min, max: it.max, step: it.step || "any", inputmode: "decimal", "aria-describedby": `${id}-range` });
    if (ans.answers[it.id] !== undefined) input.value = ans.answers[it.id];
    input.addEventListener("input", () => {
      const v = input.value === "" ? undefined : Number(input.value);
      if (v === undefined) delete ans.answers[it.id];
      else ans.answers[it.id] = v;
    });
    return el("div", { class: "item" }, el("label", { for: id }, name), " ", input,
      el("span", { class: "muted", id: `${id}-range` }, ` ${it.min}–${it.max}`));
  }
  const pts = points(it);
  if (pts.length > 11) {
    // a slider: TLX 0-100 in steps of 5, the workload scale 0-20
    const mid = pts[Math.floor(pts.length / 2)];
    const has = ans.answers[it.id] !== undefined;
    const input = el("input", { type: "range", id, min: it.min, max: it.max, step: it.step, value: has ? ans.answers[it.id] : mid,
      class: has ? "" : "unset", "aria-describedby": `${id}-anchors`, "aria-valuetext": has ? String(ans.answers[it.id]) : "not answered yet" });
    const out = el("output", { class: "value", for: id, id: `${id}-value` }, has ? String(ans.answers[it.id]) : "–");
    const set = () => {
      ans.answers[it.id] = Number(input.value);
      input.classList.remove("unset");
      out.textContent = input.value;
      input.setAttribute("aria-valuetext", input.value);
    };
    input.addEventListener("input", set);
    input.addEventListener("change", set);
    input.addEventListener("pointerup", set);
    input.addEventListener("keyup", (ev) => { if (ev.key.startsWith("Arrow") || ev.key === "Home" || ev.key === "End" || ev.key.startsWith("Page")) set(); });
    const [lo, hi] = it.anchors || [String(it.min), String(it.max)];
    return el("div", { class: "item slider" },
      el("label", { for: id, style: "grid-column: 1 / span 2" }, el("strong", {}, name), question ? ` ${question}` : ""),
      input, out,
      el("div", { class: "anchors", id: `${id}-anchors` }, el("span", {}, lo), el("span", {}, hi)));
  }
  // a short scale: one button per point (SSQ: None..Severe; trust 1-7; Jian 1-7)
  const choices = pts.map((v, i) => {
    const r = el("input", { type: "radio", name: it.id, value: v, id: i === 0 ? id : `${id}-${i}` });
    if (ans.answers[it.id] === v) r.checked = true;
    r.addEventListener("change", () => { if (r.checked) ans.answers[it.id] = v; });
    let text = it.labels ? it.labels[i] : String(v);
    if (!it.labels && it.anchors && i === 0) text = `${v} ${it.anchors[0]}`;
    if (!it.labels && it.anchors && i === pts.length - 1) text = `${v} ${it.anchors[1]}`;
    return el("label", {}, r, text);
  });
  return el("fieldset", { class: "item" }, el("legend", {}, name, question ? ` ${question}` : ""), el("div", { class: "choices" }, choices));
}

function pairsView(def, pairs, ans) {
  const names = Object.fromEntries(def.items.map((it) => [it.id, nameOf(it)[0]]));
  return pairs.map(([a, b], i) => {
    const opt = (who, j) => {
      const r = el("input", { type: "radio", name: `pair-${i}`, value: who, id: `pair-${i}-${j}` });
      if (ans.pairwise[i] === who) r.checked = true;
      r.addEventListener("change", () => { if (r.checked) ans.pairwise[i] = who; });
      return el("label", {}, r, names[who] || who);
    };
    return el("fieldset", { class: "item pair" }, el("legend", {}, `Pair ${i + 1} of ${pairs.length}`), el("div", { class: "choices" }, opt(a, 0), opt(b, 1)));
  });
}

async function submit(step, answers, err) {
  const body = {
    key: keyOf(step),
    answers: answers.map((a) => ({ survey: a.survey, half: a.half, answers: a.answers, pairwise: a.pairwise })),
  };
  ui.busy = true;
  try {
    const r = await api("POST", `/api/participant/surveys/${encodeURIComponent(step)}`, body);
    probe.submitted.push(step);
    probe.lastBody = body;
    probe.lastStored = r.stored;
    ui.busy = false;
    showThanks();
    poll();
    return true;
  } catch (e) {
    ui.busy = false;
    if (e instanceof ApiError && e.status === 409) {
      // no longer due: stored already (another tab) or the experimenter moved on
      showThanks();
      poll();
      return true;
    }
    err.textContent = e instanceof Unreachable
      ? "Not sent yet: the experimenter's computer cannot be reached. Press Submit again when the red bar has gone."
      : `Not saved: ${e.message}`;
    return false;
  }
}

// -- start ----------------------------------------------------------------------------------------

async function start() {
  const m = /(?:^|[#&])pair=([A-Za-z0-9-]+)/.exec(location.hash);
  if (m) {
    // the code came in the fragment (never sent to the server); it works once: drop it
    history.replaceState(null, "", location.pathname);
    const problem = await pair(m[1]);
    if (problem) showPairing(problem);
  }
  await poll();
  setInterval(poll, 1000);
}
start();
