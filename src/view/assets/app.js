// The bnp view: draws a run's frames (live over /ws, or a replay's /frame/K) with three.js.
// Frame layout: src/view/frame.rs. World z is up; lengths in d0.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const PALETTE = ['#4682c8', '#e67828', '#5aaa5a', '#c8465a', '#966ec8', '#c8b43c'];
const $ = (id) => document.getElementById(id);
// What the tests read.
const state = { ready: false, sphereCount: 0, framesReceived: 0, lastFrame: null, errors: [], drawMs: 0, renderMs: 0, measure: false };
window.bnpView = state;
window.addEventListener('error', (e) => state.errors.push(String(e.message)));

function decodeFrame(buffer) {
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== 'BNPV') throw new Error('not a view frame');
  const n = view.getUint32(4, true), m = view.getUint32(8, true), flags = view.getUint32(12, true);
  const at = 64 + 16 * n;
  return {
    paused: (flags & 1) !== 0,
    step: Number(view.getBigUint64(16, true)),
    t: view.getFloat64(24, true),
    sceneTime: view.getFloat64(32, true),
    baseZ: view.getFloat64(40, true),
    amplitude: view.getFloat32(48, true),
    frequency: view.getFloat32(52, true),
    stepsPerSecond: view.getFloat32(56, true),
    realTimeFactor: view.getFloat32(60, true),
    positions: new Float32Array(buffer, 64, 3 * n),
    speeds: new Float32Array(buffer, 64 + 12 * n, n),
    chainIds: new Uint32Array(buffer, at, 3 * m),
    chainForces: new Float32Array(buffer, at, 3 * m),
    chainCount: m,
    count: n,
    // A sink took some of the run's particles: each one's index into the meta's arrays.
    indices: (flags & 2) !== 0 ? new Uint32Array(buffer, at + 12 * m, n) : null,
    // Each rigid body's shape pose: x, y, z, then the quaternion w, x, y, z.
    bodies: new Float32Array(buffer, at + 12 * m + ((flags & 2) !== 0 ? 4 * n : 0), 7 * (flags >>> 16)),
  };
}

// The control token of the teacher's URL (a view served beyond loopback), handed back with
// every control; /meta says whether this page may steer.
const token = new URLSearchParams(location.search).get('token');
const withToken = (path) => (token ? `${path}?token=${encodeURIComponent(token)}` : path);
const meta = await (await fetch(withToken('/meta'))).json();
let lastFrame = null; // the frame on screen
$('title').textContent = meta.scene;
$('mode').textContent = meta.live ? 'live run' : `replay of ${meta.frame_times.length} frames`;

// Scene, camera, lights.
const host = $('scene');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.localClippingEnabled = true;
host.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color('#f4f4f2');
const camera = new THREE.PerspectiveCamera(40, 1, 0.1, 2000);
camera.up.set(0, 0, 1);
const R = meta.container_radius, H = meta.container_height;
// What the camera, the height colours and the plot span: the bed with room to fly, not a
// container that may be far taller.
const Z = meta.view_height;
// The camera frames from the views' bottom (below the base's lowest point, or a discharge's
// fall to its sink) to that height.
const bottom = Math.min(0, meta.view_bottom ?? 0), span = Z - bottom;
camera.position.set(0, -Math.max(3 * R, 1.5 * span), bottom + 0.55 * span);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0, bottom + 0.45 * span);
controls.update();
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(-1, -2, 3);
scene.add(sun);

// The cut-away: a plane through the axis, facing the camera, clips the wall's near half and
// hides the small spheres whose centres lie before it (whole spheres, as in `bnp render`).
const cut = new THREE.Plane(new THREE.Vector3(0, 1, 0), 0);
const clipping = () => ($('cutaway').checked ? [cut] : []);
const hidden = (x, y) => $('cutaway').checked && cut.normal.x * x + cut.normal.y * y < 0;

// The container: wall (open tube) and base, moved with the base.
const container = new THREE.Group();
const wallGeometry = new THREE.CylinderGeometry(R, R, H, 64, 1, true);
wallGeometry.rotateX(Math.PI / 2);
wallGeometry.translate(0, 0, H / 2);
const wallMaterial = new THREE.MeshLambertMaterial({ color: 0x9aa4ae, transparent: true, opacity: 0.35, side: THREE.DoubleSide });
const wall = new THREE.Mesh(wallGeometry, wallMaterial);
const baseMaterial = new THREE.MeshLambertMaterial({ color: 0x707880, side: THREE.DoubleSide });
const base = new THREE.Mesh(new THREE.CircleGeometry(R, 64), baseMaterial);
container.add(wall);
scene.add(container, base);
// A `[[boundary]]` scene's own boundaries instead: each a mesh from its triangles, those that
// move with the base in a group lifted to it every frame.
const moving = new THREE.Group();
if (meta.boundaries.length > 0) {
  container.visible = false;
  base.visible = false;
  for (const b of meta.boundaries) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(b.positions), 3));
    geometry.setIndex(b.triangles);
    geometry.computeVertexNormals();
    const mesh = new THREE.Mesh(geometry, wallMaterial);
    (b.moves_with_base ? moving : scene).add(mesh);
  }
  scene.add(moving);
}

// Rigid bodies (`[[body]]`): each a mesh of its surface in its own frame, placed by its pose
// every frame; never cut away.
// One colour per body, in the scene's order (those of `bnp render`).
const BODY_COLOURS = [0xc8783c, 0xbe465a, 0x966ec8, 0x5aa05a, 0xd2aa3c];
const bodyMeshes = (meta.bodies ?? []).map((b, k) => {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(b.positions), 3));
  geometry.setIndex(b.triangles);
  geometry.computeVertexNormals();
  const material = new THREE.MeshLambertMaterial({ color: BODY_COLOURS[k % BODY_COLOURS.length], side: THREE.DoubleSide });
  const mesh = new THREE.Mesh(geometry, material);
  scene.add(mesh);
  return mesh;
});
state.bodyCount = bodyMeshes.length;

// Spheres: one instanced mesh per species; the large species is never cut away.
const n = meta.radius.length;
const sphereGeometry = new THREE.SphereGeometry(1, n > 3000 ? 10 : 16, n > 3000 ? 7 : 12);
const meshes = meta.species_names.map((name, s) => {
  const members = [];
  meta.species.forEach((sp, k) => { if (sp === s) members.push(k); });
  const material = new THREE.MeshLambertMaterial({ color: 0xffffff });
  const mesh = new THREE.InstancedMesh(sphereGeometry, material, Math.max(members.length, 1));
  mesh.count = members.length;
  mesh.frustumCulled = false;
  mesh.instanceColor = new THREE.InstancedBufferAttribute(new Float32Array(3 * Math.max(members.length, 1)), 3);
  scene.add(mesh);
  return { s, name, members, mesh, large: s === meta.large_species };
});
state.sphereCount = meshes.reduce((sum, m) => sum + m.mesh.count, 0);

// Force chains: instanced thin cylinders, width and colour by F_n over the mean.
const CHAIN_CAPACITY = 4 * n + 16;
const chainGeometry = new THREE.CylinderGeometry(1, 1, 1, 6, 1, true);
// Unlit and drawn over the spheres: the chains run between the centres of touching spheres,
// so a depth-tested rod would hide inside them.
const chainMaterial = new THREE.MeshBasicMaterial({ color: 0xffffff, depthTest: false, transparent: true, opacity: 0.9 });
const chains = new THREE.InstancedMesh(chainGeometry, chainMaterial, CHAIN_CAPACITY);
chains.renderOrder = 10;
chains.instanceColor = new THREE.InstancedBufferAttribute(new Float32Array(3 * CHAIN_CAPACITY), 3);
chains.count = 0;
chains.frustumCulled = false;
scene.add(chains);

function applyClipping() {
  wallMaterial.clippingPlanes = clipping();
  wallMaterial.needsUpdate = true;
  if (lastFrame) draw(lastFrame);
}
$('cutaway').addEventListener('change', applyClipping);
applyClipping();

// Colours and the legend.
const colour = new THREE.Color();
function ramp(u, out) { // blue -> cyan -> yellow -> red
  u = Math.min(1, Math.max(0, u));
  return out.setHSL(0.66 * (1 - u), 0.85, 0.5);
}
function legend() {
  const by = $('colour-by').value;
  const box = $('legend');
  if (by === 'species') {
    box.innerHTML = meta.species_names.map((name, s) =>
      `<span><span class="swatch" style="background:${PALETTE[s % PALETTE.length]}"></span>${name}</span>`).join(' ');
  } else {
    const [lo, hi, unit] = by === 'speed' ? [0, speedScale(), 'd0/t0'] : [0, Z, 'd0 above the base'];
    const stops = [0, 0.25, 0.5, 0.75, 1].map((u) => '#' + ramp(u, colour).getHexString()).join(',');
    box.innerHTML = `<div style="width:100%"><div id="ramp" style="background:linear-gradient(to right,${stops})"></div>
      <div class="row" style="justify-content:space-between"><span>${lo.toFixed(1)}</span><span>${unit}</span><span>${hi.toFixed(1)}</span></div></div>`;
  }
}
function speedScale() {
  const frequency = lastFrame ? lastFrame.frequency : 0;
  const amplitude = lastFrame ? lastFrame.amplitude : 0;
  return Math.max(1, 2 * Math.PI * frequency * amplitude);
}
$('colour-by').addEventListener('change', () => { legend(); if (lastFrame) draw(lastFrame); });

// One frame onto the scene.
const matrix = new THREE.Matrix4(), position = new THREE.Vector3(), scale = new THREE.Vector3();
const quaternion = new THREE.Quaternion(), up = new THREE.Vector3(0, 1, 0), direction = new THREE.Vector3();
// Where each of the run's particles is in a frame that holds only some (-1: taken by the sink).
const frameSlot = new Int32Array(n);
function draw(frame) {
  const by = $('colour-by').value;
  bodyMeshes.forEach((mesh, k) => {
    const b = frame.bodies.subarray(7 * k, 7 * k + 7);
    if (b.length < 7) return;
    mesh.position.set(b[0], b[1], b[2]);
    mesh.quaternion.set(b[4], b[5], b[6], b[3]);
  });
  if (bodyMeshes.length > 0) state.bodyPositions = bodyMeshes.map((mesh) => mesh.position.toArray());
  const vmax = speedScale();
  if (frame.indices) {
    frameSlot.fill(-1);
    frame.indices.forEach((k, l) => { if (k < n) frameSlot[k] = l; });
  }
  let shown = 0;
  for (const m of meshes) {
    m.members.forEach((k, slot) => {
      const p = frame.positions, l = frame.indices ? frameSlot[k] : k;
      if (l < 0) {
        m.mesh.setMatrixAt(slot, matrix.makeScale(0, 0, 0));
        return;
      }
      const r = m.large || !hidden(p[3 * l], p[3 * l + 1]) ? meta.radius[k] : 0;
      shown += r > 0 ? 1 : 0;
      matrix.makeScale(r, r, r).setPosition(p[3 * l], p[3 * l + 1], p[3 * l + 2]);
      m.mesh.setMatrixAt(slot, matrix);
      if (by === 'species') colour.set(PALETTE[m.s % PALETTE.length]);
      else if (by === 'speed') ramp(frame.speeds[l] / vmax, colour);
      else ramp((p[3 * l + 2] - frame.baseZ) / Z, colour);
      m.mesh.setColorAt(slot, colour);
    });
    m.mesh.instanceMatrix.needsUpdate = true;
    m.mesh.instanceColor.needsUpdate = true;
  }
  let count = 0;
  if ($('chains').checked && frame.chainCount > 0) {
    let mean = 0;
    for (let c = 0; c < frame.chainCount; c++) mean += frame.chainForces[3 * c + 2];
    mean /= frame.chainCount;
    const p = frame.positions;
    for (let c = 0; c < frame.chainCount && count < CHAIN_CAPACITY; c++) {
      const i = frame.chainIds[3 * c], j = frame.chainIds[3 * c + 1];
      if (hidden(p[3 * i], p[3 * i + 1]) || hidden(p[3 * j], p[3 * j + 1])) continue;
      const strength = Math.min(4, frame.chainForces[3 * c + 2] / mean);
      position.set((p[3 * i] + p[3 * j]) / 2, (p[3 * i + 1] + p[3 * j + 1]) / 2, (p[3 * i + 2] + p[3 * j + 2]) / 2);
      direction.set(p[3 * j] - p[3 * i], p[3 * j + 1] - p[3 * i + 1], p[3 * j + 2] - p[3 * i + 2]);
      const length = direction.length();
      if (length === 0) continue;
      quaternion.setFromUnitVectors(up, direction.divideScalar(length));
      const width = 0.04 + 0.05 * strength;
      matrix.compose(position, quaternion, scale.set(width, length, width));
      chains.setMatrixAt(count, matrix);
      chains.setColorAt(count, colour.setHSL(0.14 - 0.035 * strength, 1.0, 0.5));
      count++;
    }
    chains.instanceMatrix.needsUpdate = true;
    chains.instanceColor.needsUpdate = true;
  }
  chains.count = count;
  container.position.z = meta.wall_moves ? frame.baseZ : 0;
  moving.position.z = frame.baseZ;
  base.position.z = frame.baseZ;
  const gamma = frame.amplitude * (2 * Math.PI * frame.frequency) ** 2 / meta.g;
  $('clock').textContent =
    `t = ${frame.t.toFixed(3)} t0   ${cycles ? `cycle ${frame.sceneTime.toFixed(3)}   ` : ''}step ${frame.step}\n` +
    (meta.live ? `${frame.stepsPerSecond.toFixed(0)} steps/s   real-time factor ${frame.realTimeFactor.toFixed(3)}${frame.paused ? '   PAUSED' : ''}\n` : '') +
    (frame.amplitude > 0 ? `A = ${frame.amplitude.toFixed(3)} d0   f = ${frame.frequency.toFixed(4)} 1/t0   Γ = ${gamma.toFixed(2)}` : 'no vibration');
  lastFrame = frame;
  state.lastFrame = { t: frame.t, step: frame.step, sceneTime: frame.sceneTime, chains: count, particles: frame.count, shown };
}

// Whether the scene counts its time in cycles (it vibrates), else in t0.
const cycles = meta.unit_name === 'cycle';
// The curves' names: the paper's large sphere among small ones, or the largest species and
// the others' centre of mass (any other mix of species).
{
  const names = meta.species_names, large = meta.large_species;
  const counts = names.map((_, s) => meta.species.filter((k) => k === s).length);
  const brazilNut = names.length === 2 && large !== null && counts[large] === 1;
  $('legend-large').textContent = large === null ? 'no larger species'
    : brazilNut ? 'large sphere above the base' : `${names[large]} (largest species) above the base`;
  $('legend-others').textContent = brazilNut ? "small spheres' centre of mass (d0)"
    : large === null ? "the spheres' centre of mass (d0)" : "the other species' centre of mass (d0)";
}

// The rise curve: history from the server, then each live frame's point.
const history = meta.history.slice();
function risePoint(frame) {
  let large = 0, largeMass = 0, com = 0, mass = 0;
  const p = frame.positions;
  for (let l = 0; l < frame.count; l++) {
    const k = frame.indices ? frame.indices[l] : l;
    const m = meta.radius[k] ** 3, z = p[3 * l + 2] - frame.baseZ;
    if (meta.species[k] === meta.large_species) { large += m * z; largeMass += m; } else { com += m * z; mass += m; }
  }
  return [frame.sceneTime, largeMass > 0 ? large / largeMass : NaN, mass > 0 ? com / mass : NaN];
}
function plot(marker) {
  const canvas = $('plot'), g = canvas.getContext('2d');
  const w = canvas.width, h = canvas.height, pad = 36;
  g.clearRect(0, 0, w, h);
  g.font = '20px sans-serif'; g.fillStyle = '#444'; g.strokeStyle = '#999'; g.lineWidth = 1;
  const tMax = Math.max(meta.end, ...history.map((q) => q[0]), 1e-9);
  const zMax = Math.max(Z, ...history.map((q) => (Number.isFinite(q[1]) ? q[1] : 0)), 1);
  const x = (t) => pad + (w - pad - 8) * t / tMax, y = (z) => h - pad - (h - pad - 8) * z / zMax;
  g.beginPath(); g.moveTo(pad, 8); g.lineTo(pad, h - pad); g.lineTo(w - 8, h - pad); g.stroke();
  g.fillText('0', pad - 16, h - pad + 20);
  g.fillText(`${tMax.toFixed(1)} ${cycles ? 'cycles' : 't0'}`, w - 150, h - pad + 24);
  g.fillText(`${zMax.toFixed(0)} d0`, 2, 24);
  for (const [column, style] of [[1, '#d04020'], [2, '#3070c0']]) {
    g.beginPath(); g.strokeStyle = style; g.lineWidth = 2;
    let started = false;
    for (const q of history) {
      if (!Number.isFinite(q[column])) continue;
      if (started) g.lineTo(x(q[0]), y(q[column])); else { g.moveTo(x(q[0]), y(q[column])); started = true; }
    }
    g.stroke();
  }
  if (marker !== undefined) {
    g.strokeStyle = '#222'; g.setLineDash([4, 4]); g.beginPath();
    g.moveTo(x(marker), 8); g.lineTo(x(marker), h - pad); g.stroke(); g.setLineDash([]);
  }
}

// Moving averages of the page's own cost, ms (`examples/view_page_timing.rs` reads them).
const average = (old, sample) => (old === 0 ? sample : 0.9 * old + 0.1 * sample);
function show(buffer, fromStream) {
  const frame = decodeFrame(buffer);
  turnCut();
  const started = performance.now();
  draw(frame);
  state.drawMs = average(state.drawMs, performance.now() - started);
  if (fromStream) {
    const point = risePoint(frame);
    if (!history.length || point[0] > history[history.length - 1][0]) history.push(point);
  }
  state.framesReceived++;
  if (state.framesReceived === 1) legend();
}

// Rendering loop: the cut-away plane turns with the camera.
function resize() {
  const w = host.clientWidth, h = host.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();
let plotDue = true;
// The cut turns with the camera; a still replay redraws its frame when the camera moves.
function turnCut() {
  const look = new THREE.Vector3();
  camera.getWorldDirection(look);
  cut.normal.set(look.x, look.y, 0);
  if (cut.normal.lengthSq() < 1e-9) cut.normal.set(0, 1, 0);
  cut.normal.normalize();
}
let redrawDue = false;
controls.addEventListener('change', () => { redrawDue = true; });
function loop() {
  turnCut();
  if (redrawDue && lastFrame && !meta.live) { draw(lastFrame); }
  redrawDue = false;
  const started = performance.now();
  renderer.render(scene, camera);
  if (state.measure) renderer.getContext().finish(); // time the drawing, not its queueing
  state.renderMs = average(state.renderMs, performance.now() - started);
  if (plotDue) { plot(lastFrame && !meta.live ? lastFrame.sceneTime : undefined); plotDue = false; }
  requestAnimationFrame(loop);
}
setInterval(() => { plotDue = true; }, 500);

const status = (text) => { $('status').textContent = text; };

if (meta.live) {
  // A watcher's page (no control token) streams the run without its controls.
  $('live-controls').hidden = !meta.controls;
  let paused = false;
  const post = async (body) => {
    const reply = await fetch(withToken('/control'), { method: 'POST', body: JSON.stringify(body) });
    const answer = await reply.json();
    status(answer.message);
    return answer;
  };
  $('pause').addEventListener('click', async () => {
    const answer = await post({ action: paused ? 'resume' : 'pause' });
    if (answer.ok) { paused = !paused; $('pause').textContent = paused ? 'Resume' : 'Pause'; }
  });
  const gammaOf = (a, f) => a * (2 * Math.PI * f) ** 2 / meta.g;
  const amplitudeOf = (gamma, f) => gamma * meta.g / (2 * Math.PI * f) ** 2;
  let formFilled = false;
  const fillForm = (frame) => {
    $('amplitude').value = frame.amplitude.toFixed(4);
    $('frequency').value = frame.frequency.toFixed(4);
    $('gamma').value = gammaOf(frame.amplitude, frame.frequency).toFixed(2);
    $('gamma-value').textContent = Number($('gamma').value).toFixed(2);
  };
  $('gamma').addEventListener('input', () => {
    $('gamma-value').textContent = Number($('gamma').value).toFixed(2);
    $('amplitude').value = amplitudeOf(Number($('gamma').value), Number($('frequency').value)).toFixed(4);
  });
  $('amplitude').addEventListener('input', () => {
    $('gamma').value = gammaOf(Number($('amplitude').value), Number($('frequency').value)).toFixed(2);
    $('gamma-value').textContent = Number($('gamma').value).toFixed(2);
  });
  $('apply').addEventListener('click', () => post({
    action: 'drive', amplitude: Number($('amplitude').value), frequency: Number($('frequency').value),
  }));
  if (!meta.vibrating) for (const id of ['gamma', 'amplitude', 'frequency', 'apply']) $(id).disabled = true;
  const connect = () => {
    const socket = new WebSocket(`ws://${location.host}/ws`);
    socket.binaryType = 'arraybuffer';
    socket.onmessage = (event) => {
      show(event.data, true);
      if (!formFilled && lastFrame) { fillForm(lastFrame); formFilled = true; }
      if (lastFrame.paused !== paused) { paused = lastFrame.paused; $('pause').textContent = paused ? 'Resume' : 'Pause'; }
    };
    socket.onopen = () => { state.ready = true; status('connected'); };
    socket.onclose = () => { status('the run has ended or the connection dropped; retrying…'); setTimeout(connect, 2000); };
  };
  connect();
} else {
  $('replay-controls').hidden = false;
  const slider = $('slider');
  slider.max = Math.max(0, meta.frame_times.length - 1);
  let playing = false, loading = false;
  const load = async (k) => {
    loading = true;
    const reply = await fetch(`/frame/${k}`);
    show(await reply.arrayBuffer(), false);
    $('frame-label').textContent = `frame ${k + 1} of ${meta.frame_times.length}`;
    plotDue = true;
    loading = false;
    state.ready = true;
  };
  slider.addEventListener('input', () => { if (!loading) load(Number(slider.value)); });
  $('play').addEventListener('click', () => { playing = !playing; $('play').textContent = playing ? 'Stop' : 'Play'; });
  setInterval(async () => {
    if (!playing || loading) return;
    const next = (Number(slider.value) + 1) % meta.frame_times.length;
    slider.value = next;
    await load(next);
  }, 100);
  // `?frame=K` opens the replay at frame K (a link for a lesson).
  const first = Math.min(Math.max(0, Number(new URLSearchParams(location.search).get('frame')) || 0), Number(slider.max));
  slider.value = first;
  if (meta.frame_times.length) await load(first);
}
legend();
requestAnimationFrame(loop);
