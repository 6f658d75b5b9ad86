// deixis workspace calibration page: live views, four clicks in the reference order, save.
// The server is stateless towards the page: every request carries all the clicks so far.
"use strict";

const NAMES = ["lower-left", "upper-left", "upper-right", "lower-right"];
const MARKERS = ["100 (origin)", "101 (+y)", "102", "103 (+x)"];
const DIAGRAM = [[14, 82], [14, 14], [106, 14], [106, 82]];
const REFRESH_MS = 200;

let points = [];      // [[u, v], ...] in image pixels, pixel centres at integers
let last = null;      // last /api/corners answer
let size = null;      // [width, height] of the camera image

const $ = (id) => document.getElementById(id);

function svgEl(tag, attrs, text) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (text !== undefined) el.textContent = text;
  return el;
}

function liveImage(img, url) {
  // Fetch each view as a blob and swap it in once decoded, so the element always shows a
  // whole image (a plain src change blanks it while the next one loads).
  let shown = null;
  async function next() {
    try {
      const res = await fetch(url + "?t=" + Date.now(), {cache: "no-store"});
      if (!res.ok) throw new Error(String(res.status));
      const blobUrl = URL.createObjectURL(await res.blob());
      const probe = new Image();
      probe.src = blobUrl;
      await probe.decode();
      img.src = blobUrl;
      if (shown) URL.revokeObjectURL(shown);
      shown = blobUrl;
      if (!size || size[0] !== probe.naturalWidth || size[1] !== probe.naturalHeight) {
        size = [probe.naturalWidth, probe.naturalHeight];
        drawOverlays();
      }
      img.dataset.live = "1";
      setTimeout(next, REFRESH_MS);
    } catch (e) {
      setTimeout(next, 1000);
    }
  }
  next();
}

function clickToPixel(ev) {
  // Continuous image coordinates with pixel centres at integers (OpenCV, librealsense).
  const r = ev.currentTarget.getBoundingClientRect();
  const u = (ev.clientX - r.left) * size[0] / r.width - 0.5;
  const v = (ev.clientY - r.top) * size[1] / r.height - 0.5;
  return [Math.round(u * 100) / 100, Math.round(v * 100) / 100];
}

async function post(path, body) {
  const res = await fetch(path, {
    method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body),
  });
  let data = null;
  try { data = await res.json(); } catch (e) { data = {error: await res.text()}; }
  return [res.ok, data];
}

async function evaluate() {
  $("save-status").textContent = "";
  $("save-status").className = "save-status";
  if (points.length === 0) { last = null; render(); return; }
  const [ok, data] = await post("/api/corners", {points});
  last = ok ? data : null;
  if (!ok) showStatus("error", data.error || "the server refused the clicks");
  render();
}

function showStatus(kind, text) {
  $("save-status").textContent = text;
  $("save-status").className = "save-status " + kind;
}

function fmt(x, digits) { return x === null || x === undefined ? "-" : x.toFixed(digits); }

function render() {
  const n = points.length;
  $("step").textContent = n < 4
    ? `Click ${n + 1} of 4: the ${NAMES[n]} corner (marker ${MARKERS[n]})`
    : "All four corners clicked: check the warnings, then save.";
  document.querySelectorAll("#steps li").forEach((li) => {
    const i = Number(li.dataset.index);
    li.className = i < n ? "done" : i === n ? "next" : "";
  });
  const g = $("diagram-corners");
  g.replaceChildren();
  DIAGRAM.forEach(([x, y], i) => {
    g.appendChild(svgEl("circle", {cx: x, cy: y, r: 6, class: "corner " + (i < n ? "done" : i === n ? "next" : "")}));
    g.appendChild(svgEl("text", {x: x + (x < 60 ? 12 : -12), y: y + (y < 50 ? 14 : -8), class: "label"}, String(i + 1)));
  });
  const tbody = $("corners-table").querySelector("tbody");
  tbody.replaceChildren();
  const corners = last ? last.corners : [];
  points.forEach((p, i) => {
    const c = corners[i];
    const tr = document.createElement("tr");
    const xyz = c && c.xyz ? c.xyz : null;
    const cells = [String(i + 1), NAMES[i], `${p[0].toFixed(1)}, ${p[1].toFixed(1)}`,
      xyz ? xyz[0].toFixed(4) : "-", xyz ? xyz[1].toFixed(4) : "-", xyz ? xyz[2].toFixed(4) : "-",
      xyz ? "ok" : "no depth"];
    cells.forEach((text, k) => {
      const td = document.createElement("td");
      td.textContent = text;
      if (k === 6 && !xyz) td.className = "bad";
      tr.appendChild(td);
    });
    tbody.appendChild(tr);
  });
  $("residual").textContent = last && last.residual_m !== null ? `${fmt(last.residual_m * 1000, 2)} mm` : "-";
  $("angles").textContent = last && last.angles_deg ? last.angles_deg.map((a) => a.toFixed(1) + "\u00b0").join(", ") : "-";
  const ul = $("warnings");
  ul.replaceChildren();
  (last ? last.warnings : []).forEach((w) => {
    const li = document.createElement("li");
    li.textContent = w;
    ul.appendChild(li);
  });
  $("save").disabled = !(last && last.can_save);
  $("undo").disabled = n === 0;
  drawOverlays();
}

function drawOverlays() {
  for (const id of ["overlay-color", "overlay-depth"]) {
    const svg = $(id);
    svg.replaceChildren();
    if (!size) continue;
    svg.setAttribute("viewBox", `0 0 ${size[0]} ${size[1]}`);
    const xy = points.map(([u, v]) => [u + 0.5, v + 0.5]);
    if (xy.length > 1) {
      const closed = xy.length === 4 ? [...xy, xy[0]] : xy;
      svg.appendChild(svgEl("polyline", {points: closed.map((p) => p.join(",")).join(" "), class: "edge"}));
    }
    xy.forEach(([x, y], i) => {
      const bad = last && last.corners[i] && !last.corners[i].xyz;
      svg.appendChild(svgEl("circle", {cx: x, cy: y, r: 6, class: "pt" + (bad ? " bad" : "")}));
      svg.appendChild(svgEl("text", {x: x + 8, y: y - 8, class: "num"}, String(i + 1)));
    });
  }
}

async function pollState() {
  try {
    const res = await fetch("/api/state");
    const st = await res.json();
    const el = $("camera-status");
    if (st.frames > 0) {
      el.textContent = `camera ${st.camera_id} on ${st.frame_key}: ${st.width}x${st.height}, ` +
        `${st.frames} frames; saves to ${st.file}`;
      el.className = "status live";
    } else {
      el.textContent = `waiting for frames on ${st.frame_key} (is the camera running?)`;
      el.className = "status";
    }
  } catch (e) {
    $("camera-status").textContent = "the calibration server is not answering";
  }
  setTimeout(pollState, 1000);
}

function onClick(ev) {
  if (points.length >= 4 || !size) return;
  points.push(clickToPixel(ev));
  evaluate();
}

$("color-img").addEventListener("click", onClick);
$("depth-img").addEventListener("click", onClick);
$("undo").addEventListener("click", () => { points.pop(); evaluate(); });
$("reset").addEventListener("click", () => { points = []; evaluate(); });
$("save").addEventListener("click", async () => {
  $("save").disabled = true;
  const [ok, data] = await post("/api/save", {points});
  if (ok) {
    showStatus("ok", `Saved ${data.saved}; ${data.accepted_by} running service(s) now use it.`);
  } else {
    showStatus("error", data.error || "not saved");
    $("save").disabled = false;
  }
});
document.addEventListener("keydown", (ev) => {
  if ((ev.key === "z" && (ev.ctrlKey || ev.metaKey)) || ev.key === "Backspace") {
    points.pop(); evaluate();
  }
});

liveImage($("color-img"), "/frame/color.jpg");
liveImage($("depth-img"), "/frame/depth.jpg");
pollState();
render();
