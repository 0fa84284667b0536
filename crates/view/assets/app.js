// vsim view: the page side of the viewer. Speaks the binary protocol of
// crates/view/src/protocol.rs (version 3, little-endian) over a WebSocket at /ws,
// draws with three.js, plots against time the quantities that mean something for the scene.
// window.vsimStatus (mirrored into <pre id="status">) is the hook the browser test reads.
import * as THREE from 'three';
import { OrbitControls } from '/OrbitControls.js';

const VERSION = 4;
const KIND = { SCENE: 1, FRAME: 2, NOTICE: 3, CATALOG: 4 };
const CMD = { PLAY: 1, PAUSE: 2, STEP: 3, RESET: 4, SPEED: 5, SET_PARAM: 6, DRAG: 7, RELEASE: 8, LOAD: 9, ACK: 10 };
const QUANTITY = { PENETRATION: 1, ROPE: 2 };

const status = {
  connected: false, webgl: false, scenes: 0, frames: 0, step: 0, time: 0, running: false,
  speed: 1, params: {}, bodies: 0, notices: [], renders: 0, scene: '', catalog: [], plots: [],
  shortcuts: [], plotted: {},
};
window.vsimStatus = status;
const statusEl = document.getElementById('status');
function publish() { statusEl.textContent = JSON.stringify(status); }

// ---------------------------------------------------------------- decoding
class Reader {
  constructor(buf) { this.v = new DataView(buf); this.at = 0; }
  u8() { const x = this.v.getUint8(this.at); this.at += 1; return x; }
  u16() { const x = this.v.getUint16(this.at, true); this.at += 2; return x; }
  u32() { const x = this.v.getUint32(this.at, true); this.at += 4; return x; }
  u64() { const x = this.v.getBigUint64(this.at, true); this.at += 8; return Number(x); }
  f32() { const x = this.v.getFloat32(this.at, true); this.at += 4; return x; }
  f64() { const x = this.v.getFloat64(this.at, true); this.at += 8; return x; }
  v3() { return [this.f32(), this.f32(), this.f32()]; }
  str(n) { const x = new TextDecoder().decode(new Uint8Array(this.v.buffer, this.at, n)); this.at += n; return x; }
  str8() { return this.str(this.u8()); }
  str16() { return this.str(this.u16()); }
  f32s(n) { // n vec3s as a fresh Float32Array
    const out = new Float32Array(3 * n);
    for (let i = 0; i < 3 * n; i++) out[i] = this.f32();
    return out;
  }
}

function decodeCatalog(r) {
  const current = r.u16(); const names = [];
  for (let n = r.u16(); n > 0; n--) names.push(r.str16());
  return { current, names };
}

function decodeScene(r) {
  const s = { name: r.str16(), quantities: r.u8(), planes: [], boxes: [], spheres: [], radii: [], meshes: [], polylines: [], params: [] };
  for (let n = r.u32(); n > 0; n--) s.planes.push({ normal: r.v3(), offset: r.f32() });
  for (let n = r.u32(); n > 0; n--) s.boxes.push({ min: r.v3(), max: r.v3(), solid: r.u8() !== 0 });
  for (let n = r.u32(); n > 0; n--) s.spheres.push({ centre: r.v3(), radius: r.f32() });
  for (let n = r.u32(); n > 0; n--) s.radii.push(r.f32());
  for (let n = r.u32(); n > 0; n--) {
    const first = r.u32(); const vertices = r.u32(); const t = r.u32(); const index = new Uint32Array(3 * t);
    for (let i = 0; i < 3 * t; i++) index[i] = r.u32();
    s.meshes.push({ first, vertices, index });
  }
  for (let n = r.u32(); n > 0; n--) {
    const first = r.u32(); const points = r.u32(); const masses = new Float32Array(points);
    for (let i = 0; i < points; i++) masses[i] = r.f32();
    s.polylines.push({ first, points, masses });
  }
  s.pinned = []; for (let n = r.u32(); n > 0; n--) s.pinned.push(r.u32());
  for (let n = r.u16(); n > 0; n--) {
    const name = r.str8(); const value = r.f64(), min = r.f64(), max = r.f64(); const flags = r.u8();
    const choices = []; for (let c = r.u8(); c > 0; c--) choices.push(r.str8());
    s.params.push({ name, value, min, max, log: (flags & 1) !== 0, integer: (flags & 2) !== 0, choices });
  }
  s.plan = r.str16(); // the accuracy planner's choice and why; empty without an accuracy
  return s;
}

function decodeFrame(r) {
  const f = {
    step: r.u64(), time: r.f64(), kinetic: r.f64(), potential: r.f64(), contacts: r.u32(),
    maxPen: r.f64(), maxPenRatio: r.f64(), maxRelViolation: r.f64(), stepSeconds: r.f64(), running: r.u8() !== 0, speed: r.f64(), params: [],
  };
  f.phases = [];
  for (let n = r.u8(); n > 0; n--) f.phases.push({ system: r.str8(), broad: r.f64(), narrow: r.f64(), solve: r.f64(), integrate: r.f64() });
  for (let n = r.u16(); n > 0; n--) f.params.push(r.f64());
  f.bodies = r.f32s(r.u32());
  f.meshes = []; for (let n = r.u32(); n > 0; n--) f.meshes.push(r.f32s(r.u32()));
  f.polylines = []; for (let n = r.u32(); n > 0; n--) f.polylines.push(r.f32s(r.u32()));
  return f;
}

// ---------------------------------------------------------------- commands
let ws = null;
function send(kind, fill, bytes = 2) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return;
  const buf = new ArrayBuffer(bytes); const v = new DataView(buf);
  v.setUint8(0, VERSION); v.setUint8(1, kind);
  if (fill) fill(v);
  ws.send(buf);
}
const commands = {
  play: () => send(CMD.PLAY),
  pause: () => send(CMD.PAUSE),
  step: () => send(CMD.STEP),
  reset: () => send(CMD.RESET),
  speed: (s) => send(CMD.SPEED, (v) => v.setFloat64(2, s, true), 10),
  setParam: (i, x) => send(CMD.SET_PARAM, (v) => { v.setUint16(2, i, true); v.setFloat64(4, x, true); }, 12),
  drag: (id, p) => send(CMD.DRAG, (v) => {
    v.setUint32(2, id, true); v.setFloat64(6, p.x, true); v.setFloat64(14, p.y, true); v.setFloat64(22, p.z, true);
  }, 30),
  release: () => send(CMD.RELEASE),
  load: (i) => send(CMD.LOAD, (v) => v.setUint16(2, i, true), 4),
  ack: () => send(CMD.ACK),
  raw: (bytes) => ws && ws.readyState === WebSocket.OPEN && ws.send(bytes),
};
window.vsimCommands = commands;

// ---------------------------------------------------------------- three.js scene
const container = document.getElementById('view');
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  container.appendChild(renderer.domElement);
  status.webgl = true;
} catch (e) {
  document.getElementById('nowebgl').style.display = 'block';
  status.webglError = String(e);
}
const scene3 = new THREE.Scene();
scene3.background = new THREE.Color(0xdde5ee);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
camera.position.set(3, 3, 5);
scene3.add(new THREE.HemisphereLight(0xffffff, 0x8a8f96, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 2.0);
sun.position.set(-0.35, 1.0, 0.55);
scene3.add(sun);
const controls = renderer ? new OrbitControls(camera, renderer.domElement) : null;
let world = new THREE.Group();
scene3.add(world);
let bodies = null;          // InstancedMesh
let meshes = [];            // [{ geometry }]
let lines = [];             // [{ line, points }]
let pins = null;            // InstancedMesh of the pinned bodies
let markerSize = 0.05;      // m, for pins and heavy particles
let sceneMsg = null;
let lastFrame = null;
let fitted = false;

// The renderer's palette (crates/render/src/draw.rs), sRGB; the browser test checks
// that the page's materials carry these colours.
const PALETTE = {
  ground: [0.78, 0.79, 0.76], grid: [0.45, 0.47, 0.45], edge: [0.22, 0.24, 0.28], stone: [0.62, 0.62, 0.64],
  clothFront: [0.90, 0.52, 0.20], clothBack: [0.55, 0.62, 0.85], rope: [0.25, 0.18, 0.12],
};
const srgb = (c) => new THREE.Color().setRGB(c[0], c[1], c[2], THREE.SRGBColorSpace);
function bodyColor(id) {
  // render::draw::body_color: hues spaced by the golden angle, HSV with s = 0.55, v = 0.92.
  const h = ((id * 0.618033988749895) % 1) * 6, s = 0.55, v = 0.92;
  const i = Math.floor(h), f = h - i;
  const p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  const rgb = [[v, t, p], [q, v, p], [p, v, t], [p, q, v], [t, p, v], [v, p, q]][Math.min(i, 5)];
  return srgb(rgb);
}

function resize() {
  if (!renderer) return;
  const w = container.clientWidth, h = container.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1); camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);

function buildScene(s) {
  scene3.remove(world);
  world.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
  world = new THREE.Group(); scene3.add(world);
  sceneMsg = s;
  const stone = new THREE.MeshStandardMaterial({ color: srgb(PALETTE.stone), roughness: 0.8 });
  // A solid box's faces are pushed back in depth, so a cloth lying on a face is drawn over it
  // instead of fighting it pixel by pixel.
  const solid = new THREE.MeshStandardMaterial({ color: srgb(PALETTE.stone), roughness: 0.8,
    polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 });
  // Extent of the static scene, for the planes' size.
  const box = new THREE.Box3();
  for (const b of s.boxes) box.expandByPoint(new THREE.Vector3(...b.min)).expandByPoint(new THREE.Vector3(...b.max));
  for (const sp of s.spheres) box.expandByPoint(new THREE.Vector3(...sp.centre));
  const size = box.isEmpty() ? 4 : Math.max(2, box.getSize(new THREE.Vector3()).length() * 1.5);
  for (const p of s.planes) {
    const n = new THREE.Vector3(...p.normal);
    const q = new THREE.Quaternion().setFromUnitVectors(new THREE.Vector3(0, 1, 0), n);
    const g = new THREE.Group();
    const ground = new THREE.Mesh(new THREE.PlaneGeometry(size, size).rotateX(-Math.PI / 2),
      new THREE.MeshStandardMaterial({ color: srgb(PALETTE.ground), roughness: 1, side: THREE.DoubleSide,
        polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 }));
    ground.name = 'ground';
    const grid = new THREE.GridHelper(size, 20, srgb(PALETTE.grid), srgb(PALETTE.grid));
    grid.position.y = 1e-3;
    g.add(ground, grid);
    g.quaternion.copy(q);
    g.position.copy(n.clone().multiplyScalar(p.offset));
    world.add(g);
  }
  for (const b of s.boxes) {
    const min = new THREE.Vector3(...b.min), max = new THREE.Vector3(...b.max);
    const dim = max.clone().sub(min), c = min.clone().add(max).multiplyScalar(0.5);
    const geo = new THREE.BoxGeometry(dim.x, dim.y, dim.z);
    const edges = new THREE.LineSegments(new THREE.EdgesGeometry(geo), new THREE.LineBasicMaterial({ color: srgb(PALETTE.edge) }));
    edges.position.copy(c); world.add(edges);
    const faces = new THREE.Mesh(geo, b.solid ? solid : new THREE.MeshStandardMaterial({
      color: 0xb8bec4, transparent: true, opacity: 0.35, side: THREE.BackSide, depthWrite: false }));
    faces.position.copy(c); world.add(faces);
  }
  for (const sp of s.spheres) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(sp.radius, 32, 20), stone);
    m.position.set(...sp.centre); world.add(m);
  }
  bodies = null;
  if (s.radii.length > 0) {
    bodies = new THREE.InstancedMesh(new THREE.SphereGeometry(1, 24, 16),
      new THREE.MeshStandardMaterial({ roughness: 0.45, metalness: 0.05 }), s.radii.length);
    for (let i = 0; i < s.radii.length; i++) bodies.setColorAt(i, bodyColor(i));
    bodies.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    bodies.frustumCulled = false;
    world.add(bodies);
  }
  // A cloth: the renderer's front and back colours, one mesh per side over one geometry.
  meshes = s.meshes.map((m) => {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * m.vertices), 3));
    geometry.setIndex(new THREE.BufferAttribute(m.index, 1));
    const front = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
      color: srgb(PALETTE.clothFront), side: THREE.FrontSide, roughness: 0.9 }));
    const back = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
      color: srgb(PALETTE.clothBack), side: THREE.BackSide, roughness: 0.9 }));
    front.frustumCulled = false; back.frustumCulled = false; world.add(front, back);
    return { geometry, front, back, first: m.first, vertices: m.vertices };
  });
  // A rope: its links, its particles, and each heavy particle (over twice the rope's median
  // mass) as a ball whose volume grows with its mass.
  lines = s.polylines.map((pl) => {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * pl.points), 3));
    const material = new THREE.LineBasicMaterial({ color: srgb(PALETTE.rope) });
    const line = new THREE.Line(geometry, material);
    const points = new THREE.Points(geometry, new THREE.PointsMaterial({ color: srgb(PALETTE.rope), size: 6, sizeAttenuation: false }));
    line.frustumCulled = false; points.frustumCulled = false;
    world.add(line, points);
    const sorted = [...pl.masses].sort((a, b) => a - b), median = sorted[Math.floor(sorted.length / 2)] || 1;
    const heavy = [];
    pl.masses.forEach((m, i) => { if (m > 2 * median) heavy.push({ i, ratio: m / median }); });
    let balls = null;
    if (heavy.length > 0) {
      balls = new THREE.InstancedMesh(new THREE.SphereGeometry(1, 20, 14),
        new THREE.MeshStandardMaterial({ color: srgb(PALETTE.rope), roughness: 0.6 }), heavy.length);
      balls.frustumCulled = false; world.add(balls);
    }
    return { geometry, points, first: pl.first, count: pl.points, heavy, balls };
  });
  // Pins: a small dark octahedron on every pinned body.
  pins = null;
  if (s.pinned.length > 0) {
    pins = new THREE.InstancedMesh(new THREE.OctahedronGeometry(1), new THREE.MeshStandardMaterial({ color: srgb(PALETTE.edge) }), s.pinned.length);
    pins.frustumCulled = false; world.add(pins);
  }
  markerSize = 0.012 * size;
  status.pins = s.pinned.length;
  status.heavy = lines.reduce((n, l) => n + l.heavy.length, 0);
  buildParams(s.params);
  // The planner's choice, shown only for a scene that states an accuracy.
  document.getElementById('plan-box').style.display = s.plan ? '' : 'none';
  document.getElementById('plan').textContent = s.plan;
  status.plan = s.plan;
  status.scenes += 1;
}

function fitCamera(f) {
  // Like the renderer's default camera: the bounding sphere of everything, seen from the
  // front, a little from the right and above.
  const box = new THREE.Box3();
  const p = new THREE.Vector3();
  for (let i = 0; i < f.bodies.length / 3; i++) {
    const r = sceneMsg.radii[i] || 0;
    p.set(f.bodies[3 * i], f.bodies[3 * i + 1], f.bodies[3 * i + 2]);
    box.expandByPoint(p.clone().addScalar(r)).expandByPoint(p.clone().addScalar(-r));
  }
  for (const b of sceneMsg.boxes) box.expandByPoint(new THREE.Vector3(...b.min)).expandByPoint(new THREE.Vector3(...b.max));
  for (const sp of sceneMsg.spheres) box.expandByPoint(new THREE.Vector3(...sp.centre));
  for (const list of [...f.meshes, ...f.polylines])
    for (let i = 0; i < list.length; i += 3) box.expandByPoint(p.set(list[i], list[i + 1], list[i + 2]));
  // A rope (or cloth) hanging from a pin can swing anywhere within its reach of the pin: frame
  // that whole sphere, not only where it starts.
  const pinned = new Set(sceneMsg.pinned);
  const parts = [...sceneMsg.meshes.map((m, k) => [m.first, f.meshes[k]]), ...sceneMsg.polylines.map((l, k) => [l.first, f.polylines[k]])];
  for (const [first, pos] of parts) {
    if (!pos) continue;
    let seen = 0;
    for (let i = 0; i < pos.length / 3 && seen < 8; i++) { // a few pins bound the reach well enough
      if (!pinned.has(first + i)) continue;
      seen += 1;
      const pin = new THREE.Vector3(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
      let reach = 0;
      for (let j = 0; j < pos.length; j += 3) reach = Math.max(reach, pin.distanceTo(p.set(pos[j], pos[j + 1], pos[j + 2])));
      box.expandByPoint(pin.clone().addScalar(reach)).expandByPoint(pin.clone().addScalar(-reach));
    }
  }
  if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
  for (const pl of sceneMsg.planes) { // include the ground under the bodies
    const n = new THREE.Vector3(...pl.normal);
    for (const c of [box.min.clone(), box.max.clone()]) box.expandByPoint(c.sub(n.clone().multiplyScalar(n.dot(c) - pl.offset)));
  }
  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-3);
  const half = Math.min(THREE.MathUtils.degToRad(20), Math.atan(Math.tan(THREE.MathUtils.degToRad(20)) * camera.aspect));
  const dist = 1.1 * radius / Math.sin(half);
  camera.position.copy(centre).add(new THREE.Vector3(0.55, 0.5, 1.0).normalize().multiplyScalar(dist));
  camera.near = dist / 1000; camera.far = dist * 20; camera.updateProjectionMatrix();
  if (controls) { controls.target.copy(centre); controls.update(); }
}

const mat = new THREE.Matrix4();
function applyFrame(f) {
  if (!sceneMsg) return;
  if (bodies) {
    const n = Math.min(f.bodies.length / 3, sceneMsg.radii.length);
    for (let i = 0; i < n; i++) {
      const r = sceneMsg.radii[i];
      mat.makeScale(r, r, r).setPosition(f.bodies[3 * i], f.bodies[3 * i + 1], f.bodies[3 * i + 2]);
      bodies.setMatrixAt(i, mat);
    }
    bodies.count = n;
    bodies.instanceMatrix.needsUpdate = true;
  }
  f.meshes.forEach((pos, k) => {
    const m = meshes[k]; if (!m) return;
    const attr = m.geometry.getAttribute('position');
    if (attr.array.length === pos.length) { attr.array.set(pos); attr.needsUpdate = true; m.geometry.computeVertexNormals(); }
  });
  f.polylines.forEach((pos, k) => {
    const l = lines[k]; if (!l) return;
    const attr = l.geometry.getAttribute('position');
    if (attr.array.length === pos.length) { attr.array.set(pos); attr.needsUpdate = true; }
    if (l.balls) l.heavy.forEach((h, j) => {
      const r = markerSize * Math.min(Math.cbrt(h.ratio), 6) / 4;
      mat.makeScale(r, r, r).setPosition(pos[3 * h.i], pos[3 * h.i + 1], pos[3 * h.i + 2]);
      l.balls.setMatrixAt(j, mat);
    });
    if (l.balls) l.balls.instanceMatrix.needsUpdate = true;
  });
  if (pins) {
    sceneMsg.pinned.forEach((id, j) => {
      const r = markerSize;
      mat.makeScale(r, r, r).setPosition(f.bodies[3 * id], f.bodies[3 * id + 1], f.bodies[3 * id + 2]);
      pins.setMatrixAt(j, mat);
    });
    pins.instanceMatrix.needsUpdate = true;
  }
  lastFrame = f;
  if (!fitted) { resize(); fitCamera(f); fitted = true; }
}

// ---------------------------------------------------------------- parameters
// A number gets a slider and a number field (whole steps for an integer); a choice gets a
// select widget naming each value. The name sits on its own line above the control.
let paramRows = [];
// What each of the world's parameters means, with its unit (a parameter not listed shows its
// name alone).
const MEANING = {
  dt: 'output step, s',
  'cloth.stiffness_factor': 'x the scene\'s spring stiffness',
  'cloth.integrator': 'time integration of the cloth',
  'rope.iterations': 'Gauss–Seidel sweep cap per step',
  'rigid.iterations': 'solver sweeps per step',
  'rigid.solver': 'contact solver',
};
function showValue(p, x) { return p.integer ? String(Math.round(x)) : String(Number(x.toPrecision(6))); }
function buildParams(list) {
  const root = document.getElementById('params');
  root.textContent = '';
  paramRows = list.map((p, i) => {
    const row = document.createElement('div'); row.className = 'param';
    const label = document.createElement('label'); label.textContent = p.name;
    if (MEANING[p.name]) { const m = document.createElement('span'); m.className = 'meaning'; m.textContent = ` (${MEANING[p.name]})`; label.append(m); }
    const control = document.createElement('div'); control.className = 'control';
    const now = document.createElement('div'); now.className = 'now';
    const id = `param-${p.name}`; label.htmlFor = id;
    let set;
    if (p.choices.length > 0) {
      const select = document.createElement('select'); select.id = id;
      p.choices.forEach((c, k) => { const o = document.createElement('option'); o.value = String(k); o.textContent = c; select.append(o); });
      select.value = String(Math.round(p.value));
      select.addEventListener('change', () => { commands.setParam(i, Number(select.value)); select.blur(); });
      control.append(select);
      set = (x) => { if (document.activeElement !== select) select.value = String(Math.round(x)); };
    } else {
      const slider = document.createElement('input'); slider.type = 'range'; slider.id = `${id}-slider`;
      const number = document.createElement('input'); number.type = 'number'; number.id = id;
      number.min = p.min; number.max = p.max;
      // An integer moves in whole steps (a logarithmic integer slider is rounded).
      number.step = p.integer ? '1' : 'any';
      const linearInt = p.integer && !p.log && p.max - p.min <= 1000;
      slider.min = linearInt ? p.min : 0; slider.max = linearInt ? p.max : 1000; slider.step = 1;
      const toSlider = (x) => linearInt ? x : p.log ? 1000 * Math.log(x / p.min) / Math.log(p.max / p.min) : 1000 * (x - p.min) / (p.max - p.min);
      const fromSlider = (t) => { const x = linearInt ? t : p.log ? p.min * Math.pow(p.max / p.min, t / 1000) : p.min + (p.max - p.min) * t / 1000; return p.integer ? Math.round(x) : x; };
      slider.value = toSlider(p.value); number.value = showValue(p, p.value);
      slider.addEventListener('input', () => { const x = fromSlider(Number(slider.value)); number.value = showValue(p, x); commands.setParam(i, x); });
      number.addEventListener('change', () => {
        let x = Number(number.value); if (!Number.isFinite(x)) return;
        if (p.integer) { x = Math.round(x); number.value = String(x); }
        slider.value = toSlider(x); commands.setParam(i, x);
      });
      control.append(slider, number);
      set = (x) => { if (document.activeElement !== number && document.activeElement !== slider) { number.value = showValue(p, x); slider.value = toSlider(x); } };
    }
    row.append(label, control, now);
    root.append(row);
    return { p, now, set };
  });
}
function describeValue(p, x) {
  if (p.choices.length > 0) return p.choices[Math.round(x)] ?? String(x);
  return showValue(p, x);
}

// ---------------------------------------------------------------- scene picker
const picker = document.getElementById('scene-picker');
function buildCatalog(c) {
  picker.textContent = '';
  c.names.forEach((n, i) => { const o = document.createElement('option'); o.value = String(i); o.textContent = n; picker.append(o); });
  picker.value = String(c.current);
  picker.disabled = c.names.length < 2;
  status.catalog = c.names; status.current = c.current;
  publish();
}
// Blurred after a pick, so the keyboard shortcuts work again at once.
picker.addEventListener('change', () => { commands.load(Number(picker.value)); picker.blur(); });

// ---------------------------------------------------------------- plots
// Each plot draws its quantities against simulated time, with labelled axes; only the plots
// that mean something for the scene are shown (penetration with spheres, stretch with ropes).
const HISTORY = 600;
const PLOTS = [
  { id: 'energy', box: 'plot-energy-box', unit: 'J', always: true,
    lines: [['kinetic', '#c0392b', (f) => f.kinetic], ['potential', '#2f6fb5', (f) => f.potential], ['total', '#222', (f) => f.kinetic + f.potential]] },
  { id: 'pen', box: 'plot-pen-box', unit: '%', quantity: QUANTITY.PENETRATION,
    lines: [['penetration', '#8e44ad', (f) => 100 * f.maxPenRatio]] },
  { id: 'rope', box: 'plot-rope-box', unit: '%', quantity: QUANTITY.ROPE,
    lines: [['stretch', '#2c7a3f', (f) => 100 * f.maxRelViolation]] },
];
const history = { t: [], values: {} };
function clearHistory() { history.t.length = 0; for (const k in history.values) history.values[k].length = 0; }
function shownPlots() { return PLOTS.filter((p) => p.always || (sceneMsg && (sceneMsg.quantities & p.quantity))); }
function layoutPlots() {
  const shown = shownPlots();
  for (const p of PLOTS) document.getElementById(p.box).style.display = shown.includes(p) ? '' : 'none';
  status.plots = shown.map((p) => p.id);
}
function niceStep(range, ticks) {
  const raw = range / ticks, mag = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * mag >= raw) return m * mag;
  return 10 * mag;
}
function fmt(x) { return Math.abs(x) >= 1e4 || (Math.abs(x) < 1e-2 && x !== 0) ? x.toExponential(1) : String(Number(x.toPrecision(3))); }
function drawPlot(p) {
  const canvas = document.getElementById(`plot-${p.id}`);
  const g = canvas.getContext('2d'), w = canvas.width, h = canvas.height;
  const left = 96, right = 12, top = 14, bottom = 46;
  g.clearRect(0, 0, w, h);
  const ts = history.t; if (ts.length === 0) return;
  const lists = p.lines.map(([name]) => history.values[name] || []);
  let lo = Infinity, hi = -Infinity;
  for (const l of lists) for (const x of l) if (Number.isFinite(x)) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
  if (!(hi >= lo)) return;
  if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { hi += 0.5 * Math.max(1e-9, Math.abs(hi) * 0.1); lo -= 0.5 * Math.max(1e-9, Math.abs(lo) * 0.1); }
  const pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
  let t0 = ts[0], t1 = ts[ts.length - 1]; if (t1 - t0 < 1e-9) t1 = t0 + 1e-9;
  const X = (t) => left + (w - left - right) * (t - t0) / (t1 - t0);
  const Y = (x) => top + (h - top - bottom) * (hi - x) / (hi - lo);
  g.font = '18px ui-monospace, monospace'; g.fillStyle = '#5a6573'; g.strokeStyle = '#e3e8ee'; g.lineWidth = 1;
  // Value axis: ticks at round values, labelled with the unit.
  const ys = niceStep(hi - lo, 4);
  g.textAlign = 'right'; g.textBaseline = 'middle';
  for (let v = Math.ceil(lo / ys) * ys; v <= hi; v += ys) {
    const y = Y(v); g.beginPath(); g.moveTo(left, y); g.lineTo(w - right, y); g.stroke();
    g.fillText(`${fmt(v)} ${p.unit}`, left - 6, y);
  }
  // Time axis: ticks at round times in seconds.
  const xs = niceStep(t1 - t0, 5);
  g.textAlign = 'center'; g.textBaseline = 'top';
  for (let t = Math.ceil(t0 / xs) * xs; t <= t1 + 1e-12; t += xs) {
    const x = X(t); g.beginPath(); g.moveTo(x, top); g.lineTo(x, h - bottom); g.stroke();
    g.fillText(fmt(t), x, h - bottom + 4);
  }
  g.textAlign = 'right'; g.fillText('t (s)', w - right, h - 20);
  g.strokeStyle = '#9aa6b4'; g.strokeRect(left, top, w - left - right, h - top - bottom);
  lists.forEach((l, k) => {
    g.strokeStyle = p.lines[k][1]; g.lineWidth = 2; g.beginPath();
    l.forEach((x, i) => { const px = X(ts[i]), py = Y(x); i ? g.lineTo(px, py) : g.moveTo(px, py); });
    g.stroke();
  });
  status.plotted[p.id] = { points: ts.length, t0, t1, unit: p.unit };
}
function record(f) {
  if (history.t.length > 0 && f.time < history.t[history.t.length - 1]) clearHistory();
  history.t.push(f.time);
  for (const p of shownPlots()) for (const [name, , get] of p.lines) (history.values[name] ||= []).push(get(f));
  if (history.t.length > HISTORY) { history.t.shift(); for (const k in history.values) history.values[k].shift(); }
  for (const p of shownPlots()) drawPlot(p);
}

// ---------------------------------------------------------------- connection
const readout = document.getElementById('readout');
const notices = document.getElementById('notices');
let lastStep = -1;
function onScene(s) {
  const other = !sceneMsg || sceneMsg.name !== s.name;
  buildScene(s);
  clearHistory(); status.plotted = {}; status.params = {}; lastStep = -1;
  layoutPlots();
  if (other) fitted = false; // a different scene: fit the camera to it
  status.scene = s.name;
  publish();
}
// Each timed system's phases of the last step (broad, narrow, solve, integrate), in ms.
function phaseLines(phases) {
  const ms = (x) => (1e3 * x).toPrecision(3);
  return phases.map((p) => `${p.system.padEnd(9)} broad ${ms(p.broad)} · narrow ${ms(p.narrow)} · solve ${ms(p.solve)} · integrate ${ms(p.integrate)} ms\n`).join('');
}

function onFrame(f) {
  if (status.frames === 0) status.firstStep = f.step;
  status.frames += 1; status.step = f.step; status.time = f.time; status.running = f.running;
  status.speed = f.speed; status.bodies = f.bodies.length / 3;
  if (sceneMsg) sceneMsg.params.forEach((p, i) => { status.params[p.name] = f.params[i]; });
  applyFrame(f);
  paramRows.forEach((r, i) => { r.now.textContent = `simulation uses ${describeValue(r.p, f.params[i])}`; r.set(f.params[i]); });
  document.getElementById('play').classList.toggle('on', f.running);
  document.getElementById('pause').classList.toggle('on', !f.running);
  if (f.step !== lastStep) { lastStep = f.step; record(f); }
  const q = sceneMsg ? sceneMsg.quantities : 0;
  readout.textContent =
    `step      ${f.step}\ntime      ${f.time.toFixed(4)} s\nbodies    ${status.bodies}\n` +
    `energy    ${(f.kinetic + f.potential).toPrecision(7)} J\n` +
    (q & QUANTITY.PENETRATION ? `contacts  ${f.contacts}\nmax pen.  ${f.maxPen.toExponential(3)} m (${(100 * f.maxPenRatio).toFixed(3)} %)\n` : '') +
    (q & QUANTITY.ROPE ? `stretch   ${(100 * f.maxRelViolation).toExponential(3)} %\n` : '') +
    `step took ${(1e3 * f.stepSeconds).toPrecision(3)} ms (wall)\n` +
    phaseLines(f.phases) +
    `${f.running ? 'running' : 'paused'} at ${f.speed}× real time`;
  status.stepSeconds = f.stepSeconds;
  status.phases = f.phases;
  publish();
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => { status.connected = true; document.getElementById('conn').textContent = `connected to ${location.host}`; publish(); };
  ws.onclose = () => {
    status.connected = false; document.getElementById('conn').textContent = 'disconnected; reconnecting…'; publish();
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    if (!(ev.data instanceof ArrayBuffer)) return;
    const r = new Reader(ev.data);
    if (r.u8() !== VERSION) { notices.textContent = 'server speaks another protocol version'; return; }
    const kind = r.u8();
    if (kind === KIND.SCENE) onScene(decodeScene(r));
    else if (kind === KIND.FRAME) { onFrame(decodeFrame(r)); commands.ack(); } // flow control: ask for the next
    else if (kind === KIND.CATALOG) buildCatalog(decodeCatalog(r));
    else if (kind === KIND.NOTICE) {
      const level = r.u8();
      const text = new TextDecoder().decode(new Uint8Array(ev.data, 3));
      notices.textContent = text; notices.className = level >= 2 ? 'error' : '';
      status.notices.push(text); if (status.notices.length > 20) status.notices.shift();
      publish();
    }
  };
}

// ---------------------------------------------------------------- controls
// One list of keyboard shortcuts: it drives the handler and the table on the page.
const SPEEDS = [...document.getElementById('speed').options].map((o) => Number(o.value));
function changeSpeed(dir) {
  const sel = document.getElementById('speed');
  const k = Math.min(SPEEDS.length - 1, Math.max(0, sel.selectedIndex + dir));
  sel.selectedIndex = k; commands.speed(SPEEDS[k]);
}
function changeScene(dir) {
  const n = status.catalog.length; if (n < 2) return;
  commands.load(((status.current ?? 0) + dir + n) % n);
}
const SHORTCUTS = [
  { keys: [' '], label: 'Space', what: 'play / pause', run: () => (status.running ? commands.pause() : commands.play()) },
  { keys: ['s'], label: 'S', what: 'one step (pauses)', run: () => commands.step() },
  { keys: ['r'], label: 'R', what: 'reset the scene and its parameters', run: () => document.getElementById('reset').click() },
  { keys: ['+', '='], label: '+', what: 'faster', run: () => changeSpeed(1) },
  { keys: ['-'], label: '−', what: 'slower', run: () => changeSpeed(-1) },
  { keys: ['f'], label: 'F', what: 'fit the camera to the scene', run: () => { fitted = false; } },
  { keys: ['n'], label: 'N', what: 'next scene of the folder', run: () => changeScene(1) },
  { keys: ['p'], label: 'P', what: 'previous scene of the folder', run: () => changeScene(-1) },
];
(function listShortcuts() {
  const table = document.getElementById('shortcuts');
  for (const s of SHORTCUTS) {
    const tr = document.createElement('tr');
    const k = document.createElement('td'); const kbd = document.createElement('kbd'); kbd.textContent = s.label; k.append(kbd);
    const w = document.createElement('td'); w.textContent = s.what;
    tr.append(k, w); table.append(tr);
  }
  const extra = document.createElement('tr');
  extra.innerHTML = '<td><kbd>Shift</kbd>+drag</td><td>pull a body (sphere, cloth or rope particle)</td>';
  table.append(extra);
  status.shortcuts = SHORTCUTS.map((s) => s.keys[0]);
})();
document.getElementById('play').onclick = commands.play;
document.getElementById('pause').onclick = commands.pause;
document.getElementById('step').onclick = commands.step;
document.getElementById('reset').onclick = () => { clearHistory(); lastStep = -1; commands.reset(); };
document.getElementById('speed').onchange = (e) => commands.speed(Number(e.target.value));
window.addEventListener('keydown', (e) => {
  if (['INPUT', 'SELECT', 'TEXTAREA'].includes(e.target.tagName) || e.ctrlKey || e.metaKey || e.altKey) return;
  const s = SHORTCUTS.find((s) => s.keys.includes(e.key.toLowerCase()));
  if (s) { s.run(); e.preventDefault(); }
});

// Shift + drag any body: a sphere, a cloth vertex (the nearest corner of the face hit) or a
// rope particle; it is pulled towards the pointer on the plane through it facing the camera.
const raycaster = new THREE.Raycaster();
let dragging = null;
function pointerRay(e) {
  const rect = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
}
function bodyAt(id) {
  if (!lastFrame || 3 * id + 2 >= lastFrame.bodies.length) return null;
  return new THREE.Vector3(lastFrame.bodies[3 * id], lastFrame.bodies[3 * id + 1], lastFrame.bodies[3 * id + 2]);
}
function pick() {
  const hits = [];
  if (bodies) for (const h of raycaster.intersectObject(bodies)) if (sceneMsg.radii[h.instanceId] > 0) { hits.push({ id: h.instanceId, d: h.distance, point: h.point }); break; }
  for (const m of meshes) {
    m.geometry.computeBoundingSphere();
    const h2 = raycaster.intersectObjects([m.front, m.back], false)[0];
    if (!h2) continue;
    const pos = m.geometry.getAttribute('position');
    let best = null;
    for (const v of [h2.face.a, h2.face.b, h2.face.c]) {
      const p = new THREE.Vector3().fromBufferAttribute(pos, v), d = p.distanceTo(h2.point);
      if (!best || d < best.dd) best = { v, dd: d, p };
    }
    hits.push({ id: m.first + best.v, d: h2.distance, point: best.p });
  }
  raycaster.params.Points.threshold = 2 * markerSize;
  for (const l of lines) {
    l.geometry.computeBoundingSphere();
    const h = raycaster.intersectObject(l.points)[0];
    if (h) hits.push({ id: l.first + h.index, d: h.distance, point: h.point });
  }
  hits.sort((a, b) => a.d - b.d);
  return hits[0] || null;
}
function startDrag(hit, pointerId) {
  const normal = camera.getWorldDirection(new THREE.Vector3()).negate();
  dragging = { id: hit.id, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, hit.point) };
  if (controls) controls.enabled = false;
  if (pointerId !== undefined) renderer.domElement.setPointerCapture(pointerId);
  status.lastDrag = hit.id;
  const from = bodyAt(hit.id); status.dragFrom = from ? [from.x, from.y, from.z] : null;
  commands.drag(dragging.id, hit.point);
}
if (renderer) {
  renderer.domElement.addEventListener('pointerdown', (e) => {
    if (!e.shiftKey || !sceneMsg) return;
    pointerRay(e);
    const hit = pick();
    if (hit) startDrag(hit, e.pointerId);
  });
  renderer.domElement.addEventListener('pointermove', (e) => {
    if (!dragging) return;
    pointerRay(e);
    const p = raycaster.ray.intersectPlane(dragging.plane, new THREE.Vector3());
    if (p) { commands.drag(dragging.id, p); }
  });
  renderer.domElement.addEventListener('pointerup', () => {
    if (!dragging) return;
    dragging = null; if (controls) controls.enabled = true; commands.release();
  });
}
// Hooks for the browser test: where a body is on screen and in the world, and the colours the
// page's materials really carry (sRGB).
window.vsimProject = (id) => {
  const p = bodyAt(id); if (!p || !renderer) return null;
  const rect = renderer.domElement.getBoundingClientRect(); p.project(camera);
  return { x: rect.left + (p.x + 1) / 2 * rect.width, y: rect.top + (1 - p.y) / 2 * rect.height };
};
window.vsimBody = (id) => { const p = bodyAt(id); return p ? [p.x, p.y, p.z] : null; };
window.vsimColors = () => {
  const rgb = (c) => { const o = {}; c.getRGB(o, THREE.SRGBColorSpace); return [o.r, o.g, o.b]; };
  const out = { bodies: [] };
  if (bodies) for (let i = 0; i < Math.min(8, sceneMsg.radii.length); i++) { const c = new THREE.Color(); bodies.getColorAt(i, c); out.bodies.push(rgb(c)); }
  if (meshes[0]) { out.clothFront = rgb(meshes[0].front.material.color); }
  if (lines[0]) out.rope = rgb(lines[0].points.material.color);
  world.traverse((o) => { if (o.name === 'ground') out.ground = rgb(o.material.color); });
  return out;
};

function animate() {
  requestAnimationFrame(animate);
  if (renderer) { controls.update(); renderer.render(scene3, camera); status.renders += 1; }
}
resize();
connect();
animate();
publish();
