// The replay of report.html: every controller's arm at the logged frames,
// the desired path and the tip's trace, on a 2-D canvas with an orbiting
// perspective camera. Nothing is fetched. window.cesmpcReplay exposes the
// frame, the camera's projection and the data (for tests of the page).
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("replay-data").textContent);
  const canvas = document.getElementById("replay-canvas");
  const ctx = canvas.getContext("2d");
  const slider = document.getElementById("replay-frame");
  const play = document.getElementById("replay-play");
  const speed = document.getElementById("replay-speed");
  const label = document.getElementById("replay-time");
  const marks = document.getElementById("replay-marks");
  const count = data.joints + 2;
  const frames = Math.max(...data.runs.map((r) => r.t.length), 1);
  const shown = data.runs.map(() => true);

  // The scene's centre and size, m.
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  const grow = (a) => {
    for (let i = 0; i + 2 < a.length; i += 3) {
      for (let c = 0; c < 3; c++) {
        const v = a[i + c] * data.unit;
        lo[c] = Math.min(lo[c], v);
        hi[c] = Math.max(hi[c], v);
      }
    }
  };
  grow(data.path);
  data.runs.forEach((r) => grow(r.points));
  const centre = [0, 1, 2].map((c) => (lo[c] + hi[c]) / 2);
  const size = Math.max(1e-3, ...[0, 1, 2].map((c) => hi[c] - lo[c]));

  // The camera looks at the centre from the direction of azimuth `yaw` and
  // elevation `pitch` (z up); a planar arm is seen along its plane's
  // normal (from above the plane z = 0: x to the right and y up).
  function along(n) {
    const level = Math.hypot(n[0], n[1]);
    const yaw = level < 1e-9 ? -Math.PI / 2 : Math.atan2(n[1], n[0]);
    return { yaw, pitch: Math.atan2(n[2], level), zoom: 1 };
  }
  const camera = data.normal ? along(data.normal) : { yaw: -Math.PI / 2 + 0.6, pitch: 0.45, zoom: 1 };

  /** Canvas pixel [x, y] of the point p (m, base frame). */
  function project(p) {
    const d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
    const cy = Math.cos(camera.yaw), sy = Math.sin(camera.yaw);
    const cp = Math.cos(camera.pitch), sp = Math.sin(camera.pitch);
    const right = [-sy, cy, 0];
    const up = [-sp * cy, -sp * sy, cp];
    const toward = [cp * cy, cp * sy, sp];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const distance = 3 * size;
    const perspective = distance / Math.max(distance - dot(d, toward), 1e-9);
    const scale = (0.8 * Math.min(canvas.width, canvas.height) / size) * camera.zoom * perspective;
    return [canvas.width / 2 + scale * dot(d, right), canvas.height / 2 - scale * dot(d, up)];
  }

  const point = (a, i) => [a[3 * i] * data.unit, a[3 * i + 1] * data.unit, a[3 * i + 2] * data.unit];

  /** The colour of a contour error: green below the tolerance, red at ten times it. */
  function errorColour(um) {
    const x = Math.min(Math.max(Math.log10(Math.max(um, 1e-3) / data.tolerance_um), 0), 1);
    return "rgb(" + Math.round(40 + 200 * x) + "," + Math.round(170 - 130 * x) + ",60)";
  }

  // The pixels per metre at point p, for the radii of cylinders and spheres.
  function pixelsPerMetre(p) {
    const right = [-Math.sin(camera.yaw), Math.cos(camera.yaw), 0];
    const a = project(p);
    const b = project([p[0] + 0.01 * right[0], p[1] + 0.01 * right[1], p[2]]);
    return Math.hypot(b[0] - a[0], b[1] - a[1]) / 0.01;
  }

  const shapes = data.shapes || [];
  const lostFrames = data.runs.map((run) => new Set(run.lost || []));
  // Per run, frame -> [[joint, code], ...] of the joints at or beyond a
  // limit (code 1 position, 2 speed, 3 both).
  const limitsAt = data.runs.map((run) => {
    const at = new Map();
    for (let i = 0; i + 2 < run.limits.length; i += 3) {
      const f = run.limits[i];
      if (!at.has(f)) at.set(f, []);
      at.get(f).push([run.limits[i + 1], run.limits[i + 2]]);
    }
    return at;
  });
  const limitKinds = ["", "position", "speed", "position and speed"];
  const bodies = data.bodies || [];

  /** Point p of a body's frame (m) in the base frame at frame f of run; the base's as it is. */
  function placed(run, f, body, p) {
    if (body < 0) return p;
    const o = point(run.points, f * count + body + 1);
    const at = 4 * (f * bodies.length + bodies.indexOf(body));
    const [w, x, y, z] = run.rotations.slice(at, at + 4).map((c) => c / 1e4);
    const n = Math.hypot(w, x, y, z) || 1;
    const [qw, qx, qy, qz] = [w / n, x / n, y / n, z / n];
    // v + 2 w (u x v) + 2 u x (u x v), u = (qx, qy, qz).
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const u = [qx, qy, qz];
    const t = cross(u, p).map((c) => 2 * c);
    const r = cross(u, t);
    return [0, 1, 2].map((c) => o[c] + p[c] + qw * t[c] + r[c]);
  }

  // A box's faces by corner (bit 0, 1, 2 of a corner: +x, +y, +z).
  const FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];

  /** Draws the shapes of `which` bodies (a predicate) of run at frame f in colour. */
  function drawShapes(run, f, which, colour) {
    ctx.save();
    ctx.fillStyle = colour;
    ctx.strokeStyle = colour;
    shapes.forEach((shape) => {
      if (!which(shape.body)) return;
      const at = (i) => placed(run, f, shape.body, point(shape.points, i));
      const radius = shape.radius * data.unit;
      if (shape.kind === "box") {
        const corners = [0, 1, 2, 3, 4, 5, 6, 7].map((i) => project(at(i)));
        ctx.globalAlpha = 0.18;
        ctx.lineWidth = 1;
        FACES.forEach((face) => {
          ctx.beginPath();
          face.forEach((c, i) => (i === 0 ? ctx.moveTo(...corners[c]) : ctx.lineTo(...corners[c])));
          ctx.closePath();
          ctx.fill();
          ctx.globalAlpha = 0.5;
          ctx.stroke();
          ctx.globalAlpha = 0.18;
        });
      } else if (shape.kind === "cylinder") {
        const [a, b] = [at(0), at(1)];
        const middle = [0, 1, 2].map((c) => (a[c] + b[c]) / 2);
        ctx.globalAlpha = 0.3;
        ctx.lineCap = "butt";
        ctx.lineWidth = Math.max(1, 2 * radius * pixelsPerMetre(middle));
        ctx.beginPath();
        ctx.moveTo(...project(a));
        ctx.lineTo(...project(b));
        ctx.stroke();
      } else if (shape.kind === "sphere") {
        const c = at(0);
        const [x, y] = project(c);
        ctx.globalAlpha = 0.3;
        ctx.beginPath();
        ctx.arc(x, y, Math.max(1, radius * pixelsPerMetre(c)), 0, 2 * Math.PI);
        ctx.fill();
      }
    });
    ctx.restore();
  }

  let frame = 0;

  function draw() {
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.lineWidth = 1;
    ctx.strokeStyle = "#999999";
    ctx.beginPath();
    for (let i = 0; 3 * i + 2 < data.path.length; i++) {
      const [x, y] = project(point(data.path, i));
      if (i === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    }
    ctx.stroke();
    // The base frame's axes, a tenth of the scene long: x red, y green, z blue.
    const origin = project([0, 0, 0]);
    ["#d62728", "#2ca02c", "#1f5fd6"].forEach((colour, c) => {
      const end = [0, 0, 0];
      end[c] = 0.1 * size;
      const [x, y] = project(end);
      ctx.strokeStyle = colour;
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.moveTo(...origin);
      ctx.lineTo(x, y);
      ctx.stroke();
      ctx.fillStyle = colour;
      ctx.fillText("xyz"[c], x + 3, y - 3);
    });
    // The base's shapes do not move: drawn once, in grey.
    if (data.runs.length > 0) drawShapes(data.runs[0], 0, (body) => body < 0, "#888888");
    const gone = [];
    const limited = [];
    data.runs.forEach((run, r) => {
      if (!shown[r] || run.t.length === 0) return;
      const f = Math.min(frame, run.t.length - 1);
      const lost = lostFrames[r];
      const tip = (k) => project(point(run.points, k * count + count - 1));
      ctx.lineWidth = 2;
      for (let k = 1; k <= f; k++) {
        if (lost.has(k - 1) || lost.has(k)) continue;
        ctx.strokeStyle = errorColour(run.error_um[k]);
        ctx.beginPath();
        ctx.moveTo(...tip(k - 1));
        ctx.lineTo(...tip(k));
        ctx.stroke();
      }
      // A pose that is not finite is not drawn; the label says so.
      if (lost.has(f)) {
        gone.push(run.name);
        return;
      }
      drawShapes(run, f, (body) => body >= 0, run.color);
      const at = (i) => project(point(run.points, f * count + i));
      ctx.lineWidth = 5;
      ctx.lineCap = "round";
      ctx.strokeStyle = run.color;
      ctx.beginPath();
      for (let i = 0; i < count; i++) {
        const [x, y] = at(i);
        if (i === 0) ctx.moveTo(x, y);
        else ctx.lineTo(x, y);
      }
      ctx.stroke();
      for (let j = 0; j < data.joints; j++) {
        const [x, y] = at(j + 1);
        ctx.fillStyle = "#222222";
        ctx.beginPath();
        ctx.arc(x, y, 3.5, 0, 2 * Math.PI);
        ctx.fill();
      }
      const ringed = limitsAt[r].get(f) || [];
      ringed.forEach(([j]) => {
        const [x, y] = at(j + 1);
        ctx.strokeStyle = "#e00000";
        ctx.lineWidth = 2.5;
        ctx.beginPath();
        ctx.arc(x, y, 8, 0, 2 * Math.PI);
        ctx.stroke();
      });
      const [x, y] = at(count - 1);
      ctx.fillStyle = run.color;
      ctx.fillRect(x - 4, y - 4, 8, 8);
      // Overlaid arms' rings can coincide: the marks' line names whose they
      // are, and which limit.
      if (ringed.length > 0) {
        limited.push(run.name + " (" + ringed.map(([j, code]) => "joint " + (j + 1) + " " + limitKinds[code]).join(", ") + ")");
      }
    });
    const first = data.runs.find((r) => r.t.length > 0);
    label.textContent = first ? "t = " + (first.t[Math.min(frame, first.t.length - 1)] / 1000).toFixed(3) + " s" : "";
    marks.textContent = [
      gone.length > 0 ? "pose not finite: " + gone.join(", ") : "",
      limited.length > 0 ? "at or beyond a limit: " + limited.join(", ") : "",
    ]
      .filter((m) => m !== "")
      .join("; ");
  }

  function setFrame(k) {
    frame = Math.min(Math.max(Math.round(k), 0), frames - 1);
    slider.value = String(frame);
    draw();
  }

  // Playback at the chosen speed, in the runs' own time.
  // The clock runs on the times of a run with every frame.
  const timed = data.runs.find((r) => r.t.length === frames) || data.runs[0];
  let playing = false;
  let last = 0;
  let clock = 0;
  function tick(now) {
    if (!playing) return;
    clock += (now - last) * Number(speed.value);
    last = now;
    let k = frame;
    while (k + 1 < frames && timed.t[k + 1] <= clock) k++;
    setFrame(k);
    if (k + 1 >= frames) {
      playing = false;
      play.textContent = "Play";
      return;
    }
    requestAnimationFrame(tick);
  }
  play.addEventListener("click", () => {
    playing = !playing;
    play.textContent = playing ? "Pause" : "Play";
    if (playing) {
      if (frame + 1 >= frames) setFrame(0);
      clock = timed.t[frame];
      last = performance.now();
      requestAnimationFrame(tick);
    }
  });
  slider.max = String(frames - 1);
  slider.addEventListener("input", () => setFrame(Number(slider.value)));

  // Orbit by dragging, zoom by the wheel.
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    drag = [e.clientX, e.clientY];
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    camera.yaw -= (e.clientX - drag[0]) * 0.01;
    camera.pitch = Math.min(Math.max(camera.pitch + (e.clientY - drag[1]) * 0.01, -Math.PI / 2), Math.PI / 2);
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("pointerup", () => (drag = null));
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    camera.zoom *= Math.exp(-e.deltaY * 0.001);
    draw();
  }, { passive: false });

  // One checkbox per controller.
  const list = document.getElementById("replay-runs");
  data.runs.forEach((run, r) => {
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = true;
    box.addEventListener("change", () => {
      shown[r] = box.checked;
      draw();
    });
    const name = document.createElement("label");
    name.style.color = run.color;
    name.style.marginRight = "1em";
    name.append(box, " " + run.name);
    list.append(name);
  });

  window.cesmpcReplay = { setFrame, frame: () => frame, frames, project, camera, data };
  setFrame(0);
})();
