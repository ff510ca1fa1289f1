// The 3D world of the driver view (three.js): road, centre line, obstacles, roadside speed cues,
// the bonnet with its hook, and the camera at the driver's eye. Geometry comes from the server's
// scene description (services/display/scene.py); the camera follows the rule of
// services/display/camera.py (the tests project points with it and look for them in screenshots).
//
// Frames: the track's ENU (x east, y north, z up) maps to three.js as (x, z, -y). The vehicle
// object carries the pose (Euler YXZ: yaw - pi/2, -pitch, -roll); the camera is its child, tilted
// down; the bonnet and hook are fixed to the vehicle.
import * as THREE from "three";
import { mergeGeometries } from "/vendor/three-addons/utils/BufferGeometryUtils.js";

// The two looks of the reference testbed (spec section 1).
export const THEMES = {
  road: {
    // Simulink 3D Animation: grey road, dashed white centre line, green cylinders, trees
    sky: 0xa8c6e6, ground: 0x5b8a3c, road: 0x6b6b6b, line: 0xffffff,
    obstacle: 0x16d416, hit: 0xff2020,
    trunk: 0x6b4a2b, crown: [0x2c5a2e, 0x35613a, 0x28502a],
    bonnet: 0x4b5a32, hook: 0xffcc00,
  },
  offroad: {
    // Unreal Engine 4: sand road, green dots on the centre line, red barrels, grass and rocks
    sky: 0xc9d9e6, ground: 0xa3895a, road: 0xd9bf8c, line: 0x19d419,
    obstacle: 0xcc1a14, band: 0x3a1a10, hit: 0xffa020,
    rock: [0x7c7a76, 0x8a857c, 0x6a6863], grass: [0x5f9a2c, 0x6fa834, 0x4f8a26],
    bonnet: 0x8c7a52, hook: 0xffcc00,
  },
};

const UP = new THREE.Vector3(0, 1, 0);

function v3(x, y, z) { return new THREE.Vector3(x, z, -y); } // ENU -> three.js

// Lighting is baked into vertex colours once (the sun does not move, the scenery does not
// either): unlit materials cost a CPU renderer (SwiftShader) a fraction of per-pixel lighting,
// and the large flat surfaces (ground, road) are evenly lit anyway.
const SUN = new THREE.Vector3(0.4, 1.0, 0.3).normalize();
const AMBIENT = 0.5, DIFFUSE = 0.6;

function bake(geometry, flat = true) {
  const g = flat && geometry.index ? geometry.toNonIndexed() : geometry;
  if (flat) g.computeVertexNormals();
  const n = g.attributes.normal, c = new Float32Array(n.count * 3);
  for (let i = 0; i < n.count; i++) {
    const d = n.getX(i) * SUN.x + n.getY(i) * SUN.y + n.getZ(i) * SUN.z;
    c.fill(Math.min(1, AMBIENT + DIFFUSE * Math.max(0, d)), 3 * i, 3 * i + 3);
  }
  g.setAttribute("color", new THREE.BufferAttribute(c, 3));
  return g;
}

function shaded(color) { return new THREE.MeshBasicMaterial({ color, vertexColors: true }); }
function flat(color) { return new THREE.MeshBasicMaterial({ color }); }

// A ribbon along a polyline of [x, y, heading] samples, from left offset a to left offset b.
function ribbon(samples, a, b, height) {
  const pos = new Float32Array(samples.length * 6);
  samples.forEach(([x, y, psi], i) => {
    const s = Math.sin(psi), c = Math.cos(psi);
    pos.set([x - a * s, height, -(y + a * c), x - b * s, height, -(y + b * c)], i * 6);
  });
  const idx = [];
  for (let i = 0; i + 1 < samples.length; i++) {
    const p = 2 * i;
    idx.push(p, p + 1, p + 2, p + 1, p + 3, p + 2);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  g.setIndex(idx);
  g.computeVertexNormals();
  return g;
}

// The centre line with 150 m of straight road beyond each end (the start and finish straights
// go on: the road does not stop at the edge of the world).
function extended(centre) {
  const ext = (p, sign) => {
    const [x, y, psi] = p, out = [];
    for (let d = 10; d <= 150; d += 10) {
      out.push([x + sign * d * Math.cos(psi), y + sign * d * Math.sin(psi), psi]);
    }
    return out;
  };
  return [...ext(centre[0], -1).reverse(), ...centre, ...ext(centre[centre.length - 1], 1)];
}

// Instanced copies of one geometry, in chunks of consecutive items (the lists run along the
// track): each chunk has its own bounds, so the renderer skips the chunks out of view, which
// is most of them (a CPU renderer pays for every triangle it is given).
const CHUNK = 48;

function instanced(geometry, material, items, place) {
  const group = new THREE.Group();
  const m = new THREE.Matrix4(), q = new THREE.Quaternion(), s = new THREE.Vector3();
  const p = new THREE.Vector3(), color = new THREE.Color();
  for (let start = 0; start < items.length; start += CHUNK) {
    const part = items.slice(start, start + CHUNK);
    const mesh = new THREE.InstancedMesh(geometry, material, part.length);
    part.forEach((it, i) => {
      const r = place(it, start + i, p, q, s, color);
      m.compose(p, q, s);
      mesh.setMatrixAt(i, m);
      if (r) mesh.setColorAt(i, color);
    });
    mesh.instanceMatrix.needsUpdate = true;
    if (mesh.instanceColor) mesh.instanceColor.needsUpdate = true;
    mesh.computeBoundingSphere();
    group.add(mesh);
  }
  return group;
}

export class World {
  constructor(hello, themeName) {
    const sc = hello.scene, P = sc.params, th = THEMES[themeName] || THEMES.road;
    this.hello = hello;
    this.themeName = THEMES[themeName] ? themeName : "road";
    this.th = th;
    this.alert = hello.alert;
    const scene = (this.scene = new THREE.Scene());
    scene.background = new THREE.Color(th.sky);
    scene.fog = new THREE.Fog(th.sky, P.fog_near_m, P.fog_far_m);

    // ground under the whole track
    const xs = sc.centre.map((p) => p[0]), ys = sc.centre.map((p) => p[1]);
    const cx = (Math.min(...xs) + Math.max(...xs)) / 2, cy = (Math.min(...ys) + Math.max(...ys)) / 2;
    const size = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)) + 3000;
    // Drawn nearest first (renderOrder) so that the depth test spares the renderer the pixels
    // of the road under the bonnet and of the ground under the road: bonnet, obstacles,
    // roadside, centre marks, road, ground.
    const ground = new THREE.Mesh(new THREE.PlaneGeometry(size, size), flat(th.ground));
    ground.renderOrder = 5;
    ground.rotation.x = -Math.PI / 2;
    ground.position.copy(v3(cx, cy, -0.15));
    scene.add(ground);

    // the road: 10 m each side of the centre line (world/track.py)
    const hw = sc.half_width_m, line = extended(sc.centre);
    const road = new THREE.Mesh(ribbon(line, hw, -hw, 0.0), flat(th.road));
    road.renderOrder = 4;
    scene.add(road);

    // centre line: white dashes (road) or green dots (offroad), unlit: their colour is exact
    const mark = new THREE.MeshBasicMaterial({
      color: th.line, polygonOffset: true, polygonOffsetFactor: -2, polygonOffsetUnits: -4,
    });
    if (this.themeName === "road") {
      const L = P.centre_dash_m, W = P.centre_line_width_m;
      const geo = new THREE.PlaneGeometry(L, W);
      geo.rotateX(-Math.PI / 2);
      scene.add(instanced(geo, mark, sc.dashes, ([x, y, psi], i, p, q, s) => {
        p.copy(v3(x, y, 0.02));
        q.setFromAxisAngle(UP, psi);
        s.set(1, 1, 1);
      }));
    } else {
      // low domes rather than flat discs: a disc seen this flat vanishes within 40 m
      const geo = new THREE.SphereGeometry(P.dot_radius_m, 10, 2, 0, Math.PI * 2, 0, Math.PI / 2);
      geo.scale(1, 0.3, 1);
      scene.add(instanced(geo, mark, sc.dots, ([x, y], i, p, q, s) => {
        p.copy(v3(x, y, 0.0));
        q.identity();
        s.set(1, 1, 1);
      }));
    }

    // speed cues at the roadside
    if (this.themeName === "road") this.trees(sc.cues);
    else this.rocksAndGrass(sc.cues, sc.tufts);

    // obstacles on the centre line
    this.obstacles = sc.obstacles.map((o) => this.obstacle(o, P.obstacle_height_m));

    // the vehicle: camera at the eye, bonnet and hook
    const cam = hello.camera;
    this.cam = cam;
    this.vehicle = new THREE.Object3D();
    this.vehicle.rotation.order = "YXZ";
    this.camera = new THREE.PerspectiveCamera(50, 16 / 9, cam.near_m, cam.far_m);
    this.camera.rotation.x = -THREE.MathUtils.degToRad(cam.tilt_down_deg);
    this.vehicle.add(this.camera);
    this.vehicle.add(this.bonnet(hello.bonnet));
    scene.add(this.vehicle);
  }

  trees(cues) {
    const th = this.th;
    const trunk = new THREE.CylinderGeometry(0.22, 0.32, 2.6, 5, 1, true);
    trunk.translate(0, 1.3, 0);
    const crown = new THREE.ConeGeometry(2.0, 6.0, 7, 1, true);
    crown.translate(0, 2.4 + 3.0, 0);
    const place = ([x, y, size, variant], i, p, q, s, color) => {
      p.copy(v3(x, y, 0));
      q.setFromAxisAngle(UP, variant * 6.28);
      s.set(size, size * (0.8 + 0.4 * variant), size);
      color.set(th.crown[Math.floor(variant * th.crown.length) % th.crown.length]);
      return true;
    };
    this.scene.add(instanced(bake(trunk), shaded(th.trunk), cues, (...a) => { place(...a); return false; }));
    this.scene.add(instanced(bake(crown), shaded(0xffffff), cues, place));
  }

  rocksAndGrass(cues, tufts) {
    const th = this.th;
    const rock = new THREE.DodecahedronGeometry(0.9, 0);
    this.scene.add(instanced(bake(rock), shaded(0xffffff), cues,
      ([x, y, size, variant], i, p, q, s, color) => {
        p.copy(v3(x, y, 0.1 * size));
        q.setFromAxisAngle(UP, variant * 6.28);
        s.set(size * 1.4, size * (0.6 + 0.5 * variant), size * 1.1);
        color.set(th.rock[Math.floor(variant * th.rock.length) % th.rock.length]);
        return true;
      }));
    // a tuft: a few thin blades leaning apart
    const blades = [];
    for (let k = 0; k < 4; k++) {
      const b = new THREE.ConeGeometry(0.09, 0.8 + 0.15 * k, 3, 1, true);
      b.translate(0, 0.4, 0);
      b.rotateZ(0.35 * Math.cos(k * 1.9));
      b.rotateX(0.35 * Math.sin(k * 1.9));
      b.translate(0.15 * Math.cos(k * 1.6), 0, 0.15 * Math.sin(k * 1.6));
      blades.push(b);
    }
    const blade = mergeGeometries(blades);
    this.scene.add(instanced(bake(blade), shaded(0xffffff), tufts,
      ([x, y, size, variant], i, p, q, s, color) => {
        p.copy(v3(x, y, 0));
        q.setFromAxisAngle(UP, variant * 6.28);
        s.set(size, size * (0.7 + 0.6 * variant), size);
        color.set(th.grass[Math.floor(variant * th.grass.length) % th.grass.length]);
        return true;
      }));
  }

  obstacle(o, height) {
    const th = this.th, r = o.radius_m;
    const group = new THREE.Group();
    group.position.copy(v3(o.x, o.y, 0));
    const state = { o, group, burst: null };
    if (this.themeName === "road") {
      const mat = shaded(th.obstacle);
      const body = new THREE.Mesh(bake(new THREE.CylinderGeometry(r, r, height, 24), false), mat);
      body.position.y = height / 2;
      group.add(body);
      state.body = body;
      state.material = mat;
    } else {
      const barrel = new THREE.Group();
      const mat = shaded(th.obstacle);
      const body = new THREE.Mesh(bake(new THREE.CylinderGeometry(r * 0.92, r * 0.92, height, 20), false), mat);
      body.position.y = height / 2;
      barrel.add(body);
      for (const f of [0.25, 0.75]) {
        const band = new THREE.Mesh(new THREE.CylinderGeometry(r * 0.95, r * 0.95, height * 0.06, 20),
          flat(th.band));
        band.position.y = height * f;
        barrel.add(band);
      }
      group.add(barrel);
      state.body = barrel;
      state.burst = this.burstParts(r, height);
      group.add(state.burst.group);
    }
    this.scene.add(group);
    return state;
  }

  // A barrel bursting: a fireball and staves, thrown ahead along the road by the impact (the
  // vehicle drives on through the spot, so a burst that stayed put would be behind the driver
  // at once).
  burstParts(r, height) {
    const group = new THREE.Group();
    group.visible = false;
    const fire = new THREE.Mesh(new THREE.SphereGeometry(1, 16, 12),
      new THREE.MeshBasicMaterial({ color: 0xff8c1a, transparent: true, opacity: 1, fog: false,
                                    side: THREE.DoubleSide, depthWrite: false }));
    fire.position.y = height / 2;
    group.add(fire);
    const core = new THREE.Mesh(new THREE.SphereGeometry(0.55, 12, 8),
      new THREE.MeshBasicMaterial({ color: 0xffe066, transparent: true, opacity: 1, fog: false,
                                    depthWrite: false }));
    fire.add(core);
    const staveGeo = new THREE.BoxGeometry(0.3, height * 0.4, 0.1);
    const staveMat = flat(this.th.obstacle);
    const staves = [];
    for (let i = 0; i < 12; i++) {
      const m = new THREE.Mesh(staveGeo, staveMat);
      // local frame of the road: x ahead, z to the right
      staves.push({ m, ahead: 3 + 4 * Math.abs(Math.sin(i * 2.3)), side: 5 * Math.sin(i * 1.7),
                    vy: 5 + 4 * Math.abs(Math.cos(i * 5.3)), spin: 4 + i });
      group.add(m);
    }
    return { group, fire, staves, height };
  }

  // The picture for one frame: the pose, and the obstacles as they are at the frame's time.
  update(f) {
    const cam = this.cam, c = Math.cos(f.yaw), s = Math.sin(f.yaw);
    const ex = f.x + cam.eye_forward_m * c - cam.eye_left_m * s;
    const ey = f.y + cam.eye_forward_m * s + cam.eye_left_m * c;
    this.vehicle.position.copy(v3(ex, ey, cam.eye_height_m));
    this.vehicle.rotation.set(-f.pitch, f.yaw - Math.PI / 2, -f.roll, "YXZ");
    const hits = new Map(f.hits.map((h) => [h.index, h]));
    for (const ob of this.obstacles) {
      const h = hits.get(ob.o.index);
      const dt = h ? f.t - h.t : -1;
      if (this.themeName === "road") {
        // a hit cylinder turns red and lies knocked over
        ob.material.color.set(h ? this.th.hit : this.th.obstacle);
        ob.group.rotation.set(h ? -Math.PI / 2.2 : 0, h ? ob.o.heading - Math.PI / 2 : 0, 0, "YXZ");
      } else {
        this.burst(ob, dt);
      }
    }
  }

  burst(ob, dt) {
    const b = ob.burst, dur = this.alert.burst_s;
    ob.body.visible = dt < 0;
    b.group.visible = dt >= 0;
    if (dt < 0) return;
    const t = Math.min(dt, dur), k = t / dur;
    // thrown ahead at about the vehicle's speed, slowing down
    const throwM = 16 * t - 4 * t * t;
    b.group.rotation.y = ob.o.heading;
    b.group.position.set(0, 0, 0); // (the obstacle group stands at the barrel)
    b.group.translateX(throwM);
    b.fire.visible = dt < dur;
    b.fire.scale.setScalar(0.8 + 2.4 * Math.sqrt(k));
    b.fire.position.y = b.height / 2 + 2.5 * k;
    b.fire.material.opacity = 0.85 * (1 - k * k);
    b.fire.children[0].material.opacity = 1 - k;
    for (const st of b.staves) {
      const y = Math.max(0.05, b.height / 2 + st.vy * t - 4.9 * t * t);
      st.m.position.set(st.ahead * t, y, st.side * t);
      st.m.rotation.set(st.spin * t, st.spin * 0.7 * t, 0);
    }
  }

  bonnet(bp) {
    const th = this.th, g = new THREE.Group();
    const len = bp.front_m - bp.back_m;
    g.renderOrder = -3;
    const top = new THREE.Mesh(new THREE.BoxGeometry(2 * bp.half_width_m, 0.3, len),
      flat(th.bonnet));
    top.position.set(0, -bp.drop_m - 0.15, -(bp.back_m + len / 2));
    g.add(top);
    // a darker lip along the front edge: where the bonnet ends and the road begins
    const lip = new THREE.Mesh(new THREE.BoxGeometry(2 * bp.half_width_m, 0.31, 0.12),
      flat(new THREE.Color(th.bonnet).multiplyScalar(0.6)));
    lip.position.set(0, -bp.drop_m - 0.15, -bp.front_m + 0.06);
    g.add(lip);
    const hookMat = new THREE.MeshBasicMaterial({ color: th.hook, fog: false });
    // the hook: a bright chevron standing on the front edge at the vehicle's centre
    const h = bp.hook_height_m, w = h * 1.4;
    const tri = new THREE.BufferGeometry();
    tri.setAttribute("position", new THREE.BufferAttribute(new Float32Array([
      -w / 2, 0, 0, w / 2, 0, 0, 0, h, 0,
    ]), 3));
    tri.setIndex([0, 1, 2, 0, 2, 1]);
    const hook = new THREE.Mesh(tri, hookMat);
    hook.position.set(0, -bp.drop_m + 0.005, -bp.front_m + 0.02);
    g.add(hook);
    return g;
  }

  setSize(width, height) {
    const aspect = width / height;
    const hfov = THREE.MathUtils.degToRad(this.cam.horizontal_fov_deg);
    this.camera.aspect = aspect;
    this.camera.fov = THREE.MathUtils.radToDeg(2 * Math.atan(Math.tan(hfov / 2) / aspect));
    this.camera.updateProjectionMatrix();
  }
}
