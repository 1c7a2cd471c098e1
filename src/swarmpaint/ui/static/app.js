// The SwarmPaint operator screen: connects to the operator server over a WebSocket, renders each
// snapshot (camera view, gesture state, gesture map, 3D flight zone, status, a shape suggested by
// shape assist, a user study's bar and questionnaire), and sends operator actions (buttons,
// keyboard shortcuts, mouse-drawn paths, the answers to a suggestion or a questionnaire).
// Reconnects by itself.

import { CameraView } from "./camera_view.js";
import { SceneView } from "./scene3d.js";
import { StudyPanel } from "./study.js";

const $ = (id) => document.getElementById(id);
const DEFAULT_SAFETY_M = 0.3;
const HOLD_CIRCUMFERENCE = 2 * Math.PI * 18;

const debug = {
  connected: false,
  connections: 0,
  snapshots: 0,
  frames: 0,
  lastSnapshot: null,
  sent: [],
  results: [],
  calibration: null,
  calibrationSeen: [],
  suggestionsSeen: [],
  dronePositions: () => [],
  previewPoints: () => 0,
  zoneExtent: () => 0,
  studyScene: () => null,
  send: (action) => send(action),
};
window.swarmpaint = debug;

let ws = null;
let awaiting = []; // types of the actions sent on this socket, not answered yet (answered in order)
let retryMs = 250;
let toastTimer = 0;

// The drawn path comes apart from the snapshots, once per change ({type: "path", version, path});
// each snapshot names the path_version it goes with.
const EMPTY_PATH = { strokes_px: [], processed_m: [] };
const ACK = JSON.stringify({ type: "ack" });
let drawnPath = { version: 0, path: EMPTY_PATH };

// The access cookie (set when the printed URL was opened) goes with the WebSocket handshake;
// nothing secret is put in the socket's URL.
function socketUrl() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const base = new URL("ws", location.href);
  return `${proto}//${base.host}${base.pathname}`;
}

function setConnection(state, text) {
  $("conn").dataset.state = state;
  $("conn-text").textContent = text;
  const banner = $("banner");
  banner.hidden = state === "open";
  if (state !== "open") banner.textContent = "Not connected to SwarmPaint — " + text;
}

function connect() {
  setConnection("connecting", "connecting…");
  ws = new WebSocket(socketUrl());
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    retryMs = 250;
    awaiting = [];
    drawnPath = { version: 0, path: EMPTY_PATH };
    debug.connected = true;
    debug.connections++;
    setConnection("open", "live");
  };
  ws.onmessage = (ev) => {
    const msg = typeof ev.data === "string" ? JSON.parse(ev.data) : decodeFrame(ev.data);
    if (msg.type === "action_result") return onResult(msg);
    if (msg.type === "path") {
      drawnPath = { version: msg.version, path: msg.path || EMPTY_PATH };
      return;
    }
    try {
      onSnapshot(msg);
    } finally {
      // Handled: the server sends the next (newest) snapshot only to a page that keeps up.
      const sock = ev.currentTarget;
      if (sock.readyState === WebSocket.OPEN) sock.send(ACK);
    }
  };
  ws.onclose = (ev) => {
    debug.connected = false;
    const why = ev.reason ? ` (${ev.reason})` : "";
    setConnection("closed", `reconnecting in ${(retryMs / 1000).toFixed(1)} s${why}`);
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 3000);
  };
}

// A snapshot comes as one binary frame (protocol.encode_frame): a uint32 length h, h bytes of JSON,
// padding to 4 bytes, then the per-drone arrays that the JSON's "binary" list places. Rows of an
// (n, 3) array become views into the one buffer: nothing is copied per drone.
const TEXT = new TextDecoder();
const TYPED = { float32: Float32Array, uint8: Uint8Array };
function decodeFrame(buffer) {
  const h = new DataView(buffer).getUint32(0, true);
  const msg = JSON.parse(TEXT.decode(new Uint8Array(buffer, 4, h)));
  const start = Math.ceil((4 + h) / 4) * 4;
  for (const { key, dtype, shape, offset } of msg.binary || []) {
    const data = new TYPED[dtype](buffer, start + offset, shape.reduce((a, b) => a * b, 1));
    const cols = shape[1];
    const value = cols ? Array.from({ length: shape[0] }, (_, i) => data.subarray(i * cols, (i + 1) * cols)) : data;
    const names = key.split(".");
    let target = msg;
    for (const name of names.slice(0, -1)) target = target[name] ??= {};
    target[names[names.length - 1]] = value;
  }
  delete msg.binary;
  return msg;
}

function send(action) {
  if (!ws || ws.readyState !== WebSocket.OPEN) {
    toast("not connected: action not sent", true);
    return false;
  }
  ws.send(JSON.stringify(action));
  debug.sent.push(action.type);
  awaiting.push(action.type);
  return true;
}

function onResult(msg) {
  debug.results.push(msg);
  study.onResult(msg, awaiting.shift());
  if (!msg.ok) toast(msg.reason, true);
  else if (msg.action === "mouse_path") toast(lower(debug.lastSnapshot?.mode) === "formation" ? "figure sent" : "path sent");
  else if (msg.action === "emergency_land") toast("EMERGENCY LAND sent", true);
}

function toast(text, error = false) {
  const el = $("toast");
  el.textContent = text;
  el.classList.toggle("error", error);
  el.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => { el.hidden = true; }, 2200);
}

const study = new StudyPanel(send);
debug.study = study.debug;
const camera = new CameraView($("camera"), (points) => send({ type: "mouse_path", points_px: points }));
let scene = null;
try {
  scene = new SceneView($("scene"));
  debug.dronePositions = () => scene.dronePositions();
  debug.previewPoints = () => scene.previewPoints();
  debug.zoneExtent = () => scene.zoneExtent();
  debug.studyScene = () => scene.studyInfo();
} catch (err) {
  $("scene").textContent = "3D view unavailable: " + err.message;
}

function onSnapshot(s) {
  if (!s.path) s.path = s.path_version === drawnPath.version ? drawnPath.path : EMPTY_PATH;
  debug.snapshots++;
  debug.lastSnapshot = s;
  camera.update(s);
  if (scene) scene.update(s);
  renderHeader(s);
  renderGesture(s);
  renderLegend(s);
  renderStatus(s);
  renderEvents(s.events || []);
  renderCalibration(s);
  renderAssist(s);
  study.update(s);
  renderNotice(s.notice);
}

function lower(v) { return String(v ?? "").toLowerCase(); }
function pretty(v) { return String(v ?? "—").replaceAll("_", " "); }

function renderHeader(s) {
  $("mode").textContent = pretty(s.mode);
  // in formation mode a stroke is a figure for the swarm, not a path (session/figures.py)
  const pen = (s.gesture_map || []).find((r) => lower(r.mode) === "formation" && r.command === "draw_figure");
  $("camera-hint").textContent = lower(s.mode) !== "formation" ? "draw with the mouse to send a path"
    : `draw a figure for the swarm: mouse${pen ? `, or hold ${pretty(pen.gesture)}` : ""}`;
  $("mode-pill").dataset.mode = lower(s.mode);
  $("phase").textContent = pretty(s.phase);
  $("phase-pill").dataset.phase = lower(s.phase);
  $("clock").textContent = `t = ${(s.t_s ?? 0).toFixed(1)} s`;
  const size = s.zone?.size_m;
  if (size) $("zone-size").textContent = `${size.map((v) => v.toFixed(1)).join(" × ")} m`;
}

function renderGesture(s) {
  const g = s.gesture || {};
  const name = lower(g.name || "none");
  const el = $("gesture-name");
  el.textContent = pretty(name);
  el.classList.toggle("none", name === "none" || name === "");
  const conf = Math.max(0, Math.min(1, g.confidence ?? 0));
  $("confidence-bar").style.width = `${(conf * 100).toFixed(0)}%`;
  $("confidence").textContent = `confidence ${(conf * 100).toFixed(0)} %`;
  $("stable").textContent = `stable ${pretty(g.stable || "none")} · ${(g.held_s ?? 0).toFixed(1)} s`;
  const p = s.pending;
  $("hold").hidden = !p;
  if (p) {
    const progress = Math.max(0, Math.min(1, p.progress ?? 0));
    $("hold-bar").style.strokeDashoffset = String(HOLD_CIRCUMFERENCE * (1 - progress));
    $("hold-command").textContent = pretty(p.command);
  }
}

let legendKey = "";
function renderLegend(s) {
  const map = s.gesture_map || [];
  const mode = lower(s.mode);
  const stable = lower(s.gesture?.stable);
  const pending = lower(s.pending?.command);
  const key = JSON.stringify(map) + mode + stable + pending;
  if (key === legendKey) return;
  legendKey = key;
  $("legend-mode").textContent = mode ? `· now: ${pretty(mode)}` : "";
  const current = map.filter((r) => lower(r.mode) === mode);
  const rows = current.map((row) => {
    const tr = document.createElement("tr");
    tr.classList.add("current");
    if (lower(row.gesture) === stable || lower(row.command) === pending) tr.classList.add("active");
    const cells = [["g", pretty(row.gesture)], ["c", pretty(row.command)], ["h", `hold ${(row.hold_s ?? 0).toFixed(1)} s`]];
    tr.replaceChildren(...cells.map(([cls, text]) => Object.assign(document.createElement("td"), { className: cls, textContent: text })));
    return tr;
  });
  if (!rows.length) {
    const td = Object.assign(document.createElement("td"), { textContent: "no gestures in this mode", className: "c" });
    rows.push(Object.assign(document.createElement("tr"), {}));
    rows[0].appendChild(td);
  }
  $("gesture-map").tBodies[0].replaceChildren(...rows);
  const others = new Map();
  for (const row of map) {
    if (lower(row.mode) === mode) continue;
    if (!others.has(row.mode)) others.set(row.mode, []);
    others.get(row.mode).push(row);
  }
  const groups = [...others.entries()].map(([m, list]) => {
    const span = document.createElement("span");
    span.append(Object.assign(document.createElement("span"), { className: "m", textContent: pretty(m) }));
    list.forEach((row, k) => {
      span.append(Object.assign(document.createElement("b"), { textContent: pretty(row.gesture) }), ` ${pretty(row.command)}${k + 1 < list.length ? " · " : ""}`);
    });
    return span;
  });
  $("other-modes").replaceChildren(...groups);
}

function renderStatus(s) {
  const st = s.status || {};
  const n = st.n_drones ?? (s.drones?.positions_m || []).length;
  $("airborne").textContent = `${st.airborne ?? 0} / ${n}`;
  const sep = st.min_separation_m;
  const safety = st.safety_distance_m ?? DEFAULT_SAFETY_M;
  const sepEl = $("separation");
  sepEl.textContent = sep == null ? "—" : `${sep.toFixed(2)} m`;
  sepEl.classList.toggle("bad", sep != null && sep < safety);
  sepEl.classList.toggle("good", sep != null && sep >= safety);
  sepEl.title = `safety distance ${safety.toFixed(2)} m`;
  const list = $("warnings");
  const warnings = st.warnings || [];
  if (list.dataset.key !== warnings.join("|")) {
    list.dataset.key = warnings.join("|");
    const items = warnings.map((w) => Object.assign(document.createElement("li"), { textContent: w }));
    if (!items.length) items.push(Object.assign(document.createElement("li"), { className: "clear", textContent: "no warnings" }));
    list.replaceChildren(...items);
  }
  $("scene-alert").hidden = lower(s.phase) !== "emergency";
}

function renderEvents(events) {
  const list = $("events");
  const key = events.join("|");
  if (list.dataset.key === key) return;
  list.dataset.key = key;
  list.replaceChildren(...events.slice().reverse().map((e) => Object.assign(document.createElement("li"), { textContent: pretty(e) })));
}

// What each gesture looks like (docs/gestures.md), for the calibration's prompt.
const GESTURE_LOOKS = {
  one: "index finger up",
  two: "index and middle finger up (V)",
  three: "three fingers up",
  four: "four fingers up, thumb folded",
  five: "open palm, all five fingers",
  okay: "thumb and index tips touching, three fingers up",
  rock: "index and little finger up (horns)",
  thumbs_up: "thumb up, other fingers folded",
  none: "relaxed hand, no gesture: move it about naturally",
};
const CALIB_DONE = new Set(["accepted", "refused", "failed"]);

function percent(v) { return v == null ? "—" : `${(100 * v).toFixed(0)} %`; }

function renderCalibration(s) {
  const c = s.calibration;
  const panel = $("calib");
  const opening = panel.hidden && !!c;
  panel.hidden = !c;
  debug.calibration = c || null;
  if (!c) return;
  if (opening) $("btn-calib-cancel").focus();
  panel.dataset.stage = c.stage;
  const done = CALIB_DONE.has(c.stage);
  $("calib-live").hidden = done;
  $("calib-result").hidden = !done;
  $("btn-calib-cancel").firstChild.textContent = done ? "Close " : "Cancel ";
  if (c.stage === "recording") renderCalibrationPrompt(c, s.gesture_map || []);
  else if (c.stage === "adapting") renderCalibrationAdapting(c);
  else renderCalibrationResult(c);
}

function renderCalibrationPrompt(c, map) {
  const holding = c.phase === "hold";
  if (debug.calibrationSeen.at(-1) !== c.gesture) debug.calibrationSeen.push(c.gesture);
  $("calib-step").textContent = `gesture ${c.step} of ${c.steps}`;
  $("calib-do").textContent = holding ? "hold it" : "get ready: show";
  $("calib-gesture").textContent = pretty(c.gesture);
  // a gesture shown in more than one way (three) is asked for once each way
  $("calib-desc").textContent = c.way ? `${GESTURE_LOOKS[c.gesture]}: ${c.way}` : GESTURE_LOOKS[c.gesture] || "";
  const uses = map.filter((r) => lower(r.gesture) === c.gesture).map((r) => `${pretty(r.command)} (${pretty(r.mode)})`);
  $("calib-map").textContent = uses.length ? `in the gesture map: ${uses.join(" · ")}` : "";
  $("calib-count").textContent = holding ? `recording: ${c.left_s.toFixed(1)} s left` : `recording starts in ${c.left_s.toFixed(1)} s`;
  $("calib-bar").style.width = `${(100 * (c.step_progress ?? 0)).toFixed(0)}%`;
  $("calib-total").style.width = `${(100 * (c.progress ?? 0)).toFixed(0)}%`;
  const hand = $("calib-hand");
  hand.textContent = c.hand_seen ? "hand seen" : "no hand: show it to the camera";
  hand.classList.toggle("seen", !!c.hand_seen);
  $("calib-next").textContent = c.next ? `next: ${pretty(c.next)}` : "last one";
  setHolding(holding);
}

function setHolding(holding) { $("calib").classList.toggle("holding", holding); }

function renderCalibrationAdapting(c) {
  $("calib-step").textContent = "all gestures recorded";
  $("calib-do").textContent = "adapting…";
  $("calib-gesture").textContent = "";
  $("calib-desc").textContent = "fitting the model to your hands; the swarm stays landed";
  $("calib-map").textContent = "";
  $("calib-count").textContent = "";
  $("calib-bar").style.width = "100%";
  $("calib-total").style.width = "100%";
  $("calib-hand").textContent = "";
  $("calib-next").textContent = "";
  setHolding(false);
}

function renderCalibrationResult(c) {
  $("calib-step").textContent = c.stage;
  const verdict = { accepted: "Calibration accepted", refused: "Calibration refused", failed: "Calibration not done" }[c.stage];
  $("calib-verdict").textContent = verdict;
  const rows = (c.table || []).map((r) => {
    const tr = document.createElement("tr");
    const better = r.after > r.before + 1e-9, worse = r.after < r.before - 1e-9;
    tr.className = worse ? "worse" : better ? "better" : "";
    tr.replaceChildren(...[pretty(r.gesture), String(r.hands), percent(r.before), percent(r.after)].map((t) => Object.assign(document.createElement("td"), { textContent: t })));
    return tr;
  });
  $("calib-table").hidden = !rows.length;
  $("calib-table").tBodies[0].replaceChildren(...rows);
  let msg = c.stage === "accepted" ? `${c.reason}. Flying with your model now; saved to ${c.saved_to}. Next time: swarmpaint run --model ${c.saved_to} (or gestures.model in the config).`
    : c.stage === "refused" ? `${c.reason}.`
    : c.message;
  if (c.stage === "failed" && (c.missing || []).length) msg += ` Too few hands of: ${c.missing.map(pretty).join(", ")}.`;
  $("calib-msg").textContent = msg;
}

// The shape suggested for the stroke just drawn: its name, and the answers with their keys and
// gestures (from the gesture map); the answer being held shows as pending.
function renderAssist(s) {
  const sug = s.path?.suggestion;
  $("assist").hidden = !sug;
  if (!sug) return;
  if (debug.suggestionsSeen.at(-1) !== sug) debug.suggestionsSeen = [...debug.suggestionsSeen.slice(-9), sug];
  const mouse = sug.source === "mouse"; // a mouse stroke is flown once answered
  const figure = sug.kind === "figure"; // formation mode: the drones take the drawn figure
  $("assist-kicker").textContent = figure ? "formation from your drawing" : "shape assist";
  $("assist-title").textContent = `${pretty(sug.label || sug.kind)}?`;
  $("btn-accept").firstChild.textContent = figure ? "Fly figure " : mouse ? "Fly shape " : "Take shape ";
  $("btn-keep").firstChild.textContent = figure ? "Discard " : mouse ? "Fly as drawn " : "Keep as drawn ";
  const mode = figure ? "formation" : "draw"; // a figure is answered with formation mode's gestures
  const gestureOf = (command) => (s.gesture_map || []).find((r) => lower(r.mode) === mode && r.command === command);
  const answers = figure ? ["fly_figure", "discard_figure"] : ["accept_shape", "keep_stroke"];
  for (const [command, id, btn] of [[answers[0], "accept-gesture", "btn-accept"], [answers[1], "keep-gesture", "btn-keep"]]) {
    const row = gestureOf(command);
    $(id).textContent = row ? `or ${pretty(row.gesture)}` : "";
    $(btn).classList.toggle("pending", lower(s.pending?.command) === command);
  }
}

let noticeKey = "";
function renderNotice(n) {
  const key = n ? `${n.t_s}|${n.text}` : "";
  if (key === noticeKey) return;
  noticeKey = key;
  if (n) toast(n.text, n.kind !== "info");
}

function act(type) {
  send({ type });
}

for (const [id, type] of [["btn-takeoff", "take_off"], ["btn-land", "land"], ["btn-clear", "clear_path"], ["btn-emergency", "emergency_land"], ["btn-accept", "accept_shape"], ["btn-keep", "keep_stroke"]]) {
  $(id).addEventListener("click", (ev) => { act(type); ev.currentTarget.blur(); });
}
$("btn-calibrate").addEventListener("click", () => act("calibrate"));
$("btn-calib-cancel").addEventListener("click", () => { act("cancel_calibration"); $("btn-calibrate").focus(); });

const KEYS = { t: "take_off", l: "land", e: "emergency_land", " ": "emergency_land", c: "clear_path", a: "accept_shape", k: "keep_stroke" };
window.addEventListener("keydown", (ev) => {
  if (ev.ctrlKey || ev.metaKey || ev.altKey || ev.repeat) return;
  if (study.onKey(ev)) return;
  if (ev.key === "Escape" && !$("calib").hidden) {
    ev.preventDefault();
    act("cancel_calibration");
    return;
  }
  const type = KEYS[ev.key.toLowerCase()];
  if (!type) return;
  ev.preventDefault();
  act(type);
});
window.addEventListener("keyup", (ev) => { if (ev.key === " " && !study.inForm(ev)) ev.preventDefault(); });

function frame(now) {
  camera.draw(now);
  if (scene) scene.render();
  debug.frames++;
  requestAnimationFrame(frame);
}

requestAnimationFrame(frame);
connect();
