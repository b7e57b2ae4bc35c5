// The replay page of erg.replay: plays the run in the JSON of #erg-replay-data with three.js.
// World frame z up, metres. Errors are recorded in the body's data-errors attribute (the browser test reads it).
(function () {
  'use strict';
  var errors = [];
  function recordError(msg) {
    errors.push(String(msg));
    document.body.dataset.errors = JSON.stringify(errors);
  }
  window.addEventListener('error', function (e) { recordError(e.message); });
  var consoleError = console.error;
  console.error = function () { recordError(Array.prototype.join.call(arguments, ' ')); consoleError.apply(console, arguments); };

  var data = JSON.parse(document.getElementById('erg-replay-data').textContent);
  var n = data.t.length;
  var view = document.getElementById('view');
  var renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0xf4f4f2);
  view.appendChild(renderer.domElement);

  var scene = new THREE.Scene();
  var camera = new THREE.PerspectiveCamera(45, 1, 0.01, 50);
  camera.up.set(0, 0, 1);
  camera.position.set(1.1, -2.9, 1.6);
  var controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.set(0.3, 0.0, 0.55);
  controls.update();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 0.75));
  var sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(2, -1, 3);
  scene.add(sun);
  var grid = new THREE.GridHelper(2.4, 24, 0xbbbbbb, 0xdddddd);
  grid.rotation.x = Math.PI / 2;
  scene.add(grid);

  var Y = new THREE.Vector3(0, 1, 0), Z = new THREE.Vector3(0, 0, 1);
  var v3 = function (a) { return new THREE.Vector3(a[0], a[1], a[2]); };

  // A segment solid (capsule: rounded ends; cylinder: flat caps) placed by setSegment.
  function segmentSolid(radius, capped, material) {
    var g = new THREE.Group();
    g.userData.body = new THREE.Mesh(new THREE.CylinderBufferGeometry(radius, radius, 1, 20), material);
    g.add(g.userData.body);
    if (capped) {
      var ball = new THREE.SphereBufferGeometry(radius, 20, 12);
      g.userData.ends = [new THREE.Mesh(ball, material), new THREE.Mesh(ball, material)];
      g.add(g.userData.ends[0], g.userData.ends[1]);
    }
    return g;
  }
  function setSegment(g, p0, p1) {
    var a = v3(p0), b = v3(p1), d = b.clone().sub(a), len = d.length();
    g.position.copy(a).add(b).multiplyScalar(0.5);
    if (len > 1e-9) g.quaternion.setFromUnitVectors(Y, d.divideScalar(len));
    g.userData.body.scale.y = Math.max(len, 1e-6);
    if (g.userData.ends) {
      g.userData.ends[0].position.set(0, -len / 2, 0);
      g.userData.ends[1].position.set(0, len / 2, 0);
    }
  }
  function setPose(obj, pose) {  // pose: a 4×4, row-major rows
    var m = new THREE.Matrix4();
    m.set.apply(m, [].concat(pose[0], pose[1], pose[2], pose[3]));
    m.decompose(obj.position, obj.quaternion, obj.scale);
  }
  // A robot shape or obstacle; place(obj, params) moves it to new parameters.
  function makeShape(s, material) {
    var obj;
    if (s.kind === 'sphere') {
      obj = new THREE.Mesh(new THREE.SphereBufferGeometry(s.radius, 24, 16), material);
    } else if (s.kind === 'capsule' || s.kind === 'cylinder') {
      obj = segmentSolid(s.radius, s.kind === 'capsule', material);
    } else if (s.kind === 'box') {
      var h = s.half_extents;
      obj = new THREE.Mesh(new THREE.BoxBufferGeometry(2 * h[0], 2 * h[1], 2 * h[2]), material);
    } else if (s.kind === 'wall') {
      obj = new THREE.Mesh(new THREE.PlaneBufferGeometry(2.4, 2.4), material);
    } else {
      throw new Error('unknown shape kind ' + s.kind);
    }
    place(obj, s);
    return obj;
  }
  function place(obj, s) {
    if (s.kind === 'sphere') obj.position.copy(v3(s.center));
    else if (s.kind === 'capsule' || s.kind === 'cylinder') setSegment(obj, s.p0, s.p1);
    else if (s.kind === 'box') setPose(obj, s.pose);
    else if (s.kind === 'wall') {
      var nrm = v3(s.normal).normalize();
      obj.quaternion.setFromUnitVectors(Z, nrm);
      obj.position.copy(nrm.multiplyScalar(s.offset));
    }
  }

  // The arm at q and its ghost at q_v: one group per link frame, posed every frame.
  function makeArm(material) {
    var groups = data.links.map(function () {
      var g = new THREE.Group();
      g.matrixAutoUpdate = false;
      scene.add(g);
      return g;
    });
    data.shapes.forEach(function (s) { groups[s.link].add(makeShape(s, material)); });
    return groups;
  }
  function poseArm(groups, poses) {
    groups.forEach(function (g, i) {
      var p = poses[i];
      g.matrix.set(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], 0, 0, 0, 1);
      g.matrixWorldNeedsUpdate = true;
    });
  }
  var arm = makeArm(new THREE.MeshLambertMaterial({ color: 0x4a78c2 }));
  // The ghost is pushed back in depth: where q_v = q the arm hides it instead of flickering through it.
  var ghost = makeArm(new THREE.MeshLambertMaterial({ color: 0x9fd0ff, transparent: true, opacity: 0.35, depthWrite: false,
    polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 }));

  var materials = {
    obstacles: new THREE.MeshLambertMaterial({ color: 0x888888, transparent: true, opacity: 0.7 }),
    humans: new THREE.MeshLambertMaterial({ color: 0xe0a060 }),
    wall: new THREE.MeshBasicMaterial({ color: 0x999999, transparent: true, opacity: 0.1, side: THREE.DoubleSide, depthWrite: false })
  };
  var movers = {};
  data.obstacles.forEach(function (o) {
    var obj = makeShape(o, o.kind === 'wall' ? materials.wall : (materials[o.group] || materials.obstacles));
    scene.add(obj);
    if (o.moving) movers[o.id] = obj;
  });

  // The end-effector path (all of it) and where the end effector is now.
  var path = new THREE.BufferGeometry();
  path.setAttribute('position', new THREE.Float32BufferAttribute([].concat.apply([], data.ee), 3));
  scene.add(new THREE.Line(path, new THREE.LineBasicMaterial({ color: 0xa040a0 })));
  var ee = new THREE.Mesh(new THREE.SphereBufferGeometry(0.018, 16, 12),
    new THREE.MeshBasicMaterial({ color: 0xff00ff, depthTest: false, transparent: true }));
  ee.renderOrder = 10;  // transparent too: drawn after the translucent walls and ghost, on top
  scene.add(ee);

  var closestMaterial = new THREE.MeshBasicMaterial({ color: 0xff0000 });
  var closest = segmentSolid(0.004, true, closestMaterial);
  scene.add(closest);

  var hud = document.getElementById('hud');
  var slider = document.getElementById('slider');
  var playButton = document.getElementById('play');
  var speed = document.getElementById('speed');
  slider.max = String(n - 1);

  function fmt(x, unit, digits) { return x === null ? '—' : x.toFixed(digits) + ' ' + unit; }
  var frame = 0;
  function showFrame(k) {
    frame = Math.max(0, Math.min(n - 1, k | 0));
    poseArm(arm, data.poses[frame]);
    poseArm(ghost, data.ghost_poses[frame]);
    data.moving_ids.forEach(function (id, i) { place(movers[id], data.moving[frame][i]); });
    ee.position.copy(v3(data.ee[frame]));
    var c = data.closest[frame];
    closest.visible = c !== null;
    if (c !== null) {
      setSegment(closest, c.a, c.b);
      // red at contact, green from 0.3 m on
      closestMaterial.color.setHSL(0.33 * Math.max(0, Math.min(1, c.distance / 0.3)), 1, 0.45);
    }
    slider.value = String(frame);
    hud.textContent =
      data.scenario + '   frame ' + frame + '/' + (n - 1) + '\n' +
      't      ' + data.t[frame].toFixed(3) + ' s\n' +
      'Δ      ' + fmt(data.delta[frame], 'rad/s', 4) + '\n' +
      'limit  ' + data.limiting[frame] + '\n' +
      'd_obst ' + fmt(data.min_obstacle_distance[frame], 'm', 4) + '\n' +
      'd_hum  ' + fmt(data.min_human_distance[frame], 'm', 4) + '\n' +
      'd_self ' + fmt(data.min_self_distance[frame], 'm', 4) +
      (c === null ? '' : '\nclosest ' + c.distance.toFixed(4) + ' m');
    render();
  }
  function render() {
    var w = view.clientWidth, h = view.clientHeight;
    if (renderer.domElement.width !== Math.floor(w * renderer.getPixelRatio()) ||
        renderer.domElement.height !== Math.floor(h * renderer.getPixelRatio())) {
      renderer.setSize(w, h);
      camera.aspect = w / Math.max(h, 1);
      camera.updateProjectionMatrix();
    }
    renderer.render(scene, camera);
    // Where the end effector is on screen (CSS pixels of the page), for the browser test.
    var p = ee.position.clone().project(camera);
    document.body.dataset.frame = String(frame);
    document.body.dataset.eeX = ((p.x + 1) / 2 * w).toFixed(1);
    document.body.dataset.eeY = ((1 - p.y) / 2 * h).toFixed(1);
  }

  // Playback in simulated time, at the chosen speed.
  var playing = false, simTime = 0, last = null;
  function frameAt(t) {
    var lo = 0, hi = n - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (data.t[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function setPlaying(on) {
    playing = on;
    playButton.textContent = on ? 'Pause' : 'Play';
    last = null;
    if (on && frame === n - 1) simTime = data.t[0]; else simTime = data.t[frame];
  }
  function tick(now) {
    if (playing) {
      if (last !== null) simTime += (now - last) / 1000 * parseFloat(speed.value);
      last = now;
      if (simTime >= data.t[n - 1]) { showFrame(n - 1); setPlaying(false); }
      else showFrame(frameAt(simTime));
    }
    requestAnimationFrame(tick);
  }
  playButton.addEventListener('click', function () { setPlaying(!playing); });
  slider.addEventListener('input', function () { setPlaying(false); showFrame(parseInt(slider.value, 10)); });
  document.addEventListener('keydown', function (e) {
    if (e.key === ' ') { setPlaying(!playing); e.preventDefault(); }
  });
  controls.addEventListener('change', render);
  window.addEventListener('resize', render);

  // #t=1.5 opens paused at that time, #frame=12 at that frame.
  var hash = /^#(t|frame)=([0-9.]+)$/.exec(window.location.hash);
  showFrame(hash === null ? 0 : hash[1] === 't' ? frameAt(parseFloat(hash[2])) : parseInt(hash[2], 10));
  window.ergReplay = { data: data, camera: camera, showFrame: showFrame, play: setPlaying };
  document.body.dataset.status = 'ready';
  requestAnimationFrame(tick);
})();
