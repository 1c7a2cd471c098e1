// 3D view of the flight zone (three.js, vendored): floor grid, zone box, drones as glowing
// spheres coloured by state, their trails, height markers, the commanded path and formation
// targets, the path a suggested shape would become (dashed, with its name), a user study's
// ground-truth pattern (a red tube) and targets on the floor (red stars), with an orbit camera.
// World frame of SwarmPaint: x right, y away from the operator, z up; three.js is y-up, so world
// (x, y, z) is drawn at (x, z, -y).

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { droneCss, EMERGENCY_COLOUR, LANDED_COLOUR, SUGGESTION_COLOUR } from "./palette.js";
import { thinned } from "./camera_view.js";
import { PATTERN_COLOUR } from "./study.js";

const TRAIL_LEN = 160;
const MAX_PATTERN_POINTS = 400;
const STAR_RADIUS_M = 0.09;
const MAX_TRAILS = 64;
// The view looks at the zone from the front right, above; the box fills 92 % of it across.
const VIEW_DIRECTION = new THREE.Vector3(0.45, 0.45, 0.85).normalize();
const VIEW_MARGIN = 0.92;
const LANDED = new THREE.Color(LANDED_COLOUR);
const EMERGENCY = new THREE.Color(EMERGENCY_COLOUR);
const colourCache = [];

function droneColour(i) {
  if (!colourCache[i]) colourCache[i] = new THREE.Color(droneCss(i));
  return colourCache[i];
}

function toThree(p, out) {
  return out.set(p[0], p[2], -p[1]);
}

function glowTexture() {
  const c = document.createElement("canvas");
  c.width = c.height = 64;
  const g = c.getContext("2d");
  const grad = g.createRadialGradient(32, 32, 0, 32, 32, 32);
  grad.addColorStop(0, "rgba(255,255,255,1)");
  grad.addColorStop(0.25, "rgba(255,255,255,0.55)");
  grad.addColorStop(1, "rgba(255,255,255,0)");
  g.fillStyle = grad;
  g.fillRect(0, 0, 64, 64);
  return new THREE.CanvasTexture(c);
}

// A polyline as a curve through its points at even steps of the curve parameter (not of arc
// length), so a tube with one segment per edge keeps the pattern's corners sharp.
class PolylineCurve extends THREE.Curve {
  constructor(points) {
    super();
    this.points = points;
  }

  getPoint(t, out = new THREE.Vector3()) {
    const n = this.points.length - 1;
    const x = Math.min(n, Math.max(0, t * n));
    const i = Math.min(n - 1, Math.floor(x));
    return out.copy(this.points[i]).lerp(this.points[i + 1], x - i);
  }

  getPointAt(u, out) { return this.getPoint(u, out); }
  getTangentAt(u, out) { return this.getTangent(u, out); }
}

// A five-pointed star lying flat (three.js x-z plane), for a target on the floor.
function floorStar(radius) {
  const shape = new THREE.Shape();
  for (let k = 0; k < 10; k++) {
    const r = k % 2 ? radius * 0.45 : radius;
    const a = (Math.PI / 5) * k - Math.PI / 2;
    if (k === 0) shape.moveTo(r * Math.cos(a), r * Math.sin(a));
    else shape.lineTo(r * Math.cos(a), r * Math.sin(a));
  }
  return new THREE.ShapeGeometry(shape).rotateX(-Math.PI / 2);
}

// A label in the 3D view, as wide as its text (at least 256 px of canvas: 0.8 m in the scene).
function textSprite(text, colour) {
  const c = document.createElement("canvas");
  const font = "28px sans-serif";
  const g0 = c.getContext("2d");
  g0.font = font;
  c.width = Math.max(256, Math.ceil(g0.measureText(text).width) + 24);
  c.height = 64;
  const g = c.getContext("2d");
  g.font = font;
  g.fillStyle = colour;
  g.textAlign = "center";
  g.textBaseline = "middle";
  g.fillText(text, c.width / 2, 32);
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthWrite: false }));
  sprite.scale.set(0.8 * c.width / 256, 0.2, 1);
  return sprite;
}

export class SceneView {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor("#05080d");
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.fog = new THREE.Fog("#05080d", 6, 16);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.05, 100);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.enableDamping = true;
    // Once the operator turns or zooms the view, a resize keeps it; a new zone fits it again.
    this.controls.addEventListener("start", () => { this.userView = true; });
    this.scene.add(new THREE.HemisphereLight("#9fb7ff", "#0b0f17", 1.4));
    const sun = new THREE.DirectionalLight("#ffffff", 1.2);
    sun.position.set(2, 5, 3);
    this.scene.add(sun);
    this.glow = glowTexture();
    this.zoneKey = "";
    this.zoneGroup = new THREE.Group();
    this.scene.add(this.zoneGroup);
    this.n = -1;
    this.current = new Float32Array(0);
    this.goal = new Float32Array(0);
    this.airborne = [];
    this.pathKey = "";
    this.pathLine = null;
    this.previewKey = "";
    this.preview = null;
    this.studyKey = "";
    this.study = new THREE.Group();
    this.scene.add(this.study);
    this.frames = 0;
    this.tmp = new THREE.Vector3();
    this.matrix = new THREE.Matrix4();
    this.setZone([2, 2, 2]);
    this.ensureDrones(0);
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    if (!this.userView) this.fitView();
  }

  // Puts the camera on its viewing direction at the least distance from which all eight corners
  // of the zone box lie inside the view with a margin, whatever the panel's aspect ratio.
  fitView() {
    const target = new THREE.Vector3(0, this.size[2] / 2, 0);
    const inView = (dist) => {
      this.camera.position.copy(target).addScaledVector(VIEW_DIRECTION, dist);
      this.camera.lookAt(target);
      this.camera.updateMatrixWorld();
      return this.zoneExtent() <= VIEW_MARGIN;
    };
    this.camera.far = 1e6;
    this.camera.updateProjectionMatrix();
    let near = 0;
    let far = Math.hypot(...this.size) * 50;
    for (let i = 0; i < 40; i += 1) {
      const mid = (near + far) / 2;
      if (inView(mid)) far = mid; else near = mid;
    }
    inView(far);
    // A show-sized zone lies beyond the default fog and far plane: scale both with the view.
    this.camera.far = Math.max(100, far * 4);
    this.camera.updateProjectionMatrix();
    this.scene.fog.near = Math.max(6, far * 1.4);
    this.scene.fog.far = Math.max(16, far * 3.7);
    this.controls.target.copy(target);
    this.controls.update();
  }

  setZone(size) {
    const key = size.join(",");
    if (key === this.zoneKey) return;
    this.zoneKey = key;
    this.size = size;
    this.zoneGroup.clear();
    const [lx, ly, lz] = size;
    const grid = new THREE.GridHelper(Math.max(lx, ly), Math.round(Math.max(lx, ly) / 0.25), "#2b4a6f", "#16233a");
    grid.scale.set(lx / Math.max(lx, ly), 1, ly / Math.max(lx, ly));
    this.zoneGroup.add(grid);
    const floor = new THREE.Mesh(
      new THREE.PlaneGeometry(lx, ly),
      new THREE.MeshBasicMaterial({ color: "#0a1526", transparent: true, opacity: 0.6, depthWrite: false }),
    );
    floor.rotation.x = -Math.PI / 2;
    floor.position.y = -0.002;
    this.zoneGroup.add(floor);
    const box = new THREE.LineSegments(
      new THREE.EdgesGeometry(new THREE.BoxGeometry(lx, lz, ly)),
      new THREE.LineBasicMaterial({ color: "#38bdf8", transparent: true, opacity: 0.35 }),
    );
    box.position.set(0, lz / 2, 0);
    this.zoneGroup.add(box);
    const label = textSprite("operator", "#8391a7");
    label.position.set(0, 0.05, ly / 2 + 0.25);
    this.zoneGroup.add(label);
    this.userView = false;
    this.fitView();
  }

  ensureDrones(n) {
    if (n === this.n) return;
    for (const obj of [this.spheres, this.halos, this.shadows, this.drops, this.trails, this.targets, this.links]) {
      if (obj) { this.scene.remove(obj); obj.geometry.dispose(); }
    }
    this.n = n;
    this.current = new Float32Array(n * 3);
    this.goal = new Float32Array(n * 3);
    this.hasPosition = false;
    this.spheres = new THREE.InstancedMesh(
      new THREE.SphereGeometry(0.055, 24, 16),
      new THREE.MeshBasicMaterial({ color: "#ffffff" }),
      Math.max(1, n),
    );
    this.spheres.count = n;
    this.scene.add(this.spheres);
    this.halos = this.makePoints(n, 0.5, THREE.AdditiveBlending);
    this.shadows = new THREE.InstancedMesh(
      new THREE.CircleGeometry(0.06, 24).rotateX(-Math.PI / 2),
      new THREE.MeshBasicMaterial({ color: "#000000", transparent: true, opacity: 0.45, depthWrite: false }),
      Math.max(1, n),
    );
    this.shadows.count = n;
    this.scene.add(this.shadows);
    this.drops = this.makeSegments(n, "#3b4e6b", 0.5);
    this.links = this.makeSegments(n, "#ffffff", 0.18);
    this.targets = new THREE.InstancedMesh(
      new THREE.TorusGeometry(0.07, 0.008, 8, 32),
      new THREE.MeshBasicMaterial({ color: "#ffffff", transparent: true, opacity: 0.85 }),
      Math.max(1, n),
    );
    this.targets.count = 0;
    this.scene.add(this.targets);
    this.makeTrails(Math.min(n, MAX_TRAILS));
  }

  makePoints(n, size, blending) {
    const geom = new THREE.BufferGeometry();
    geom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(n * 3), 3));
    geom.setAttribute("color", new THREE.BufferAttribute(new Float32Array(n * 3), 3));
    const mat = new THREE.PointsMaterial({
      size, map: this.glow, vertexColors: true, transparent: true, blending, depthWrite: false, sizeAttenuation: true,
    });
    const points = new THREE.Points(geom, mat);
    points.frustumCulled = false;
    this.scene.add(points);
    return points;
  }

  makeSegments(n, colour, opacity) {
    const geom = new THREE.BufferGeometry();
    geom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(n * 6), 3));
    const lines = new THREE.LineSegments(geom, new THREE.LineBasicMaterial({ color: colour, transparent: true, opacity }));
    lines.frustumCulled = false;
    this.scene.add(lines);
    return lines;
  }

  makeTrails(m) {
    const geom = new THREE.BufferGeometry();
    const segs = m * (TRAIL_LEN - 1);
    geom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(segs * 6), 3));
    geom.setAttribute("color", new THREE.BufferAttribute(new Float32Array(segs * 6), 3));
    this.trails = new THREE.LineSegments(geom, new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, opacity: 0.9, blending: THREE.AdditiveBlending, depthWrite: false }));
    this.trails.frustumCulled = false;
    this.scene.add(this.trails);
    this.trailData = new Float32Array(m * TRAIL_LEN * 3);
    this.trailCount = 0;
    this.trailHead = 0;
    this.trailM = m;
  }

  update(snapshot) {
    if (snapshot.zone?.size_m) this.setZone(snapshot.zone.size_m);
    const pos = snapshot.drones?.positions_m || [];
    this.ensureDrones(pos.length);
    for (let i = 0; i < pos.length; i++) {
      toThree(pos[i], this.tmp);
      this.goal[3 * i] = this.tmp.x; this.goal[3 * i + 1] = this.tmp.y; this.goal[3 * i + 2] = this.tmp.z;
    }
    if (!this.hasPosition) { this.current.set(this.goal); this.hasPosition = pos.length > 0; }
    this.airborne = snapshot.drones?.airborne || [];
    this.emergency = String(snapshot.phase || "").toLowerCase() === "emergency";
    this.updatePath(snapshot.path?.processed_m || []);
    this.updatePreview(snapshot.path?.suggestion);
    this.updateTargets(snapshot.targets_m || []);
    this.updateStudy(snapshot.study);
    this.pushTrail();
  }

  updatePath(points) {
    const key = points.length + ":" + (points[0] || []).join(",") + ":" + (points[points.length - 1] || []).join(",");
    if (key === this.pathKey) return;
    this.pathKey = key;
    if (this.pathLine) { this.scene.remove(this.pathLine); this.pathLine.geometry.dispose(); this.pathLine = null; }
    if (points.length < 2) return;
    const curve = new THREE.CatmullRomCurve3(points.map((p) => toThree(p, new THREE.Vector3())), false, "centripetal");
    const tube = new THREE.TubeGeometry(curve, Math.min(600, points.length * 3), 0.012, 6, false);
    this.pathLine = new THREE.Mesh(tube, new THREE.MeshBasicMaterial({ color: "#38bdf8", transparent: true, opacity: 0.75 }));
    this.scene.add(this.pathLine);
  }

  // The processed path the drawing would become with the suggested shape taken: a dashed line
  // with the shape's name above its highest point.
  updatePreview(suggestion) {
    const points = suggestion?.preview_m || [];
    const key = points.length ? `${suggestion.label}:${points.length}:${points[0].join(",")}:${points[points.length - 1].join(",")}` : "";
    if (key === this.previewKey) return;
    this.previewKey = key;
    if (this.preview) {
      this.scene.remove(this.preview);
      this.preview.traverse((o) => { o.geometry?.dispose(); o.material?.map?.dispose(); o.material?.dispose(); });
      this.preview = null;
    }
    if (points.length < 2) return;
    const group = new THREE.Group();
    const geom = new THREE.BufferGeometry().setFromPoints(points.map((p) => toThree(p, new THREE.Vector3())));
    const line = new THREE.Line(geom, new THREE.LineDashedMaterial({ color: SUGGESTION_COLOUR, dashSize: 0.06, gapSize: 0.035, transparent: true, opacity: 0.95 }));
    line.computeLineDistances();
    group.add(line);
    const top = points.reduce((a, b) => (b[2] > a[2] ? b : a));
    const label = textSprite(`${suggestion.label}?`, SUGGESTION_COLOUR);
    label.position.copy(toThree(top, new THREE.Vector3())).add(new THREE.Vector3(0, 0.16, 0));
    group.add(label);
    this.preview = group;
    this.scene.add(group);
  }

  // A user study's ground truth: the pattern to trace as a red tube, the targets as red stars
  // with a ring on the floor (rebuilt only when they change).
  updateStudy(study) {
    const pattern = study?.pattern_m || [];
    const targets = study?.targets_m || [];
    const key = JSON.stringify([pattern.length, pattern[0], pattern.at(-1), targets]);
    if (key === this.studyKey) return;
    this.studyKey = key;
    this.study.traverse((o) => { o.geometry?.dispose(); o.material?.dispose(); });
    this.study.clear();
    const red = new THREE.MeshBasicMaterial({ color: PATTERN_COLOUR, transparent: true, opacity: 0.9 });
    if (pattern.length >= 2) {
      const points = thinned(pattern, MAX_PATTERN_POINTS).map((p) => toThree(p, new THREE.Vector3()));
      const tube = new THREE.TubeGeometry(new PolylineCurve(points), points.length - 1, 0.01, 6, false);
      this.study.add(new THREE.Mesh(tube, red));
    }
    const star = floorStar(STAR_RADIUS_M);
    const ring = new THREE.RingGeometry(STAR_RADIUS_M * 1.25, STAR_RADIUS_M * 1.45, 32).rotateX(-Math.PI / 2);
    for (const t of targets) {
      const at = toThree([t[0], t[1], 0], new THREE.Vector3()).setY(0.004);
      for (const geom of [star, ring]) {
        const mesh = new THREE.Mesh(geom, red);
        mesh.position.copy(at);
        this.study.add(mesh);
      }
    }
  }

  studyInfo() {
    const tube = this.study.children.find((o) => o.geometry?.type === "TubeGeometry");
    const stars = this.study.children.filter((o) => o.geometry?.type === "ShapeGeometry");
    return { patternSegments: tube ? tube.geometry.parameters.tubularSegments : 0, targets: stars.map((o) => [o.position.x, -o.position.z]) };
  }

  // How far the zone box reaches across the view: the largest |x| or |y| of its eight corners in
  // normalized device coordinates (1 is the view's edge; a corner outside the near and far planes counts as 2).
  zoneExtent() {
    const [lx, ly, lz] = this.size;
    let extent = 0;
    for (const x of [-lx / 2, lx / 2]) for (const y of [0, lz]) for (const z of [-ly / 2, ly / 2]) {
      const p = this.tmp.set(x, y, z).project(this.camera);
      extent = Math.max(extent, Math.abs(p.z) < 1 ? Math.max(Math.abs(p.x), Math.abs(p.y)) : 2);
    }
    return extent;
  }

  previewPoints() {
    const line = this.preview?.children.find((o) => o.isLine);
    return line ? line.geometry.attributes.position.count : 0;
  }

  updateTargets(targets) {
    const m = Math.min(targets.length, this.n);
    this.targets.count = m;
    for (let i = 0; i < m; i++) {
      toThree(targets[i], this.tmp);
      this.matrix.makeRotationX(Math.PI / 2).setPosition(this.tmp);
      this.targets.setMatrixAt(i, this.matrix);
      this.targets.setColorAt(i, droneColour(i));
    }
    this.targets.instanceMatrix.needsUpdate = true;
    if (this.targets.instanceColor) this.targets.instanceColor.needsUpdate = true;
    const link = this.links.geometry.attributes.position;
    for (let i = 0; i < this.n; i++) {
      const has = i < m;
      const src = has ? toThree(targets[i], this.tmp) : null;
      link.setXYZ(2 * i, this.goal[3 * i], this.goal[3 * i + 1], this.goal[3 * i + 2]);
      link.setXYZ(2 * i + 1, has ? src.x : this.goal[3 * i], has ? src.y : this.goal[3 * i + 1], has ? src.z : this.goal[3 * i + 2]);
    }
    link.needsUpdate = true;
  }

  pushTrail() {
    if (!this.trailM) return;
    const base = this.trailHead * this.trailM * 3;
    this.trailData.set(this.goal.subarray(0, this.trailM * 3), base);
    this.trailHead = (this.trailHead + 1) % TRAIL_LEN;
    this.trailCount = Math.min(TRAIL_LEN, this.trailCount + 1);
  }

  colourOf(i, out) {
    if (this.emergency) return out.copy(EMERGENCY);
    if (!this.airborne[i]) return out.copy(LANDED);
    return out.copy(droneColour(i));
  }

  writeTrails() {
    const m = this.trailM;
    if (!m) return;
    const posAttr = this.trails.geometry.attributes.position;
    const colAttr = this.trails.geometry.attributes.color;
    const c = new THREE.Color();
    let s = 0;
    for (let d = 0; d < m; d++) {
      this.colourOf(d, c);
      for (let k = 0; k + 1 < this.trailCount; k++) {
        const a = (this.trailHead - this.trailCount + k + TRAIL_LEN) % TRAIL_LEN;
        const b = (a + 1) % TRAIL_LEN;
        const fade = (k + 1) / this.trailCount;
        for (const [slot, idx] of [[0, a], [1, b]]) {
          const o = (idx * m + d) * 3;
          posAttr.setXYZ(2 * s + slot, this.trailData[o], this.trailData[o + 1], this.trailData[o + 2]);
          colAttr.setXYZ(2 * s + slot, c.r * fade, c.g * fade, c.b * fade);
        }
        s++;
      }
    }
    this.trails.geometry.setDrawRange(0, 2 * s);
    posAttr.needsUpdate = true;
    colAttr.needsUpdate = true;
  }

  render() {
    const alpha = 0.35;
    for (let k = 0; k < this.current.length; k++) this.current[k] += (this.goal[k] - this.current[k]) * alpha;
    const c = new THREE.Color();
    const halo = this.halos?.geometry.attributes;
    const drop = this.drops?.geometry.attributes.position;
    for (let i = 0; i < this.n; i++) {
      const x = this.current[3 * i], y = this.current[3 * i + 1], z = this.current[3 * i + 2];
      this.matrix.makeTranslation(x, y, z);
      this.spheres.setMatrixAt(i, this.matrix);
      this.colourOf(i, c);
      this.spheres.setColorAt(i, c);
      halo.position.setXYZ(i, x, y, z);
      const k = this.airborne[i] ? 1.6 : 0.3;
      halo.color.setXYZ(i, c.r * k, c.g * k, c.b * k);
      this.matrix.makeTranslation(x, 0.003, z);
      this.shadows.setMatrixAt(i, this.matrix);
      drop.setXYZ(2 * i, x, y, z);
      drop.setXYZ(2 * i + 1, x, 0, z);
    }
    if (this.n) {
      this.spheres.instanceMatrix.needsUpdate = true;
      if (this.spheres.instanceColor) this.spheres.instanceColor.needsUpdate = true;
      this.shadows.instanceMatrix.needsUpdate = true;
      halo.position.needsUpdate = true;
      halo.color.needsUpdate = true;
      drop.needsUpdate = true;
    }
    this.writeTrails();
    this.controls.update();
    this.renderer.render(this.scene, this.camera);
    this.frames++;
  }

  dronePositions() {
    const out = [];
    const m = new THREE.Matrix4();
    const p = new THREE.Vector3();
    for (let i = 0; i < this.n; i++) {
      this.spheres.getMatrixAt(i, m);
      p.setFromMatrixPosition(m);
      out.push([p.x, -p.z, p.y]);
    }
    return out;
  }
}
