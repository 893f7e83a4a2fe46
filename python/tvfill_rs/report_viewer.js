// The report's point viewer: points drawn in software (a z-buffered splat per point on a 2-D
// canvas), so the page needs no WebGL and no network. Drag to turn, wheel to zoom, shift-drag
// or right-drag to move, double-click to look along the hole's normal again.
"use strict";

function decode(base64, Type) {
  const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
  return new Type(bytes.buffer);
}

// A set of points: positions dequantised from uint16 within their box, colours, normals.
function pointSet(packed) {
  const q = decode(packed.positions, Uint16Array);
  const count = q.length / 3;
  const positions = new Float32Array(q.length);
  for (let i = 0; i < q.length; i++) {
    const axis = i % 3;
    positions[i] = packed.low[axis] + (q[i] / 65535) * (packed.high[axis] - packed.low[axis]);
  }
  return {
    count,
    before: packed.before, // the first `before` points are the input's, the rest are new
    positions,
    colours: decode(packed.colours, Uint8Array),
    normals: decode(packed.normals, Int8Array),
    centre: packed.low.map((low, axis) => (low + packed.high[axis]) / 2),
    size: Math.max(...packed.high.map((high, axis) => high - packed.low[axis])) || 1,
    spacing: packed.spacing, // of the points shown (a thinned set is sparser than the scan)
  };
}

// A camera shared by the views of one hole: a rotation (rows = screen axes), a zoom, a shift.
function lookingAlong(normal) {
  let [x, y, z] = normal;
  const length = Math.hypot(x, y, z) || 1;
  const back = [x / length, y / length, z / length];
  const helper = Math.abs(back[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
  let right = cross(helper, back);
  right = scale(right, 1 / Math.hypot(...right));
  const up = cross(back, right);
  return { rows: [right, up, back], zoom: 1, shift: [0, 0] };
}
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
function scale(a, s) {
  return a.map((v) => v * s);
}
function turn(camera, dx, dy) {
  // Turn about the screen's vertical axis by dx and its horizontal axis by dy (radians).
  const rotate = (rows, axis, angle) => {
    const c = Math.cos(angle), s = Math.sin(angle);
    const [a, b] = axis;
    const ra = rows[a], rb = rows[b];
    rows[a] = ra.map((v, i) => c * v - s * rb[i]);
    rows[b] = ra.map((v, i) => s * v + c * rb[i]);
  };
  rotate(camera.rows, [0, 2], dx);
  rotate(camera.rows, [1, 2], dy);
}

function confidenceColour(value) {
  const stops = [[215, 48, 39], [254, 224, 139], [26, 152, 80]];
  const t = Math.min(Math.max(value, 0), 1) * 2;
  const i = Math.min(Math.floor(t), 1), f = t - i;
  return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
}

class View {
  constructor(canvas, showNew) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.showNew = showNew;
    this.markers = [];
  }
  draw(set, camera) {
    const { width, height } = this.canvas;
    const image = this.context.createImageData(width, height);
    const pixels = image.data;
    for (let i = 0; i < pixels.length; i += 4) {
      pixels[i] = 250; pixels[i + 1] = 250; pixels[i + 2] = 250; pixels[i + 3] = 255;
    }
    const depth = new Float32Array(width * height).fill(-Infinity);
    const s = (camera.zoom * 0.9 * Math.min(width, height)) / set.size;
    const [r0, r1, r2] = camera.rows;
    const [cx, cy, cz] = set.centre;
    const count = this.showNew ? set.count : set.before;
    // Splats about as wide as the points are apart on screen, so the surface looks closed.
    const radius = Math.min(Math.max(Math.ceil(0.55 * s * set.spacing), 1), 14);
    let drawn = 0;
    for (let i = 0; i < count; i++) {
      const x = set.positions[3 * i] - cx, y = set.positions[3 * i + 1] - cy, z = set.positions[3 * i + 2] - cz;
      const u = Math.round(width / 2 + camera.shift[0] + s * (r0[0] * x + r0[1] * y + r0[2] * z));
      const v = Math.round(height / 2 + camera.shift[1] - s * (r1[0] * x + r1[1] * y + r1[2] * z));
      const w = r2[0] * x + r2[1] * y + r2[2] * z;
      const fresh = i >= set.before;
      if (u < -radius || v < -radius || u >= width + radius || v >= height + radius) continue;
      const n0 = set.normals[3 * i], n1 = set.normals[3 * i + 1], n2 = set.normals[3 * i + 2];
      const facing = Math.abs(r2[0] * n0 + r2[1] * n1 + r2[2] * n2) / 127;
      const light = fresh ? 0.75 + 0.25 * facing : 0.35 + 0.65 * facing;
      const red = set.colours[3 * i] * light, green = set.colours[3 * i + 1] * light, blue = set.colours[3 * i + 2] * light;
      for (let dv = -radius + 1; dv < radius; dv++) {
        for (let du = -radius + 1; du < radius; du++) {
          const pu = u + du, pv = v + dv;
          if (pu < 0 || pv < 0 || pu >= width || pv >= height) continue;
          const at = pv * width + pu;
          if (w <= depth[at]) continue;
          depth[at] = w;
          pixels[4 * at] = red; pixels[4 * at + 1] = green; pixels[4 * at + 2] = blue;
        }
      }
      drawn++;
    }
    this.context.putImageData(image, 0, 0);
    this.context.font = "13px sans-serif";
    this.screen = [];
    for (const marker of this.markers) {
      const x = marker.at[0] - cx, y = marker.at[1] - cy, z = marker.at[2] - cz;
      const u = width / 2 + camera.shift[0] + s * (r0[0] * x + r0[1] * y + r0[2] * z);
      const v = height / 2 + camera.shift[1] - s * (r1[0] * x + r1[1] * y + r1[2] * z);
      const radius = Math.max(6, s * marker.radius);
      this.context.strokeStyle = "#1f4e9c";
      this.context.lineWidth = 2;
      this.context.beginPath();
      this.context.arc(u, v, radius, 0, 2 * Math.PI);
      this.context.stroke();
      this.context.fillStyle = "#1f4e9c";
      this.context.fillText(String(marker.id), u + radius + 2, v - radius);
      this.screen.push({ id: marker.id, u, v, radius });
    }
    this.canvas.dataset.drawn = String(drawn);
  }
}

// Mouse handling for views that share one camera.
function control(views, state) {
  for (const view of views) {
    const canvas = view.canvas;
    let last = null, moved = false;
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
    canvas.addEventListener("mousedown", (e) => {
      last = [e.clientX, e.clientY, e.shiftKey || e.button === 2];
      moved = false;
    });
    window.addEventListener("mouseup", () => { last = null; });
    window.addEventListener("mousemove", (e) => {
      if (!last) return;
      const dx = e.clientX - last[0], dy = e.clientY - last[1];
      if (Math.abs(dx) + Math.abs(dy) > 2) moved = true;
      if (last[2]) {
        state.camera.shift[0] += dx; state.camera.shift[1] += dy;
      } else {
        turn(state.camera, dx * 0.01, dy * 0.01);
      }
      last = [e.clientX, e.clientY, last[2]];
      state.redraw();
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      state.camera.zoom *= Math.exp(-e.deltaY * 0.001);
      state.redraw();
    }, { passive: false });
    canvas.addEventListener("dblclick", () => { state.reset(); state.redraw(); });
    canvas.addEventListener("click", (e) => {
      if (moved || !view.screen || !state.pick) return;
      const box = canvas.getBoundingClientRect();
      const u = (e.clientX - box.left) * (canvas.width / box.width), v = (e.clientY - box.top) * (canvas.height / box.height);
      for (const mark of view.screen) {
        if (Math.hypot(u - mark.u, v - mark.v) <= mark.radius + 4) { state.pick(mark.id); return; }
      }
    });
  }
}

// `draw` once after the events of this turn (a drag sends many), by a timer rather than an
// animation frame: headless browsers, as in the tests, give no frames.
function soon(draw) {
  let pending = false;
  return () => {
    if (pending) return;
    pending = true;
    setTimeout(() => { pending = false; draw(); }, 0);
  };
}

function colourNew(set, confidence) {
  for (let i = set.before; i < set.count; i++) {
    const c = confidenceColour(confidence[i - set.before] / 255);
    set.colours.set(c, 3 * i);
  }
}

function start() {
  const data = JSON.parse(document.getElementById("report-data").textContent);
  const overview = pointSet(data.overview);
  colourNew(overview, decode(data.overview.confidence, Uint8Array));
  const whole = new View(document.getElementById("overview"), true);
  whole.markers = data.holes.map((h) => ({ id: h.id, at: h.centre, radius: h.radius }));
  const wholeState = {
    camera: lookingAlong(data.overview.normal),
    reset() { this.camera = lookingAlong(data.overview.normal); },
    redraw: soon(() => whole.draw(overview, wholeState.camera)),
    pick: (id) => select(id),
  };
  control([whole], wholeState);
  whole.draw(overview, wholeState.camera);

  const before = new View(document.getElementById("before"), false);
  const after = new View(document.getElementById("after"), true);
  const holeState = {
    set: null, hole: null, camera: null,
    reset() { this.camera = lookingAlong(this.hole.normal); },
    redraw: soon(() => { before.draw(holeState.set, holeState.camera); after.draw(holeState.set, holeState.camera); }),
  };
  control([before, after], holeState);
  const sets = new Map();
  function select(id) {
    const hole = data.holes.find((h) => h.id === id);
    if (!hole) return;
    if (!sets.has(id)) {
      const set = pointSet(hole.points);
      colourNew(set, decode(hole.points.confidence, Uint8Array));
      sets.set(id, set);
    }
    holeState.set = sets.get(id);
    holeState.hole = hole;
    holeState.reset();
    before.draw(holeState.set, holeState.camera);
    after.draw(holeState.set, holeState.camera);
    document.getElementById("hole-title").textContent = hole.title;
    for (const row of document.querySelectorAll("#holes tbody tr")) {
      row.classList.toggle("chosen", Number(row.dataset.hole) === id);
    }
  }
  for (const row of document.querySelectorAll("#holes tbody tr")) {
    row.addEventListener("click", () => select(Number(row.dataset.hole)));
  }
  if (data.holes.length) select(data.holes[0].id);
  document.body.dataset.readyMs = String(Math.round(performance.now()));
}

start();
