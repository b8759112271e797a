// The replay page of `soarobot animate --html`: a three.js scene of the robot posed frame by frame from the
// body poses computed in Python, uPlot plots on the same time cursor, play/pause, speed and a scrubber.
// Part of soarobot (BSD-3-Clause). Reads its data from <script id="soarobot-data">; needs no network.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const DATA = JSON.parse(document.getElementById('soarobot-data').textContent);
const COLOURS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f',
                 '#bcbd22', '#17becf'];

function bytes(b64) {
  const s = atob(b64), u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return u.buffer;
}
const f32 = (b64) => new Float32Array(bytes(b64));
const f64 = (b64) => new Float64Array(bytes(b64));
const u32 = (b64) => new Uint32Array(bytes(b64));
// MuJoCo's quaternions are (w, x, y, z), three.js's (x, y, z, w)
const mjQuat = (q, k = 0) => new THREE.Quaternion(q[k + 1], q[k + 2], q[k + 3], q[k]);

THREE.Object3D.DEFAULT_UP.set(0, 0, 1);  // z up, as in the robot's model

const viewport = document.getElementById('viewport');
const scrubber = document.getElementById('scrubber');
const readout = document.getElementById('time');
const playButton = document.getElementById('play');
const speedPick = document.getElementById('speed');
const runPick = document.getElementById('run');

let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (e) {
  document.getElementById('nogl').style.display = 'flex';
}
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef0f3);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
const key = new THREE.DirectionalLight(0xffffff, 1.8);
key.position.set(2, -2, 4);
scene.add(key);
const fill = new THREE.DirectionalLight(0xffffff, 0.6);
fill.position.set(-2, 3, 3);
scene.add(fill);
const camera = new THREE.PerspectiveCamera(45, 4 / 3, 0.01, 1000);
let controls = null;
if (renderer) {
  renderer.setPixelRatio(window.devicePixelRatio);
  viewport.appendChild(renderer.domElement);
  controls = new OrbitControls(camera, renderer.domElement);
  controls.addEventListener('change', () => { needsDraw = true; });
}

// ---- the robot: one group per body, its geoms (or capsules between joint origins) fixed in it ----
function geomMesh(g, meshes) {
  let geo;
  const s = g.size;
  if (g.kind === 'sphere') geo = new THREE.SphereGeometry(s[0], 32, 16);
  else if (g.kind === 'ellipsoid') { geo = new THREE.SphereGeometry(1, 32, 16); geo.scale(s[0], s[1], s[2]); }
  else if (g.kind === 'capsule') { geo = new THREE.CapsuleGeometry(s[0], 2 * s[1], 8, 24); geo.rotateX(Math.PI / 2); }
  else if (g.kind === 'cylinder') { geo = new THREE.CylinderGeometry(s[0], s[0], 2 * s[1], 32); geo.rotateX(Math.PI / 2); }
  else if (g.kind === 'box') geo = new THREE.BoxGeometry(2 * s[0], 2 * s[1], 2 * s[2]);
  else {
    const m = meshes[g.mesh];
    geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.BufferAttribute(m.vertArray, 3));
    geo.setIndex(new THREE.BufferAttribute(m.faceArray, 1));
    geo.computeVertexNormals();
  }
  const [r, gr, b, a] = g.rgba;
  const mat = new THREE.MeshStandardMaterial({ color: new THREE.Color(r, gr, b), roughness: 0.55, metalness: 0.1,
    transparent: a < 1, opacity: a, flatShading: g.kind === 'mesh' });
  const mesh = new THREE.Mesh(geo, mat);
  mesh.position.set(...g.pos);
  mesh.quaternion.copy(mjQuat(g.quat));
  return mesh;
}

function linkMesh(link) {
  const to = new THREE.Vector3(...link.to), len = to.length();
  const mat = new THREE.MeshStandardMaterial({ color: 0x8a9099, roughness: 0.5, metalness: 0.2 });
  if (len < 1e-9) return new THREE.Mesh(new THREE.SphereGeometry(1.3 * link.radius, 24, 12), mat);
  const mesh = new THREE.Mesh(new THREE.CapsuleGeometry(link.radius, len, 8, 24), mat);
  mesh.position.copy(to.clone().multiplyScalar(0.5));
  mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), to.clone().normalize());
  return mesh;
}

let robot = null, bodies = [], builtScene = -1;
function buildRobot(k) {
  if (robot) scene.remove(robot);
  const sd = DATA.scenes[k];
  for (const m of sd.meshes) { m.vertArray ??= f32(m.vert); m.faceArray ??= u32(m.face); }
  robot = new THREE.Group();
  bodies = [];
  for (let b = 0; b < sd.nbody; b++) { const grp = new THREE.Group(); bodies.push(grp); robot.add(grp); }
  for (const g of sd.geoms) bodies[g.body].add(geomMesh(g, sd.meshes));
  for (const l of sd.links) bodies[l.body].add(linkMesh(l));
  scene.add(robot);
  builtScene = k;
}

// ---- the tip paths: desired (green, faint ahead, solid behind) and actual (red, behind) ----
let extras = null;
function line(points, colour, opacity) {
  const geo = new THREE.BufferGeometry();
  geo.setAttribute('position', new THREE.BufferAttribute(points, 3));
  return new THREE.Line(geo, new THREE.LineBasicMaterial({ color: colour, transparent: opacity < 1, opacity }));
}

// ---- the run shown ----
let run = null, t = 0, playing = false, needsDraw = true, plots = [];
function loadRun(i) {
  run = DATA.runs[i];
  run.posArray ??= f32(run.pos);
  run.quatArray ??= f32(run.quat);
  run.tipsArray ??= f32(run.tips);
  if (run.scene !== builtScene) buildRobot(run.scene);
  if (extras) scene.remove(extras);
  extras = new THREE.Group();
  const n = run.frames, des = new Float32Array(3 * n), act = new Float32Array(3 * n);
  for (let f = 0; f < n; f++) for (let c = 0; c < 3; c++) {
    des[3 * f + c] = run.tipsArray[6 * f + c];
    act[3 * f + c] = run.tipsArray[6 * f + 3 + c];
  }
  run.desAhead = line(des, 0x1a9a30, 0.3);
  run.desBehind = line(des, 0x1a9a30, 1);
  run.actBehind = line(act, 0xd01010, 1);
  const cam = run.camera, r = Math.max(0.004, 0.006 * cam.distance);
  run.desBall = new THREE.Mesh(new THREE.SphereGeometry(1.4 * r, 16, 8), new THREE.MeshBasicMaterial({ color: 0x1a9a30 }));
  run.actBall = new THREE.Mesh(new THREE.SphereGeometry(1.1 * r, 16, 8), new THREE.MeshBasicMaterial({ color: 0xd01010 }));
  extras.add(run.desAhead, run.desBehind, run.actBehind, run.desBall, run.actBall);
  // a tree's other hands: the same trails and balls, from run.more (frames × hands × [desired, actual] × 3)
  run.moreArray ??= f32(run.more);
  run.moreTrails = [];
  for (let h = 0; h < run.hands; h++) {
    const hd = new Float32Array(3 * n), ha = new Float32Array(3 * n);
    for (let f = 0; f < n; f++) for (let c = 0; c < 3; c++) {
      hd[3 * f + c] = run.moreArray[((f * run.hands + h) * 2) * 3 + c];
      ha[3 * f + c] = run.moreArray[((f * run.hands + h) * 2 + 1) * 3 + c];
    }
    const trail = {
      desAhead: line(hd, 0x1a9a30, 0.3), desBehind: line(hd, 0x1a9a30, 1), actBehind: line(ha, 0xd01010, 1),
      desBall: run.desBall.clone(), actBall: run.actBall.clone(),
    };
    extras.add(trail.desAhead, trail.desBehind, trail.actBehind, trail.desBall, trail.actBall);
    run.moreTrails.push(trail);
  }
  const size = Math.max(1, Math.ceil(2 * cam.distance));
  const grid = new THREE.GridHelper(size, Math.round(size / 0.25), 0x9aa0aa, 0xc4c8cf);
  grid.rotateX(Math.PI / 2);
  grid.position.set(Math.round(cam.target[0]), Math.round(cam.target[1]), run.floor);
  extras.add(grid);
  scene.add(extras);
  camera.fov = cam.fovy;
  camera.near = cam.distance / 100;
  camera.far = cam.distance * 100;
  camera.position.set(...cam.eye);
  if (controls) { controls.target.set(...cam.target); controls.update(); }
  camera.lookAt(...cam.target);
  camera.updateProjectionMatrix();
  const dur = (n - 1) / run.fps;
  scrubber.max = String(dur);
  scrubber.step = String(1 / run.fps);
  document.getElementById('title').textContent = run.title;
  document.getElementById('warning').textContent = run.model_changed
    ? 'the MJCF has changed since the run; the motion is shown on the current model' : '';
  buildPlots();
  setTime(Math.min(t, dur));
}

function frameIndex() { return Math.min(run.frames - 1, Math.max(0, Math.round(t * run.fps))); }

function pose() {
  const f = frameIndex(), nb = run.nbody, P = run.posArray, Q = run.quatArray;
  for (let b = 0; b < nb; b++) {
    const k = f * nb + b;
    bodies[b].position.set(P[3 * k], P[3 * k + 1], P[3 * k + 2]);
    bodies[b].quaternion.copy(mjQuat(Q, 4 * k));
  }
  run.desAhead.geometry.setDrawRange(f, run.frames - f);
  run.desBehind.geometry.setDrawRange(0, f + 1);
  run.actBehind.geometry.setDrawRange(0, f + 1);
  const T = run.tipsArray;
  run.desBall.position.set(T[6 * f], T[6 * f + 1], T[6 * f + 2]);
  run.actBall.position.set(T[6 * f + 3], T[6 * f + 4], T[6 * f + 5]);
  run.moreTrails.forEach((trail, h) => {
    const M = run.moreArray, k = ((f * run.hands + h) * 2) * 3;
    trail.desAhead.geometry.setDrawRange(f, run.frames - f);
    trail.desBehind.geometry.setDrawRange(0, f + 1);
    trail.actBehind.geometry.setDrawRange(0, f + 1);
    trail.desBall.position.set(M[k], M[k + 1], M[k + 2]);
    trail.actBall.position.set(M[k + 3], M[k + 4], M[k + 5]);
  });
}

function setTime(s) {
  const dur = (run.frames - 1) / run.fps;
  t = Math.min(Math.max(s, 0), dur);
  scrubber.value = String(t);
  readout.textContent = `t = ${(run.t0 + t).toFixed(2)} s of ${(run.t0 + dur).toFixed(2)} s`;
  pose();
  for (const p of plots) placeCursor(p);
  needsDraw = true;
}

// ---- plots: uPlot, a vertical line at the replay time; a click or drag sets the time ----
function placeCursor(p) {
  const now = run.t0 + t, x = p.u.valToPos(now, 'x');
  p.cursor.style.left = `${x}px`;
  p.cursor.style.display = Number.isFinite(x) ? '' : 'none';
  // the legend shows the values at the replay time (the sample at or just before it)
  const T = p.u.data[0];
  let lo = 0, hi = T.length - 1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (T[mid] <= now) lo = mid; else hi = mid - 1; }
  if (!p.hovering) p.u.setLegend({ idx: lo });
}

function plotWidth() { return Math.max(200, document.getElementById('plots').clientWidth - 20); }
// the plots share the panel's height, less their titles and legends, 110 px each at least
function fitPlots() {
  if (!plots.length) return;
  const width = plotWidth();
  for (const p of plots) if (p.u.width !== width) p.u.setSize({ width, height: p.u.height });
  let extra = 0;
  for (const p of plots) extra += p.el.offsetHeight - p.u.height;
  const height = Math.max(110, Math.floor((document.getElementById('plots').clientHeight - 12 - extra) / plots.length));
  for (const p of plots) { if (p.u.height !== height) p.u.setSize({ width, height }); placeCursor(p); }
}

function buildPlots() {
  for (const p of plots) p.u.destroy();
  plots = [];
  const box = document.getElementById('plots');
  box.replaceChildren();
  for (const [k, pd] of run.plots.entries()) {
    const el = document.createElement('div');
    el.className = 'plot';
    box.appendChild(el);
    const data = [f64(pd.t), ...pd.series.map((s) => f32(s.y))];
    const series = [{ label: 't [s]', value: (u, v) => (v == null ? '' : v.toFixed(3)) },
      ...pd.series.map((s, k) => ({ label: s.label, stroke: COLOURS[k % COLOURS.length], width: 1,
        value: (u, v) => (v == null ? '' : Math.abs(v) >= 1000 ? v.toFixed(0) : v.toPrecision(3)) }))];
    const u = new uPlot({ title: pd.title, width: plotWidth(), height: 150, scales: { x: { time: false } },
      series, axes: [k === run.plots.length - 1 ? { label: 'time [s]' } : {}, { size: 64 }], cursor: { drag: { x: false, y: false } } }, data, el);
    const cursor = document.createElement('div');
    cursor.className = 'cursor';
    u.over.appendChild(cursor);
    let down = false;
    const seek = (e) => { pause(); setTime(u.posToVal(e.offsetX, 'x') - run.t0); };
    const p = { u, el, cursor, hovering: false };
    u.over.addEventListener('mousedown', (e) => { down = true; seek(e); });
    u.over.addEventListener('mousemove', (e) => { if (down) seek(e); });
    u.over.addEventListener('mouseenter', () => { p.hovering = true; });
    u.over.addEventListener('mouseleave', () => { p.hovering = false; placeCursor(p); });
    window.addEventListener('mouseup', () => { down = false; });
    plots.push(p);
    placeCursor(p);
  }
  fitPlots();
}

// ---- controls and the loop ----
function pause() { playing = false; playButton.textContent = 'Play'; }
function play() {
  if (t >= (run.frames - 1) / run.fps) setTime(0);
  playing = true; playButton.textContent = 'Pause'; last = performance.now();
}
playButton.addEventListener('click', () => (playing ? pause() : play()));
scrubber.addEventListener('input', () => { pause(); setTime(Number(scrubber.value)); });
document.addEventListener('keydown', (e) => {
  if (e.code === 'Space' && e.target.tagName !== 'SELECT') { e.preventDefault(); playing ? pause() : play(); }
});

function resize() {
  if (renderer) {
    const w = viewport.clientWidth, h = viewport.clientHeight;
    renderer.setSize(w, h);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
  }
  fitPlots();
  needsDraw = true;
}
const observer = new ResizeObserver(resize);
observer.observe(viewport);
observer.observe(document.getElementById('plots'));

if (![...speedPick.options].some((o) => Number(o.value) === DATA.speed)) {
  speedPick.add(new Option(`${DATA.speed}×`, String(DATA.speed)));
}
speedPick.value = [...speedPick.options].find((o) => Number(o.value) === DATA.speed).value;

if (DATA.runs.length > 1) {
  document.getElementById('runpick').hidden = false;
  DATA.runs.forEach((r, i) => runPick.add(new Option(r.label, String(i))));
  runPick.addEventListener('change', () => loadRun(Number(runPick.value)));
}

let last = performance.now(), drawn = 0;
function tick(now) {
  if (playing) {
    const dur = (run.frames - 1) / run.fps;
    let s = t + ((now - last) / 1000) * Number(speedPick.value);
    if (s > dur) s = 0;  // loop
    setTime(s);
  }
  last = now;
  if (needsDraw && renderer) { renderer.render(scene, camera); needsDraw = false; drawn++; }
  requestAnimationFrame(tick);
}

loadRun(0);
resize();
requestAnimationFrame(tick);

// For tests and scripts: the replay's state, and the screen position (CSS pixels in the page) of each body's
// origin and of both tips at the current frame (then of every other hand's two, a tree's run).
window.soarobot = {
  get time() { return run.t0 + t; },
  get frame() { return frameIndex(); },
  get drawn() { return drawn; },
  get webgl() { return renderer !== null; },
  setTime: (s) => { pause(); setTime(s - run.t0); },
  project() {
    const rect = viewport.getBoundingClientRect(), pts = [];
    const world = bodies.slice(1).map((b) => b.position.clone());
    world.push(run.desBall.position.clone(), run.actBall.position.clone());
    for (const trail of run.moreTrails) world.push(trail.desBall.position.clone(), trail.actBall.position.clone());
    for (const v of world) {
      v.project(camera);
      pts.push([rect.left + (v.x + 1) / 2 * rect.width, rect.top + (1 - v.y) / 2 * rect.height]);
    }
    return pts;
  },
};
