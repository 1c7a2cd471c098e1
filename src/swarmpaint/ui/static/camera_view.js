// Camera view of the operator screen: the camera image (when sent), the hand skeleton
// (21 MediaPipe landmarks), the drawn strokes (raw, or fitted shapes put in by shape assist), a
// suggested shape over its stroke (dashed, with its corners, direction and name), the processed
// path mapped back to screen pixels through the inverse of Eq. 1 (up is up), a user study's
// ground-truth pattern through the same mapping (red, under the strokes), the shape assist's
// snapping grid while drawing, and mouse drawing, the paper's baseline input.

import { droneCss, EMERGENCY_COLOUR, LANDED_COLOUR, SUGGESTION_COLOUR } from "./palette.js";
import { PATTERN_COLOUR } from "./study.js";

const BONES = [
  [0, 1], [1, 2], [2, 3], [3, 4],
  [0, 5], [5, 6], [6, 7], [7, 8],
  [5, 9], [9, 10], [10, 11], [11, 12],
  [9, 13], [13, 14], [14, 15], [15, 16],
  [13, 17], [0, 17], [17, 18], [18, 19], [19, 20],
];
const FINGER_COLOURS = ["#fbbf24", "#38bdf8", "#a78bfa", "#f472b6", "#4ade80"];
const PEN_TIP = 8;
const FITTED_COLOUR = "#d9f99d"; // a fitted shape put in the drawn path
const GRID_COLOUR = "rgba(226, 232, 240, 0.55)"; // the shape assist's snapping grid
const MAX_PATH_POINTS = 5000; // the server refuses longer paths (swarmpaint.ui.protocol)

// At most `max` of the points, evenly spread, first and last kept.
export function thinned(points, max) {
  if (points.length <= max) return points;
  const step = (points.length - 1) / (max - 1);
  return Array.from({ length: max }, (_, k) => points[Math.round(k * step)]);
}

function boneColour(a, b) {
  if (a === 0 && (b === 5 || b === 17)) return "#cbd5e1";
  if (a === 5 && b === 9) return "#cbd5e1";
  if (a === 9 && b === 13) return "#cbd5e1";
  if (a === 13 && b === 17) return "#cbd5e1";
  const finger = Math.min(4, Math.floor((Math.max(a, b) - 1) / 4));
  return FINGER_COLOURS[finger];
}

export class CameraView {
  constructor(canvas, onMousePath) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.onMousePath = onMousePath;
    this.snapshot = null;
    this.image = new Image();
    this.imageReady = false;
    this.image.onload = () => { this.imageReady = true; this.dirty = true; };
    this.lastImage = null;
    this.mouse = null;
    this.sentStroke = null;
    this.sentAt = 0;
    this.dirty = true;
    this.bindPointer();
  }

  get widthPx() { return this.snapshot?.camera?.width_px || 640; }
  get heightPx() { return this.snapshot?.camera?.height_px || 480; }

  update(snapshot) {
    this.snapshot = snapshot;
    const cam = snapshot.camera || {};
    if (this.canvas.width !== this.widthPx || this.canvas.height !== this.heightPx) {
      this.canvas.width = this.widthPx;
      this.canvas.height = this.heightPx;
    }
    const jpeg = cam.image_jpeg_b64;
    if (jpeg && jpeg !== this.lastImage) {
      this.lastImage = jpeg;
      this.image.src = "data:image/jpeg;base64," + jpeg;
    } else if (!jpeg) {
      this.imageReady = false;
      this.lastImage = null;
    }
    this.dirty = true;
  }

  bindPointer() {
    const c = this.canvas;
    c.addEventListener("pointerdown", (ev) => {
      if (ev.button !== 0) return;
      c.setPointerCapture(ev.pointerId);
      this.mouse = { t0: performance.now(), points: [] };
      this.addPoint(ev);
      ev.preventDefault();
    });
    c.addEventListener("pointermove", (ev) => {
      if (!this.mouse) return;
      const events = ev.getCoalescedEvents ? ev.getCoalescedEvents() : [ev];
      for (const e of events.length ? events : [ev]) this.addPoint(e);
    });
    const finish = (ev) => {
      if (!this.mouse) return;
      this.addPoint(ev);
      const points = thinned(this.mouse.points, MAX_PATH_POINTS);
      this.mouse = null;
      this.dirty = true;
      if (points.length >= 2) {
        this.sentStroke = points;
        this.sentAt = performance.now();
        this.onMousePath(points);
      }
    };
    c.addEventListener("pointerup", finish);
    c.addEventListener("pointercancel", () => { this.mouse = null; this.dirty = true; });
  }

  addPoint(ev) {
    const rect = this.canvas.getBoundingClientRect();
    if (rect.width <= 0 || rect.height <= 0) return;
    const x = ((ev.clientX - rect.left) / rect.width) * this.widthPx;
    const y = ((ev.clientY - rect.top) / rect.height) * this.heightPx;
    const t = (performance.now() - this.mouse.t0) / 1000;
    const pts = this.mouse.points;
    const last = pts[pts.length - 1];
    if (last && last[0] === x && last[1] === y) return;
    const clamp = (v, hi) => Math.min(hi, Math.max(0, v));
    pts.push([clamp(x, this.widthPx), clamp(y, this.heightPx), Math.max(t, last ? last[2] : 0)]);
    this.dirty = true;
  }

  worldToScreen(p) {
    const size = this.snapshot?.zone?.size_m || [2, 2, 2];
    return [(p[0] / size[0] + 0.5) * this.widthPx, (1 - p[2] / size[2]) * this.heightPx];
  }

  draw(now) {
    if (!this.dirty && !(this.sentStroke && now - this.sentAt > 1500)) return;
    this.dirty = false;
    if (this.sentStroke && now - this.sentAt > 1500) this.sentStroke = null;
    const ctx = this.ctx;
    const w = this.widthPx, h = this.heightPx;
    ctx.clearRect(0, 0, w, h);
    this.drawBackground(ctx, w, h);
    const snap = this.snapshot;
    if (snap) {
      this.drawSnapGrid(ctx, snap.path?.snap_grid_m || 0, String(snap.mode || "").toLowerCase());
      this.drawPattern(ctx, snap.study?.pattern_m || []);
      const strokes = snap.path?.strokes_px || [];
      const shapes = snap.path?.shapes || [];
      this.drawStrokes(ctx, strokes.filter((_, i) => !shapes[i]), "#f8fafc", 3, [8, 6]);
      this.drawStrokes(ctx, strokes.filter((_, i) => shapes[i]), FITTED_COLOUR, 3, []);
      if (snap.path?.suggestion) this.drawSuggestion(ctx, snap.path.suggestion);
      // A figure the hand is drawing in formation mode, as it grows.
      this.drawStrokes(ctx, [snap.path?.figure_px || []], SUGGESTION_COLOUR, 3 * (this.widthPx / 640), [], 8);
      const processed = (snap.path?.processed_m || []).map((p) => this.worldToScreen(p));
      if (processed.length) this.drawStrokes(ctx, [processed], "#38bdf8", 4, [], 10);
      this.drawTargets(ctx, snap);
      this.drawDrones(ctx, snap);
      for (const hand of snap.camera?.hands || []) this.drawHand(ctx, hand, snap.mode);
    }
    if (this.sentStroke) this.drawStrokes(ctx, [this.sentStroke], "#fb923c88", 3, []);
    if (this.mouse) this.drawStrokes(ctx, [this.mouse.points], "#fb923c", 4, [], 8);
  }

  drawBackground(ctx, w, h) {
    if (this.imageReady) {
      ctx.drawImage(this.image, 0, 0, w, h);
      ctx.fillStyle = "rgba(5, 8, 13, 0.25)";
      ctx.fillRect(0, 0, w, h);
      return;
    }
    const g = ctx.createLinearGradient(0, 0, 0, h);
    g.addColorStop(0, "#0b1322");
    g.addColorStop(1, "#05080d");
    ctx.fillStyle = g;
    ctx.fillRect(0, 0, w, h);
    ctx.strokeStyle = "rgba(56, 189, 248, 0.07)";
    ctx.lineWidth = 1;
    const step = w / 16;
    ctx.beginPath();
    for (let x = step; x < w; x += step) { ctx.moveTo(x, 0); ctx.lineTo(x, h); }
    for (let y = step; y < h; y += step) { ctx.moveTo(0, y); ctx.lineTo(w, y); }
    ctx.stroke();
    ctx.fillStyle = "rgba(131, 145, 167, 0.6)";
    ctx.font = `${Math.round(h / 28)}px sans-serif`;
    ctx.textAlign = "center";
    const hasHands = (this.snapshot?.camera?.hands || []).length > 0;
    ctx.fillText(hasHands ? "landmarks only (no camera image)" : "no camera image", w / 2, h * 0.08);
  }

  // The shape assist's grid (trajectory.snap_grid_m) while drawing: the lines fitted shapes snap
  // to, at multiples of the step in x and height [world m]; the canvas's data-grid-lines says
  // how many were drawn (none when there is no grid, another mode, or lines under 4 px apart).
  drawSnapGrid(ctx, step_m, mode) {
    const size = this.snapshot?.zone?.size_m || [2, 2, 2];
    const stepPx = step_m * Math.min(this.widthPx / size[0], this.heightPx / size[2]);
    const lines = [];
    if (stepPx >= 4 && mode === "draw") {
      const eps = 1e-9;
      for (let k = Math.ceil((-size[0] / 2 + eps) / step_m); k * step_m < size[0] / 2 - eps; k++) {
        lines.push([[k * step_m, 0, 0], [k * step_m, 0, size[2]]]);
      }
      for (let k = Math.ceil(eps / step_m); k * step_m < size[2] - eps; k++) {
        lines.push([[-size[0] / 2, 0, k * step_m], [size[0] / 2, 0, k * step_m]]);
      }
    }
    this.canvas.dataset.gridLines = String(lines.length);
    if (!lines.length) return;
    ctx.save();
    ctx.strokeStyle = GRID_COLOUR;
    ctx.lineWidth = this.widthPx / 640;
    ctx.setLineDash([3, 5]);
    ctx.beginPath();
    const crisp = (v) => Math.round(v) + 0.5; // a 1 px line on one pixel column or row
    for (const [a, b] of lines) {
      const [ax, ay] = this.worldToScreen(a).map(crisp);
      const [bx, by] = this.worldToScreen(b).map(crisp);
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx, by);
    }
    ctx.stroke();
    ctx.restore();
  }

  // A user study's ground-truth pattern [world m], under the strokes so the trace shows on top;
  // the canvas's data-pattern-points says how many points were drawn.
  drawPattern(ctx, pattern_m) {
    this.canvas.dataset.patternPoints = String(pattern_m.length);
    if (pattern_m.length < 2) return;
    const points = pattern_m.map((p) => this.worldToScreen(p));
    this.drawStrokes(ctx, [points], PATTERN_COLOUR, 3 * (this.widthPx / 640), [], 6);
  }

  drawStrokes(ctx, strokes, colour, width, dash, glow = 0) {
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    ctx.setLineDash(dash);
    if (glow) { ctx.shadowColor = colour; ctx.shadowBlur = glow; }
    for (const stroke of strokes) {
      if (!stroke || stroke.length < 1) continue;
      ctx.beginPath();
      ctx.moveTo(stroke[0][0], stroke[0][1]);
      for (let i = 1; i < stroke.length; i++) ctx.lineTo(stroke[i][0], stroke[i][1]);
      if (stroke.length === 1) ctx.lineTo(stroke[0][0] + 0.1, stroke[0][1]);
      ctx.stroke();
    }
    ctx.restore();
  }

  // The suggested shape: dashed over the raw stroke, its corners, an arrow for the direction
  // of travel at its start, and its name above it.
  drawSuggestion(ctx, suggestion) {
    const pts = suggestion.points_px || [];
    if (pts.length < 2) return;
    const scale = this.widthPx / 640;
    this.drawStrokes(ctx, [pts], SUGGESTION_COLOUR, 4 * scale, [14 * scale, 8 * scale], 12);
    ctx.save();
    ctx.fillStyle = SUGGESTION_COLOUR;
    for (const [x, y] of suggestion.corners_px || []) {
      ctx.beginPath();
      ctx.arc(x, y, 5.5 * scale, 0, 2 * Math.PI);
      ctx.fill();
    }
    this.drawArrow(ctx, pts, 14 * scale);
    // A figure for the swarm: a ring where each drone will be.
    ctx.strokeStyle = SUGGESTION_COLOUR;
    ctx.lineWidth = 2 * scale;
    for (const slot of suggestion.slots_m || []) {
      const [x, y] = this.worldToScreen(slot);
      ctx.beginPath();
      ctx.arc(x, y, 7 * scale, 0, 2 * Math.PI);
      ctx.stroke();
    }
    this.drawShapeLabel(ctx, pts, String(suggestion.label || suggestion.kind || "shape"), scale);
    ctx.restore();
  }

  drawArrow(ctx, pts, size) {
    const [x0, y0] = pts[0];
    let k = 1;
    while (k < pts.length - 1 && Math.hypot(pts[k][0] - x0, pts[k][1] - y0) < size * 2) k++;
    const a = Math.atan2(pts[k][1] - y0, pts[k][0] - x0);
    const tipX = x0 + Math.cos(a) * size * 2, tipY = y0 + Math.sin(a) * size * 2;
    ctx.beginPath();
    ctx.moveTo(tipX, tipY);
    ctx.lineTo(tipX - size * Math.cos(a - 0.45), tipY - size * Math.sin(a - 0.45));
    ctx.lineTo(tipX - size * Math.cos(a + 0.45), tipY - size * Math.sin(a + 0.45));
    ctx.closePath();
    ctx.fill();
  }

  drawShapeLabel(ctx, pts, text, scale) {
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
    const top = Math.min(...ys), bottom = Math.max(...ys);
    const cx = (Math.min(...xs) + Math.max(...xs)) / 2;
    ctx.font = `600 ${Math.round(17 * scale)}px sans-serif`;
    const label = text.toUpperCase() + "?";
    const w = ctx.measureText(label).width + 20 * scale, h = 28 * scale;
    const above = top - h - 12 * scale >= 0;
    const y = above ? top - h - 12 * scale : Math.min(bottom + 12 * scale, this.heightPx - h);
    const x = Math.max(0, Math.min(this.widthPx - w, cx - w / 2));
    ctx.shadowBlur = 0;
    ctx.fillStyle = "rgba(5, 8, 13, 0.85)";
    ctx.strokeStyle = SUGGESTION_COLOUR;
    ctx.lineWidth = 1.5 * scale;
    ctx.beginPath();
    ctx.roundRect(x, y, w, h, 8 * scale);
    ctx.fill();
    ctx.stroke();
    ctx.fillStyle = SUGGESTION_COLOUR;
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText(label, x + w / 2, y + h / 2 + 1);
  }

  drawDrones(ctx, snap) {
    const pos = snap.drones?.positions_m || [];
    const air = snap.drones?.airborne || [];
    const emergency = String(snap.phase || "").toLowerCase() === "emergency";
    const r = 6 * (this.widthPx / 640);
    ctx.save();
    ctx.globalAlpha = 0.8;
    for (let i = 0; i < pos.length; i++) {
      const [x, y] = this.worldToScreen(pos[i]);
      ctx.beginPath();
      ctx.arc(x, y, r, 0, 2 * Math.PI);
      ctx.fillStyle = emergency ? EMERGENCY_COLOUR : air[i] ? droneCss(i) : LANDED_COLOUR;
      ctx.shadowColor = ctx.fillStyle;
      ctx.shadowBlur = air[i] ? 10 : 0;
      ctx.fill();
    }
    ctx.restore();
  }

  drawTargets(ctx, snap) {
    if (String(snap.mode || "").toLowerCase() !== "formation") return;
    const targets = snap.targets_m || [];
    const r = 9 * (this.widthPx / 640);
    ctx.save();
    ctx.lineWidth = 2;
    ctx.setLineDash([4, 3]);
    for (let i = 0; i < targets.length; i++) {
      const [x, y] = this.worldToScreen(targets[i]);
      ctx.strokeStyle = droneCss(i);
      ctx.beginPath();
      ctx.arc(x, y, r, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.restore();
  }

  drawHand(ctx, hand, mode) {
    const lm = hand.landmarks_px || [];
    if (lm.length < 21) return;
    const scale = this.widthPx / 640;
    ctx.save();
    ctx.lineCap = "round";
    ctx.lineWidth = 4 * scale;
    ctx.shadowColor = "rgba(0, 0, 0, 0.6)";
    ctx.shadowBlur = 4;
    for (const [a, b] of BONES) {
      ctx.strokeStyle = boneColour(a, b);
      ctx.beginPath();
      ctx.moveTo(lm[a][0], lm[a][1]);
      ctx.lineTo(lm[b][0], lm[b][1]);
      ctx.stroke();
    }
    for (let i = 0; i < 21; i++) {
      ctx.beginPath();
      ctx.arc(lm[i][0], lm[i][1], (i % 4 === 0 ? 5 : 3.5) * scale, 0, 2 * Math.PI);
      ctx.fillStyle = "#f8fafc";
      ctx.fill();
    }
    if (mode === "draw") {
      ctx.beginPath();
      ctx.arc(lm[PEN_TIP][0], lm[PEN_TIP][1], 11 * scale, 0, 2 * Math.PI);
      ctx.strokeStyle = "#38bdf8";
      ctx.lineWidth = 2.5 * scale;
      ctx.shadowColor = "#38bdf8";
      ctx.shadowBlur = 12;
      ctx.stroke();
    }
    ctx.shadowBlur = 0;
    ctx.fillStyle = "#e6edf7";
    ctx.font = `${Math.round(14 * scale)}px sans-serif`;
    ctx.textAlign = "center";
    ctx.fillText(hand.handedness || "", lm[0][0], lm[0][1] + 24 * scale);
    ctx.restore();
  }
}
