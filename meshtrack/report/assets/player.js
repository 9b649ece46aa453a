// The report's 3D player (meshtrack/report/player.py writes the data; README "report").
// Classic script: THREE (player/three.js) and MESHTRACK_PLAYER (player/data.js) are globals,
// so the page works from file:// and from a copied folder.
(function () {
  'use strict';
  const D = window.MESHTRACK_PLAYER;
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(window.location.search);
  const MESH_RGB = [205 / 255, 212 / 255, 228 / 255];
  const CLEAR = 0x1c1c20;
  // viridis, 5 stops
  const RAMP = [[0.267, 0.005, 0.329], [0.231, 0.322, 0.545], [0.129, 0.569, 0.549],
                [0.369, 0.788, 0.384], [0.993, 0.906, 0.144]];

  function decode(b64, Type) {
    const s = atob(b64);
    const bytes = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
    return new Type(bytes.buffer);
  }

  function ramp(x, out, o) {
    const t = Math.min(Math.max(x, 0), 1) * (RAMP.length - 1);
    const k = Math.min(Math.floor(t), RAMP.length - 2), f = t - k;
    for (let c = 0; c < 3; c++) out[o + c] = RAMP[k][c] * (1 - f) + RAMP[k + 1][c] * f;
  }

  const V = D.vertices, F = D.frames;
  const q = decode(D.positions, Uint16Array);
  const err = D.error ? decode(D.error, Uint8Array) : null;
  const lo = D.box_lo, sc = D.box_scale;
  const pos = new Float32Array(V * 3), col = new Float32Array(V * 3);
  const geom = new THREE.BufferGeometry();
  geom.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  geom.setAttribute('color', new THREE.BufferAttribute(col, 3));
  geom.setIndex(new THREE.BufferAttribute(decode(D.indices, Uint32Array), 1));
  const mat = new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide });
  const mesh = new THREE.Mesh(geom, mat);
  mesh.frustumCulled = false;

  const canvas = $('mt-canvas'), view = $('mt-view'), bg = $('mt-bg');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, alpha: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.add(mesh);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444450, 0.9));
  const head = new THREE.DirectionalLight(0xffffff, 1.5);

  const up = new THREE.Vector3().fromArray(D.up), center = new THREE.Vector3().fromArray(D.center);
  const free = new THREE.PerspectiveCamera(40, 1.5, D.radius * 0.01, D.radius * 100);
  free.up.copy(up);
  {
    // start beside the first capture camera, looking at the subject
    const c0 = D.cameras.length ? new THREE.Vector3().setFromMatrixPosition(
      new THREE.Matrix4().fromArray(D.cameras[0].matrix_world)) : center.clone().add(new THREE.Vector3(0, -1, 0));
    const dir = c0.sub(center).normalize();
    free.position.copy(center).addScaledVector(dir, D.radius * 4.0);
  }
  const controls = new THREE.OrbitControls(free, canvas);
  controls.target.copy(center);
  controls.update();
  const capture = D.cameras.map((c) => {
    const cam = new THREE.PerspectiveCamera();
    new THREE.Matrix4().fromArray(c.matrix_world).decompose(cam.position, cam.quaternion, cam.scale);
    cam.projectionMatrix.fromArray(c.projection);
    cam.projectionMatrixInverse.copy(cam.projectionMatrix).invert();
    cam.updateMatrixWorld(true);
    return cam;
  });

  const state = { frame: 0, camera: -1, color: 'shaded', bg: true, playing: false };
  let widthParam = parseInt(params.get('width') || '0', 10);

  function frameLabel(i) {
    const parts = [`frame ${D.frame_index[i]} / ${D.total_frames - 1}`];
    if (D.eov_pct) parts.push(`E_ov ${D.eov_pct[i] === null ? 'n/a' : D.eov_pct[i].toFixed(2) + ' %'}`);
    if (D.error_mean_mm) parts.push(`mean vertex error ${D.error_mean_mm[i] === null ? 'n/a' :
      D.error_mean_mm[i].toFixed(2) + ' mm'}`);
    return parts.join(' \u00b7 ');
  }

  function updateColors() {
    const i = state.frame;
    if (state.color === 'error' && err) {
      for (let k = 0; k < V; k++) ramp(err[i * V + k] / 255, col, 3 * k);
      $('mt-legend').innerHTML = `0 mm<span></span>${D.error_max_mm.toFixed(1)} mm`;
    } else if (state.color === 'displacement') {
      const m = D.displacement_max_m || 1;
      for (let k = 0; k < V; k++) {
        const a = 3 * (i * V + k), b = 3 * k;
        const dx = (q[a] - q[b]) * sc[0], dy = (q[a + 1] - q[b + 1]) * sc[1], dz = (q[a + 2] - q[b + 2]) * sc[2];
        ramp(Math.sqrt(dx * dx + dy * dy + dz * dz) / m, col, 3 * k);
      }
      $('mt-legend').innerHTML = `0 mm<span></span>${(1000 * m).toFixed(1)} mm`;
    } else {
      for (let k = 0; k < V; k++) col.set(MESH_RGB, 3 * k);
      $('mt-legend').innerHTML = '';
    }
    const span = $('mt-legend').querySelector('span');
    if (span) span.style.background = 'linear-gradient(to right,' + RAMP.map((c) =>
      `rgb(${c.map((x) => Math.round(255 * x)).join(',')})`).join(',') + ')';
    geom.attributes.color.needsUpdate = true;
  }

  function setPositions() {
    const o = state.frame * V * 3;
    for (let k = 0; k < V * 3; k += 3) {
      pos[k] = lo[0] + q[o + k] * sc[0];
      pos[k + 1] = lo[1] + q[o + k + 1] * sc[1];
      pos[k + 2] = lo[2] + q[o + k + 2] * sc[2];
    }
    geom.attributes.position.needsUpdate = true;
    geom.computeVertexNormals();
    geom.computeBoundingSphere();
  }

  function layout() {
    const w = widthParam || Math.min(960, view.parentElement.clientWidth || 960);
    const c = state.camera >= 0 ? D.cameras[state.camera] : null;
    const h = c ? Math.round(w * c.height / c.width) : Math.round(w * 0.62);
    renderer.setSize(w, h);
    view.style.width = w + 'px';
    view.style.height = h + 'px';
    free.aspect = w / h;
    free.updateProjectionMatrix();
  }

  function background() {
    const c = state.camera >= 0 ? D.cameras[state.camera] : null;
    if (!c || !c.frames || !state.bg) {
      bg.style.display = 'none';
      renderer.setClearColor(CLEAR, 1);
      return Promise.resolve();
    }
    renderer.setClearColor(CLEAR, 0);
    bg.style.display = 'block';
    bg.src = c.frames + String(state.frame).padStart(6, '0') + '.jpg';
    return bg.decode().catch(() => console.warn('player: no frame ' + bg.src));
  }

  function render() {
    const cam = state.camera >= 0 ? capture[state.camera] : free;
    head.position.copy(cam.position);
    head.target.position.copy(center);
    scene.add(head, head.target);
    renderer.render(scene, cam);
  }

  function show() {
    $('mt-slider').value = String(state.frame);
    $('mt-label').textContent = frameLabel(state.frame);
    setPositions();
    updateColors();
    return background().then(render);
  }

  function setFrame(i) {
    state.frame = Math.min(Math.max(0, i | 0), F - 1);
    return show();
  }

  function setCamera(name) {
    state.camera = D.cameras.findIndex((c) => c.name === name);
    controls.enabled = state.camera < 0;
    document.querySelectorAll('.mt-cam').forEach((b) =>
      b.classList.toggle('on', (b.dataset.camera || '') === (state.camera >= 0 ? name : '')));
    layout();
    return show();
  }

  // controls
  const slider = $('mt-slider');
  slider.max = String(F - 1);
  slider.addEventListener('input', () => { state.playing = false; $('mt-play').textContent = 'play';
    setFrame(parseInt(slider.value, 10)); });
  let last = null, acc = 0;
  function tick(t) {
    if (!state.playing) return;
    if (last !== null) acc += (t - last) / 1000 * D.fps;
    last = t;
    if (acc >= 1) {
      const n = Math.floor(acc);
      acc -= n;
      setFrame((state.frame + n) % F);
    }
    requestAnimationFrame(tick);
  }
  $('mt-play').addEventListener('click', () => {
    state.playing = !state.playing;
    $('mt-play').textContent = state.playing ? 'pause' : 'play';
    last = null; acc = 0;
    if (state.playing) requestAnimationFrame(tick);
  });
  const cams = $('mt-cams');
  D.cameras.forEach((c) => {
    const b = document.createElement('button');
    b.type = 'button'; b.className = 'mt-cam'; b.dataset.camera = c.name; b.textContent = c.name;
    cams.appendChild(b);
  });
  cams.addEventListener('click', (e) => {
    const b = e.target.closest('button');
    if (b) setCamera(b.dataset.camera);
  });
  $('mt-color').addEventListener('change', (e) => { state.color = e.target.value; show(); });
  $('mt-bgbox').addEventListener('change', (e) => { state.bg = e.target.checked; show(); });
  $('mt-opacity').addEventListener('input', (e) => {
    mat.opacity = parseFloat(e.target.value);
    mat.transparent = mat.opacity < 1;
    mat.depthWrite = !mat.transparent;
    mat.needsUpdate = true;
    render();
  });
  controls.addEventListener('change', () => { if (state.camera < 0) render(); });
  window.addEventListener('resize', () => { if (!widthParam) { layout(); render(); } });

  // the state the URL asks for (frame, camera, color, bg, width)
  const color = params.get('color');
  if (color === 'error' && err) state.color = 'error';
  else if (color === 'displacement') state.color = 'displacement';
  $('mt-color').value = state.color;
  state.bg = params.get('bg') !== '0';
  $('mt-bgbox').checked = state.bg;
  state.frame = Math.min(Math.max(0, parseInt(params.get('frame') || '0', 10) || 0), F - 1);
  const wanted = params.get('camera') || '';
  if (wanted && !D.cameras.some((c) => c.name === wanted)) console.warn('player: no camera ' + wanted);
  window.meshtrackPlayer = { setFrame, setCamera, state, ready: false };
  setCamera(wanted).then(() => {
    window.meshtrackPlayer.ready = true;
    document.documentElement.dataset.player = 'ready';
  });
})();
