// viewer.js
// ---------
// The rig viewer's own code: loads the embedded glb, lights it, and builds the
// shape sliders, the clip player and the overlays (landmarks, muscles, skull)
// from the rig data the glb carries in its root node's extras ("autorig").
// Everything it needs is inside the page: no request leaves it.

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { RoomEnvironment } from 'three/addons/environments/RoomEnvironment.js';

const config = JSON.parse(document.getElementById('rig-config').textContent);

function glbBytes() {
  const text = document.getElementById('rig-glb').textContent.trim();
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
  return bytes.buffer;
}

const host = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.toneMapping = THREE.ACESFilmicToneMapping;
renderer.toneMappingExposure = 0.8;
host.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2b2e33);
const pmrem = new THREE.PMREMGenerator(renderer);
scene.environment = pmrem.fromScene(new RoomEnvironment(), 0.04).texture;
scene.environmentIntensity = 0.25;
// studio light: a key from above one side, a dimmer fill from the other, a cool rim behind;
// attached to the camera so the face stays lit as it turns
const key = new THREE.DirectionalLight(0xfff4e8, 1.5);
key.position.set(1.2, 1.4, 1.6);
const fill = new THREE.DirectionalLight(0xe8f0ff, 0.5);
fill.position.set(-1.6, 0.2, 1.0);
const rim = new THREE.DirectionalLight(0xbfd4ff, 0.8);
rim.position.set(-0.6, 1.0, -2.0);

const camera = new THREE.PerspectiveCamera(30, 1, 0.001, 100);
for (const light of [key, fill, rim]) {
  camera.add(light);
  camera.add(light.target);
  light.target.position.set(0, 0, -1); // shine along the camera's view, from the light's side
}
scene.add(camera);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;

const state = {
  ready: false, error: null, names: [], meshes: [], mixer: null, actions: {}, current: null,
  playing: false, overlays: {}, frames: 0,
};
window.viewer = state;

function resize() {
  const w = host.clientWidth || 1, h = host.clientHeight || 1;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);

// ---- shapes -------------------------------------------------------------------
function setWeight(name, value) {
  for (const mesh of state.meshes) {
    const k = mesh.morphTargetDictionary[name];
    if (k !== undefined) mesh.morphTargetInfluences[k] = value;
  }
  const input = document.querySelector(`input[data-shape="${CSS.escape(name)}"]`);
  if (input) { input.value = value; input.nextElementSibling.value = Number(value).toFixed(2); }
}

function weights() {
  const out = {};
  const mesh = state.meshes[0];
  if (!mesh) return out;
  for (const [name, k] of Object.entries(mesh.morphTargetDictionary)) out[name] = mesh.morphTargetInfluences[k];
  return out;
}

function buildSliders(names) {
  const box = document.getElementById('groups');
  const groups = new Map();
  const inGroup = new Set();
  for (const [group, members] of Object.entries(config.groups)) {
    const have = members.filter((n) => names.includes(n));
    have.forEach((n) => inGroup.add(n));
    if (have.length) groups.set(group, have);
  }
  const rest = names.filter((n) => !inGroup.has(n));
  if (rest.length) groups.set('other', rest);
  for (const [group, members] of groups) {
    const title = document.createElement('h2');
    title.textContent = `${group} (${members.length})`;
    const list = document.createElement('div');
    list.dataset.group = group;
    title.addEventListener('click', () => list.classList.toggle('hidden'));
    for (const name of members) {
      const row = document.createElement('label');
      row.className = 'slider';
      row.dataset.name = name.toLowerCase();
      const span = document.createElement('span');
      span.textContent = name;
      span.title = name;
      const input = document.createElement('input');
      Object.assign(input, { type: 'range', min: 0, max: 1, step: 0.01, value: 0 });
      input.dataset.shape = name;
      const out = document.createElement('output');
      out.value = '0.00';
      input.addEventListener('input', () => { pause(); setWeight(name, Number(input.value)); });
      row.append(span, input, out);
      list.appendChild(row);
    }
    box.append(title, list);
  }
  document.getElementById('search').addEventListener('input', (event) => {
    const q = event.target.value.trim().toLowerCase();
    for (const row of box.querySelectorAll('.slider')) row.classList.toggle('hidden', q !== '' && !row.dataset.name.includes(q));
  });
  document.getElementById('reset').addEventListener('click', () => { pause(); names.forEach((n) => setWeight(n, 0)); });
}

// ---- clips --------------------------------------------------------------------
const clipSelect = document.getElementById('clip');
const playButton = document.getElementById('play');
const timeInput = document.getElementById('time');
const clock = document.getElementById('clock');

function currentAction() { return state.current ? state.actions[state.current] : null; }

function select(name) {
  for (const action of Object.values(state.actions)) action.stop();
  state.current = name;
  clipSelect.value = name;
  const action = currentAction();
  if (!action) return;
  action.reset().play();
  action.paused = !state.playing;
  timeInput.max = action.getClip().duration;
  seek(0);
}

function play(name) {
  if (name && name !== state.current) select(name);
  const action = currentAction();
  if (!action) return;
  state.playing = true;
  action.paused = false;
  playButton.textContent = 'Pause';
}

function pause() {
  const action = currentAction();
  state.playing = false;
  if (action) action.paused = true;
  playButton.textContent = 'Play';
}

function seek(seconds) {
  const action = currentAction();
  if (!action) return;
  action.time = Math.min(Math.max(seconds, 0), action.getClip().duration);
  state.mixer.update(0);
  showTime();
}

function showTime() {
  const action = currentAction();
  if (!action) return;
  timeInput.value = action.time;
  clock.value = `${action.time.toFixed(2)} s`;
  const values = weights();
  for (const input of document.querySelectorAll('input[data-shape]')) {
    const v = values[input.dataset.shape] || 0;
    input.value = v;
    input.nextElementSibling.value = v.toFixed(2);
  }
}

function buildClips(animations, root) {
  state.mixer = new THREE.AnimationMixer(root);
  for (const clip of animations) {
    const action = state.mixer.clipAction(clip);
    action.setLoop(THREE.LoopRepeat, Infinity);
    state.actions[clip.name] = action;
    const option = document.createElement('option');
    option.value = option.textContent = clip.name;
    clipSelect.appendChild(option);
  }
  clipSelect.addEventListener('change', () => { const was = state.playing; select(clipSelect.value); if (was) play(); });
  playButton.addEventListener('click', () => (state.playing ? pause() : play()));
  timeInput.addEventListener('input', () => { pause(); seek(Number(timeInput.value)); });
  if (animations.length) select(animations[0].name);
  else document.getElementById('timeline').classList.add('hidden');
}

// ---- overlays -----------------------------------------------------------------
function lineSegments(points, color) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
  const material = new THREE.LineBasicMaterial({ color, depthTest: false, transparent: true, opacity: 0.9 });
  const lines = new THREE.LineSegments(geometry, material);
  lines.renderOrder = 2;
  return lines;
}

function buildOverlays(data, parent) {
  const made = {};
  if (data.landmarks) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(data.landmarks.points.flat(), 3));
    const material = new THREE.PointsMaterial({ color: 0xffd23f, size: 8, sizeAttenuation: false, depthTest: false });
    made.landmarks = new THREE.Points(geometry, material);
    made.landmarks.renderOrder = 3;
    state.landmarkNames = data.landmarks.names;
  }
  if (data.muscles && data.muscles.length) {
    const pts = [];
    for (const m of data.muscles) pts.push(...m.origin, ...m.insertion);
    made.muscles = lineSegments(pts, 0xff4d4d);
  }
  if (data.sphincters && data.sphincters.length) {
    const pts = [];
    const steps = 48;
    for (const s of data.sphincters) {
      const c = new THREE.Vector3(...s.center);
      const u = new THREE.Vector3(...s.major_axis).multiplyScalar(s.semi_axes[0]);
      const v = new THREE.Vector3(...s.minor_axis).multiplyScalar(s.semi_axes[1]);
      for (let i = 0; i < steps; i++) {
        for (const j of [i, i + 1]) {
          const t = (2 * Math.PI * j) / steps;
          const p = c.clone().addScaledVector(u, Math.cos(t)).addScaledVector(v, Math.sin(t));
          pts.push(p.x, p.y, p.z);
        }
      }
    }
    made.sphincters = lineSegments(pts, 0x4dd2ff);
  }
  if (data.skull) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(data.skull.vertices, 3));
    geometry.setIndex(data.skull.faces);
    const wire = new THREE.WireframeGeometry(geometry);
    const material = new THREE.LineBasicMaterial({ color: 0x7a9cc6, transparent: true, opacity: 0.45, depthTest: false });
    made.skull = new THREE.LineSegments(wire, material);
    made.skull.renderOrder = 1;
  }
  const box = document.getElementById('overlays');
  for (const [name, object] of Object.entries(made)) {
    object.visible = false;
    parent.add(object);
    state.overlays[name] = object;
    const label = document.createElement('label');
    label.className = 'overlay';
    const input = document.createElement('input');
    input.type = 'checkbox';
    input.dataset.overlay = name;
    input.addEventListener('change', () => { object.visible = input.checked; });
    label.append(input, ` ${name}`);
    box.appendChild(label);
  }
  if (!Object.keys(made).length) box.textContent = 'none in this file';
}

function setOverlay(name, on) {
  const input = document.querySelector(`input[data-overlay="${name}"]`);
  if (!input || !state.overlays[name]) return false;
  input.checked = on;
  state.overlays[name].visible = on;
  return true;
}

// where each named landmark falls on the canvas, CSS pixels from its top-left corner
function landmarkPixels() {
  const out = {};
  const points = state.overlays.landmarks;
  if (!points) return out;
  points.updateMatrixWorld(true);
  const names = state.landmarkNames || [];
  const position = points.geometry.getAttribute('position');
  const w = host.clientWidth, h = host.clientHeight;
  for (let i = 0; i < position.count; i++) {
    const p = new THREE.Vector3().fromBufferAttribute(position, i).applyMatrix4(points.matrixWorld).project(camera);
    out[names[i]] = [(p.x + 1) / 2 * w, (1 - p.y) / 2 * h];
  }
  return out;
}

// ---- camera -------------------------------------------------------------------
// the overlays' file space inside the rig node (fileToNode: identity, or file -> glTF for a skinned glb)
function fileSpace(rigNode) {
  const group = new THREE.Group();
  group.name = 'autorig-overlays';
  const m = rigNode.userData.autorig.fileToNode;
  if (m) {
    group.matrixAutoUpdate = false;
    group.matrix.fromArray(m);
  }
  rigNode.add(group);
  group.updateMatrixWorld(true);
  return group;
}

// the rig's frontal view (file space, in the extras) turned into the scene's space
function frame(object, space) {
  object.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(object);
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  const view = (space && space.parent.userData.autorig.view) || {};
  const dir = new THREE.Vector3(0, 0, 1);
  const up = new THREE.Vector3(0, 1, 0);
  if (view.direction && view.up) {
    dir.set(...view.direction).transformDirection(space.matrixWorld);
    up.set(...view.up).transformDirection(space.matrixWorld);
  }
  const distance = size / (2 * Math.tan((camera.fov * Math.PI) / 360)) * 0.9;
  camera.position.copy(centre).addScaledVector(dir, distance);
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.up.copy(up);
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
  return size;
}

// ---- start ----------------------------------------------------------------------
const clockTime = new THREE.Clock();
function animate() {
  const dt = clockTime.getDelta();
  if (state.mixer && state.playing) { state.mixer.update(dt); showTime(); }
  controls.update();
  renderer.render(scene, camera);
  state.frames += 1;
}

Object.assign(state, { setWeight, weights, play, pause, seek, select, setOverlay, landmarkPixels });

resize();
new GLTFLoader().parse(glbBytes(), '', (gltf) => {
  const root = gltf.scene;
  scene.add(root);
  root.traverse((o) => { if (o.isMesh && o.morphTargetDictionary) state.meshes.push(o); });
  const names = state.meshes.length ? Object.keys(state.meshes[0].morphTargetDictionary) : [];
  state.names = names;
  let rigNode = null;
  root.traverse((o) => { if (!rigNode && o.userData && o.userData.autorig) rigNode = o; });
  root.updateMatrixWorld(true);
  const space = rigNode ? fileSpace(rigNode) : null;
  frame(root, space);
  buildSliders(names);
  buildClips(gltf.animations, root);
  if (space) buildOverlays(rigNode.userData.autorig, space);
  else document.getElementById('overlays').textContent = 'none in this file';
  renderer.setAnimationLoop(animate);
  state.ready = true;
}, (error) => { state.error = String(error); console.error('cannot read the rig:', error); });
