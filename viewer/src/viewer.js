// The page of `waymark view`: the scene, the animated body of each sample, the planned path
// and milestones, and the frames that penetrate the scene. Its data is the JSON in
// <script id="waymark-data">, written by the CLI (see docs/user-guide.md, "waymark view").
// The page reports its state on <body>: data-status="ok" once the first frame is drawn,
// data-errors with any script error, so a headless browser can check it.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

const errors = [];
function recordError(message) {
  errors.push(String(message));
  document.body.dataset.errors = errors.join(' | ');
  const box = document.getElementById('errors');
  if (box) {
    box.textContent = errors.join('\n');
    box.hidden = false;
  }
}
window.addEventListener('error', (e) => recordError(e.message));
// three.js reports shader and WebGL problems with console.error: those count too.
const consoleError = console.error.bind(console);
console.error = (...args) => {
  recordError(args.map(String).join(' '));
  consoleError(...args);
};
window.addEventListener('unhandledrejection', (e) => recordError(e.reason));

const BACKGROUND = 0x1d2129;
const SAMPLE_COLOURS = [0x4c9be8, 0xe8a24c, 0x63c78a, 0xc77dd6, 0xd6d05e, 0x5ed6d0];
const PENETRATING = 0xff3030;

function readData() {
  const node = document.getElementById('waymark-data');
  if (!node) throw new Error('the page has no waymark-data block');
  return JSON.parse(node.textContent);
}

// Options from the address: #sample=1&frame=200&paused
function hashOptions() {
  const out = {};
  for (const part of window.location.hash.replace(/^#/, '').split('&')) {
    if (!part) continue;
    const [k, v] = part.split('=');
    out[k] = v === undefined ? true : v;
  }
  return out;
}

function sceneMeshes(data) {
  const group = new THREE.Group();
  const materials = [];
  for (const ob of data.scene.objects) {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(ob.positions, 3));
    geo.setIndex(ob.indices);
    geo.computeVertexNormals();
    const mat = new THREE.MeshStandardMaterial({
      color: ob.target ? 0xc8a26a : 0x9aa3ad,
      roughness: 0.85,
      metalness: 0.0,
      flatShading: true,
      side: THREE.DoubleSide,
    });
    materials.push(mat);
    const mesh = new THREE.Mesh(geo, mat);
    mesh.name = ob.name;
    group.add(mesh);
  }
  return { group, materials };
}

function polyline(points2, y, colour) {
  const pts = points2.map((p) => new THREE.Vector3(p[0], y, p[1]));
  const geo = new THREE.BufferGeometry().setFromPoints(pts);
  return new THREE.Line(geo, new THREE.LineBasicMaterial({ color: colour }));
}

function marker(position, colour, radius) {
  const m = new THREE.Mesh(new THREE.SphereGeometry(radius, 16, 12), new THREE.MeshBasicMaterial({ color: colour }));
  m.position.set(position[0], position[1], position[2]);
  return m;
}

// A body of capsules (a cylinder per bone, a sphere per joint) or a line skeleton.
class Body {
  constructor(parents, colour) {
    this.parents = parents;
    this.group = new THREE.Group();
    this.material = new THREE.MeshStandardMaterial({ color: colour, roughness: 0.6 });
    this.baseColour = new THREE.Color(colour);
    const joints = parents.length;
    this.spheres = [];
    this.bones = [];
    const sphere = new THREE.SphereGeometry(1, 12, 8);
    const cylinder = new THREE.CylinderGeometry(1, 1, 1, 12, 1, true);
    for (let j = 0; j < joints; ++j) {
      const radius = j === 15 ? 0.1 : j >= 16 ? 0.045 : 0.06; // head, arms, trunk and legs
      const s = new THREE.Mesh(sphere, this.material);
      s.scale.setScalar(radius);
      this.spheres.push(s);
      this.group.add(s);
      if (parents[j] >= 0) {
        const c = new THREE.Mesh(cylinder, this.material);
        c.userData.radius = radius;
        this.bones.push({ joint: j, mesh: c });
        this.group.add(c);
      }
    }
    const lineGeo = new THREE.BufferGeometry();
    lineGeo.setAttribute('position', new THREE.Float32BufferAttribute(new Float32Array(this.bones.length * 6), 3));
    this.lines = new THREE.LineSegments(lineGeo, new THREE.LineBasicMaterial({ color: colour }));
    this.group.add(this.lines);
    this.setMode('capsules');
  }

  setMode(mode) {
    const capsules = mode === 'capsules';
    for (const s of this.spheres) s.visible = capsules;
    for (const b of this.bones) b.mesh.visible = capsules;
    this.lines.visible = !capsules;
  }

  // joints: flat millimetres of every frame; frame: index.
  pose(joints, frame, penetrating) {
    const n = this.parents.length;
    const at = (j) => {
      const k = (frame * n + j) * 3;
      return new THREE.Vector3(joints[k] / 1000, joints[k + 1] / 1000, joints[k + 2] / 1000);
    };
    const p = [];
    for (let j = 0; j < n; ++j) {
      p.push(at(j));
      this.spheres[j].position.copy(p[j]);
    }
    const up = new THREE.Vector3(0, 1, 0);
    const line = this.lines.geometry.attributes.position;
    this.bones.forEach((b, i) => {
      const a = p[b.joint];
      const c = p[this.parents[b.joint]];
      const d = new THREE.Vector3().subVectors(a, c);
      const len = Math.max(d.length(), 1e-6);
      b.mesh.position.addVectors(a, c).multiplyScalar(0.5);
      b.mesh.quaternion.setFromUnitVectors(up, d.divideScalar(len));
      b.mesh.scale.set(b.mesh.userData.radius, len, b.mesh.userData.radius);
      line.setXYZ(2 * i, a.x, a.y, a.z);
      line.setXYZ(2 * i + 1, c.x, c.y, c.z);
    });
    line.needsUpdate = true;
    const colour = penetrating ? new THREE.Color(PENETRATING) : this.baseColour;
    this.material.color.copy(colour);
    this.lines.material.color.copy(colour);
  }
}

function drawTimeline(canvas, sample, frame) {
  const ctx = canvas.getContext('2d');
  const w = (canvas.width = canvas.clientWidth * window.devicePixelRatio);
  const h = (canvas.height = canvas.clientHeight * window.devicePixelRatio);
  ctx.fillStyle = '#2a2f3a';
  ctx.fillRect(0, 0, w, h);
  const n = sample.frames;
  const actionColour = { idle: '#56606e', walk: '#3c6e9e', run: '#3c6e9e', sit: '#9e7b3c', lie: '#7b3c9e' };
  for (let f = 0; f < n; ++f) {
    const x0 = Math.floor((f / n) * w);
    const x1 = Math.max(x0 + 1, Math.floor(((f + 1) / n) * w));
    ctx.fillStyle = actionColour[sample.actions[f]] || '#56606e';
    ctx.fillRect(x0, h * 0.55, x1 - x0, h * 0.45);
    if (sample.penetration[f] > 0) {
      ctx.fillStyle = '#ff3030';
      const k = Math.min(1, sample.penetration[f] / 0.05);
      ctx.fillRect(x0, h * 0.5 * (1 - k), x1 - x0, h * 0.5 * k + 1);
    }
  }
  // A chain of interactions: each task's frames as a band along the top, labelled.
  const tasks = sample.tasks || [];
  if (tasks.length > 1) {
    const taskColours = ['#e0c060', '#60c0e0', '#c080e0', '#80e080', '#e08060'];
    ctx.font = `${Math.round(h * 0.38)}px sans-serif`;
    ctx.textBaseline = 'top';
    tasks.forEach((t, i) => {
      const x0 = Math.floor((t.first / n) * w), x1 = Math.floor(((t.last + 1) / n) * w);
      ctx.fillStyle = taskColours[i % taskColours.length];
      ctx.fillRect(x0, 0, Math.max(1, x1 - x0 - 1), h * 0.12);
      ctx.fillText(`${t.task === 'start' ? 'start' : Number(t.task) + 1}: ${t.action} ${t.object}`, x0 + 3, h * 0.14);
    });
  }
  ctx.fillStyle = '#ffffff';
  ctx.fillRect(Math.floor((frame / Math.max(1, n - 1)) * (w - 2)), 0, 2, h);
}

// The task a frame belongs to (a chain's timeline), or null.
function taskAt(sample, frame) {
  for (const t of sample.tasks || []) if (frame >= t.first && frame <= t.last) return t;
  return null;
}

function main() {
  const data = readData();
  const opts = hashOptions();
  document.title = data.title;
  document.getElementById('title').textContent = data.title;

  const viewport = document.getElementById('viewport');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setClearColor(BACKGROUND);
  viewport.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404850, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(3, 6, 2);
  scene.add(sun);

  const { group: meshes, materials } = sceneMeshes(data);
  scene.add(meshes);

  // Floor: a grid over the scene's box, 0.5 m cells.
  const box = data.scene.bounds;
  const size = Math.max(box.max[0] - box.min[0], box.max[1] - box.min[1]) + 2;
  const grid = new THREE.GridHelper(Math.ceil(size), Math.ceil(size) * 2, 0x59606c, 0x3a404a);
  grid.position.set((box.min[0] + box.max[0]) / 2, data.scene.floor, (box.min[1] + box.max[1]) / 2);
  scene.add(grid);

  // Plan of each sample (samples may approach different anchors): path per leg, guide
  // milestones, start / target / end.
  const y = data.scene.floor + 0.01;
  const legColours = [0x4c9be8, 0x63c78a];
  const planGroups = data.samples.map((smp) => {
    const g = new THREE.Group();
    smp.plan.legs.forEach((leg) => {
      const colour = legColours[leg.name === 'approach' ? 0 : 1];
      g.add(polyline(leg.path, y, colour));
      for (const m of leg.milestones) g.add(marker([m[0], y, m[1]], colour, 0.04));
    });
    g.add(marker([smp.plan.start[0], y, smp.plan.start[1]], 0x2ca02c, 0.08));
    for (const a of smp.plan.anchors) g.add(marker(a, 0xd62728, 0.08));
    if (smp.plan.end) g.add(marker([smp.plan.end[0], y, smp.plan.end[1]], 0x9467bd, 0.08));
    scene.add(g);
    return g;
  });
  let showPlan = true;

  const camera = new THREE.PerspectiveCamera(45, 1, 0.05, 200);
  const centre = new THREE.Vector3((box.min[0] + box.max[0]) / 2, data.scene.floor, (box.min[1] + box.max[1]) / 2);
  camera.position.set(centre.x + size * 0.35, data.scene.floor + size * 0.75, centre.z + size * 0.75);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.update();

  // Samples: a body each (only the chosen one shown) and its generated milestones.
  const samples = data.samples;
  const bodies = samples.map((s, i) => new Body(data.parents, SAMPLE_COLOURS[i % SAMPLE_COLOURS.length]));
  const sampleMarks = samples.map((s, i) => {
    const g = new THREE.Group();
    for (const m of s.milestones) g.add(marker([m[0], y + 0.01, m[1]], SAMPLE_COLOURS[i % SAMPLE_COLOURS.length], 0.03));
    g.add(polyline(s.trajectory, y + 0.005, SAMPLE_COLOURS[i % SAMPLE_COLOURS.length]));
    return g;
  });
  bodies.forEach((b) => scene.add(b.group));
  sampleMarks.forEach((g) => scene.add(g));

  const select = document.getElementById('sample');
  samples.forEach((s, i) => {
    const o = document.createElement('option');
    o.value = String(i);
    o.textContent = `${s.name} (${s.frames} frames, ${s.pct_penetrating.toFixed(1)} % penetrating${
      s.success ? '' : ', not successful'
    })`;
    select.appendChild(o);
  });
  const slider = document.getElementById('frame');
  const playButton = document.getElementById('play');
  const info = document.getElementById('info');
  const timeline = document.getElementById('timeline');

  let current = Math.min(Number(opts.sample || 0), samples.length - 1);
  let frame = Number(opts.frame || 0);
  let playing = !opts.paused;
  let last = performance.now();
  let accum = 0;

  function show(index) {
    current = index;
    select.value = String(index);
    bodies.forEach((b, i) => (b.group.visible = i === index));
    sampleMarks.forEach((g, i) => (g.visible = i === index && showPlan));
    planGroups.forEach((g, i) => (g.visible = i === index && showPlan));
    slider.max = String(samples[index].frames - 1);
    frame = Math.min(frame, samples[index].frames - 1);
  }

  function update() {
    const s = samples[current];
    const pen = s.penetration[frame];
    bodies[current].pose(s.joints, frame, pen > 0);
    const hit = new Set(s.hits[frame] || []);
    materials.forEach((m, i) => m.emissive.setHex(hit.has(i) ? 0x661010 : 0x000000));
    slider.value = String(frame);
    const names = [...hit].map((i) => data.scene.objects[i].name).join(', ');
    info.textContent =
      `frame ${frame} / ${s.frames - 1}  ·  ${(frame / s.fps).toFixed(2)} s  ·  ${s.actions[frame]}  ·  ` +
      ((s.tasks || []).length > 1 && taskAt(s, frame)
        ? `task ${taskAt(s, frame).task === 'start' ? 'start' : Number(taskAt(s, frame).task) + 1} (${taskAt(s, frame).action} on ${taskAt(s, frame).object})  ·  `
        : '') +
      (pen > 0 ? `penetrating ${(100 * pen).toFixed(2)} % of the body, ${s.depth_cm[frame].toFixed(1)} cm deep (${names})` : 'no penetration');
    drawTimeline(timeline, s, frame);
  }

  select.addEventListener('change', () => {
    show(Number(select.value));
    update();
  });
  slider.addEventListener('input', () => {
    frame = Number(slider.value);
    update();
  });
  const setPlaying = (p) => {
    playing = p;
    playButton.textContent = playing ? 'Pause' : 'Play';
  };
  playButton.addEventListener('click', () => setPlaying(!playing));
  document.getElementById('body-mode').addEventListener('change', (e) => bodies.forEach((b) => b.setMode(e.target.value)));
  document.getElementById('show-plan').addEventListener('change', (e) => {
    showPlan = e.target.checked;
    show(current);
  });
  document.getElementById('next-pen').addEventListener('click', () => {
    const s = samples[current];
    for (let k = 1; k <= s.frames; ++k) {
      const f = (frame + k) % s.frames;
      if (s.penetration[f] > 0) {
        frame = f;
        setPlaying(false);
        update();
        return;
      }
    }
  });
  timeline.addEventListener('click', (e) => {
    const r = timeline.getBoundingClientRect();
    frame = Math.round(((e.clientX - r.left) / r.width) * (samples[current].frames - 1));
    update();
  });
  window.addEventListener('keydown', (e) => {
    if (e.code === 'Space') {
      setPlaying(!playing);
      e.preventDefault();
    } else if (e.code === 'ArrowRight' || e.code === 'ArrowLeft') {
      setPlaying(false);
      frame = Math.min(samples[current].frames - 1, Math.max(0, frame + (e.code === 'ArrowRight' ? 1 : -1)));
      update();
    }
  });

  function resize() {
    const w = viewport.clientWidth;
    const h = viewport.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
  }
  window.addEventListener('resize', resize);
  resize();
  show(current);
  setPlaying(playing);
  update();

  function tick(now) {
    const s = samples[current];
    if (playing) {
      accum += (now - last) / 1000;
      const step = 1 / s.fps;
      if (accum >= step) {
        frame = (frame + Math.floor(accum / step)) % s.frames;
        accum %= step;
        update();
      }
    }
    last = now;
    controls.update();
    renderer.render(scene, camera);
    if (!document.body.dataset.status) document.body.dataset.status = errors.length ? 'error' : 'ok';
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
}

try {
  main();
} catch (e) {
  recordError(e && e.stack ? e.stack : e);
  document.body.dataset.status = 'error';
}
