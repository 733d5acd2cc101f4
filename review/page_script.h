#pragma once
// The interactive review page's CSS, body and script (review/page.h), inlined into review.html.
// The script reads the page's <script id="meta"> JSON and its base64 chunks; see page.h for the
// record layout. window.sinewReview exposes the state and what the last draw drew (per layer
// counts), which the browser tests (tests/browser/) read.

namespace sinew {

inline constexpr const char* kReviewPageCss = R"CSS(
* { box-sizing: border-box; }
body { margin: 0; font: 13px/1.35 system-ui, sans-serif; background: #1b1d21; color: #ddd; }
header { padding: 6px 12px; display: flex; gap: 16px; align-items: baseline; background: #24272c; }
h1 { font-size: 16px; margin: 0; font-weight: 600; }
h2 { font-size: 13px; margin: 4px 0; }
#info { color: #9aa; }
#controls { display: flex; flex-wrap: wrap; gap: 10px; align-items: center; padding: 6px 12px; background: #202226; }
#slider { flex: 1 1 320px; }
#frameLabel { min-width: 110px; font-variant-numeric: tabular-nums; }
label { white-space: nowrap; cursor: pointer; }
button, select { background: #2f333a; color: #ddd; border: 1px solid #454a52; border-radius: 3px; padding: 2px 8px; }
button:hover { background: #3a3f47; }
#main { display: flex; gap: 8px; padding: 6px 12px; height: 62vh; min-height: 320px; }
#views { flex: 1; display: flex; gap: 8px; min-width: 0; }
.view { flex: 1; position: relative; min-width: 0; background: #111; border: 1px solid #333; }
.view canvas { width: 100%; height: 100%; display: block; cursor: grab; }
.view .tag { position: absolute; left: 6px; bottom: 4px; color: #cde; font-size: 12px; pointer-events: none; }
#flags { width: 240px; overflow-y: auto; background: #202226; padding: 4px 8px; }
#flagList { margin: 0; padding-left: 18px; }
#flagList li { cursor: pointer; color: #f99; margin: 2px 0; }
#flagList li.current { color: #fff; font-weight: 600; }
#plots { display: grid; grid-template-columns: repeat(3, 1fr); gap: 8px; padding: 6px 12px; }
#plots canvas { width: 100%; height: 150px; background: #15171a; border: 1px solid #333; cursor: crosshair; }
footer { padding: 4px 12px 10px; color: #889; }
)CSS";

inline constexpr const char* kReviewPageBody = R"HTML(<header><h1 id="title">sinew review</h1><span id="info"></span></header>
<div id="controls">
<button id="play" title="play / pause (space)">play</button>
<input type="range" id="slider" min="0" max="0" value="0" step="1" aria-label="frame">
<span id="frameLabel"></span>
<select id="camera" title="camera (c)"></select>
<label><input type="checkbox" id="l_mesh" checked> skin wireframe (1)</label>
<label><input type="checkbox" id="l_teeth" checked> teeth (2)</label>
<label><input type="checkbox" id="l_eyes" checked> eyes (3)</label>
<label><input type="checkbox" id="l_markers" checked> markers (4)</label>
<label><input type="checkbox" id="l_residuals" checked> residuals (5)</label>
<button id="prevFlag" title="previous flagged frame (p)">&#9664; flagged</button>
<button id="nextFlag" title="next flagged frame (n)">flagged &#9654;</button>
<button id="resetZoom" title="fit the plate (0)">fit</button>
</div>
<div id="main"><div id="views"></div>
<aside id="flags"><h2 id="flagTitle">Flagged frames</h2><ol id="flagList"></ol></aside></div>
<div id="plots"><canvas id="p_jaw"></canvas><canvas id="p_eye"></canvas><canvas id="p_err"></canvas></div>
<footer>Keys: &larr;/&rarr; frame (shift: 10), Home/End, space play, n/p next/previous flagged frame, c camera,
1&ndash;5 layers, +/&minus; zoom, 0 fit. Mouse: wheel zooms about the pointer, drag pans, click a plot to jump.</footer>
)HTML";

inline constexpr const char* kReviewPageScript = R"JS(
(function () {
  'use strict';
  const meta = JSON.parse(document.getElementById('meta').textContent);
  const F = meta.frames.length, C = meta.cameras.length, S = meta.solves.length;
  const W = meta.wire_count, M = meta.markers, U = meta.units_per_px, MISSING = meta.missing;
  const FIXED = 2 * W + 4 * M + 16;
  const LAYERS = ['mesh', 'teeth', 'eyes', 'markers', 'residuals'];
  const state = { index: 0, camera: 0, layers: {}, z: 1, tx: 0, ty: 0, fitted: false, playing: false };
  LAYERS.forEach(function (l) { state.layers[l] = true; });
  const api = window.sinewReview = {
    meta: meta, state: state, drawn: [], draws: 0, ready: false, readyMs: null,
    setFrame: function (i) { setFrame(i); }, frame: function () { return meta.frames[state.index]; }
  };
  const $ = function (id) { return document.getElementById(id); };
  const dpr = window.devicePixelRatio || 1;

  // ---- Records: chunks inflated on first use. ----
  const chunks = new Map();
  function chunk(s, c, b) {
    const key = s + '_' + c + '_' + b;
    let e = chunks.get(key);
    if (e) return e;
    e = { ready: false };
    chunks.set(key, e);
    const text = $('d' + key).textContent;
    const bin = atob(text);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate'));
    e.promise = new Response(stream).arrayBuffer().then(function (buf) {
      const dv = new DataView(buf);
      const n = dv.getUint32(0, true);
      const offsets = [];
      for (let i = 0; i <= n; i++) offsets.push(dv.getUint32(4 + 4 * i, true));
      const data = new Int16Array(buf.slice(4 * (n + 2)));
      const records = [];
      let prev = null;
      for (let r = 0; r < n; r++) {
        const rec = data.subarray(offsets[r], offsets[r + 1]);
        if (prev) for (let k = 0; k < FIXED; k++) rec[k] = (rec[k] + prev[k]) << 16 >> 16;
        records.push(rec);
        prev = rec;
      }
      e.records = records;
      e.ready = true;
      return e;
    });
    return e;
  }
  function record(s, c, i) {
    const b = Math.floor(i / meta.chunk_frames);
    const e = chunk(s, c, b);
    if (e.ready) return e.records[i - b * meta.chunk_frames];
    e.promise.then(scheduleDraw);
    return null;
  }

  // ---- Plates: downscaled JPEGs beside the page, loaded as frames are shown. ----
  const plates = new Map();
  function plateUrl(c, i) {
    return meta.plates.replace('{camera}', meta.cameras[c]).replace('{frame}', String(meta.frames[i]).padStart(6, '0'));
  }
  function plate(c, i) {
    if (!meta.plates || i < 0 || i >= F) return null;
    const url = plateUrl(c, i);
    let img = plates.get(url);
    if (!img) {
      img = new Image();
      img.onload = function () { if (state.camera === c && Math.abs(state.index - i) < 1) scheduleDraw(); };
      img.src = url;
      plates.set(url, img);
      if (plates.size > 600) plates.delete(plates.keys().next().value);
    }
    return img;
  }

  // ---- Views (one per solve: A, B). ----
  const views = [];
  for (let s = 0; s < S; s++) {
    const div = document.createElement('div');
    div.className = 'view';
    const canvas = document.createElement('canvas');
    const tag = document.createElement('div');
    tag.className = 'tag';
    tag.textContent = meta.solves[s].label;
    div.appendChild(canvas);
    div.appendChild(tag);
    $('views').appendChild(div);
    views.push(canvas);
  }
  function resize() {
    views.forEach(function (cv) {
      cv.width = Math.max(1, Math.round(cv.clientWidth * dpr));
      cv.height = Math.max(1, Math.round(cv.clientHeight * dpr));
    });
    document.querySelectorAll('#plots canvas').forEach(function (cv) {
      cv.width = Math.max(1, Math.round(cv.clientWidth * dpr));
      cv.height = Math.max(1, Math.round(cv.clientHeight * dpr));
    });
    if (!state.fitted) fit();
    scheduleDraw();
  }
  function fit() {
    const cv = views[0], size = meta.sizes[state.camera];
    state.z = Math.min(cv.width / size[0], cv.height / size[1]);
    state.tx = (cv.width - size[0] * state.z) / 2;
    state.ty = (cv.height - size[1] * state.z) / 2;
    state.fitted = false;
  }
  function zoomAt(factor, qx, qy) {
    const z = Math.min(64, Math.max(0.05, state.z * factor));
    const px = (qx - state.tx) / state.z, py = (qy - state.ty) / state.z;
    state.tx = qx - z * px;
    state.ty = qy - z * py;
    state.z = z;
    state.fitted = true;
    scheduleDraw();
  }

  function pt(rec, k) { return rec[k] === MISSING ? null : [rec[k] / U, rec[k + 1] / U]; }
  function errColour(e) { return e < 1 ? '#3ddc84' : e < 3 ? '#ffd23f' : '#ff4d4d'; }

  function drawView(s) {
    const cv = views[s], ctx = cv.getContext('2d');
    const c = state.camera, i = state.index, size = meta.sizes[c];
    const drawn = { mesh: 0, teeth: 0, eyes: 0, markers: 0, residuals: 0, plate: false, record: false };
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#0b0c0e';
    ctx.fillRect(0, 0, cv.width, cv.height);
    ctx.setTransform(state.z, 0, 0, state.z, state.tx, state.ty);
    const img = plate(c, i);
    if (img && img.complete && img.naturalWidth > 0) {
      ctx.imageSmoothingEnabled = state.z < 2;
      ctx.drawImage(img, 0, 0, size[0], size[1]);
      drawn.plate = true;
    } else if (!meta.plates) {
      ctx.fillStyle = '#151619';
      ctx.fillRect(0, 0, size[0], size[1]);
    }
    const rec = record(s, c, i);
    // Camera pixels have centres at integers: shift by half a pixel onto the plate.
    ctx.setTransform(state.z, 0, 0, state.z, state.tx + 0.5 * state.z, state.ty + 0.5 * state.z);
    const lw = 1.3 / state.z * dpr;
    if (rec) {
      drawn.record = true;
      const L = state.layers;
      if (L.mesh) {
        ctx.strokeStyle = 'rgba(120, 190, 255, 0.55)';
        ctx.lineWidth = lw * 0.8;
        ctx.beginPath();
        const E = meta.wire_edges;
        for (let e = 0; e < E.length; e += 2) {
          const a = 2 * E[e], b = 2 * E[e + 1];
          if (rec[a] === MISSING || rec[b] === MISSING) continue;
          ctx.moveTo(rec[a] / U, rec[a + 1] / U);
          ctx.lineTo(rec[b] / U, rec[b + 1] / U);
          drawn.mesh++;
        }
        ctx.stroke();
      }
      // Polylines after the fixed part.
      const colours = { 1: '#fffbe6', 2: '#ffe27a', 3: '#35d0ff', 4: '#35d0ff', 5: '#ff5cf0', 6: '#ff5cf0' };
      for (let k = FIXED; k + 1 < rec.length;) {
        const layer = rec[k], n = rec[k + 1];
        const show = layer <= 2 ? L.teeth : L.eyes;
        if (show && n >= 2) {
          ctx.strokeStyle = colours[layer];
          ctx.lineWidth = lw;
          ctx.beginPath();
          ctx.moveTo(rec[k + 2] / U, rec[k + 3] / U);
          for (let j = 1; j < n; j++) ctx.lineTo(rec[k + 2 + 2 * j] / U, rec[k + 3 + 2 * j] / U);
          ctx.stroke();
          if (layer <= 2) drawn.teeth += n - 1; else drawn.eyes += n - 1;
        }
        k += 2 + 2 * n;
      }
      const ms = 2 * W, mo = 2 * W + 2 * M, lm = 2 * W + 4 * M;
      if (L.eyes) {
        for (let e = 0; e < 2; e++) {
          const p = pt(rec, lm + 2 * e), o = pt(rec, lm + 4 + 2 * e);
          ctx.lineWidth = lw;
          if (p) { ctx.strokeStyle = '#ff5cf0'; cross(ctx, p, 4 * lw); drawn.eyes++; }
          if (o) { ctx.strokeStyle = '#ffffff'; ring(ctx, o, 3 * lw); drawn.eyes++; }
        }
      }
      if (L.teeth) {
        for (let t = 0; t < 2; t++) {
          const p = pt(rec, lm + 8 + 2 * t), o = pt(rec, lm + 12 + 2 * t);
          ctx.lineWidth = lw;
          if (p) { ctx.strokeStyle = '#ffe27a'; cross(ctx, p, 4 * lw); drawn.teeth++; }
          if (o) { ctx.strokeStyle = '#ffffff'; ring(ctx, o, 3 * lw); drawn.teeth++; }
        }
      }
      if (L.residuals) {
        ctx.lineWidth = lw;
        for (let m = 0; m < M; m++) {
          const p = pt(rec, ms + 2 * m), o = pt(rec, mo + 2 * m);
          if (!p || !o) continue;
          ctx.strokeStyle = errColour(Math.hypot(p[0] - o[0], p[1] - o[1]));
          ctx.beginPath();
          ctx.moveTo(o[0], o[1]);
          ctx.lineTo(p[0], p[1]);
          ctx.stroke();
          drawn.residuals++;
        }
      }
      if (L.markers) {
        for (let m = 0; m < M; m++) {
          const p = pt(rec, ms + 2 * m), o = pt(rec, mo + 2 * m);
          if (o) { ctx.strokeStyle = '#ffffff'; ctx.lineWidth = lw * 0.8; ring(ctx, o, 2.6 * lw); }
          if (p && o) {
            ctx.fillStyle = errColour(Math.hypot(p[0] - o[0], p[1] - o[1]));
            disc(ctx, p, 1.6 * lw);
            drawn.markers++;
          } else if (p && p[0] > -50 && p[1] > -50 && p[0] < size[0] + 50 && p[1] < size[1] + 50) {
            ctx.fillStyle = 'rgba(160, 160, 160, 0.7)';
            disc(ctx, p, 1.3 * lw);
            drawn.markers++;
          }
        }
      }
    }
    // Heads-up line.
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.font = (12 * dpr) + 'px system-ui, sans-serif';
    ctx.fillStyle = 'rgba(0, 0, 0, 0.55)';
    ctx.fillRect(0, 0, cv.width, 18 * dpr);
    ctx.fillStyle = '#e8f0ff';
    const rms = meta.solves[s].marker_rms_px[c][i];
    ctx.fillText(meta.solves[s].label + '   ' + meta.cameras[c] + '   frame ' + meta.frames[i] + '   markers ' +
                 (rms === null ? 'none' : rms.toFixed(2) + ' px RMS') + (isFlagged(i) ? '   FLAGGED' : ''),
                 6 * dpr, 13 * dpr);
    api.drawn[s] = drawn;
    return drawn;
  }
  function cross(ctx, p, r) {
    ctx.beginPath();
    ctx.moveTo(p[0] - r, p[1]); ctx.lineTo(p[0] + r, p[1]);
    ctx.moveTo(p[0], p[1] - r); ctx.lineTo(p[0], p[1] + r);
    ctx.stroke();
  }
  function ring(ctx, p, r) { ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI); ctx.stroke(); }
  function disc(ctx, p, r) { ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI); ctx.fill(); }

  // ---- Plots: jaw, gaze, the selected camera's marker RMS; the current frame as a cursor. ----
  const PALETTE = ['#4ea1ff', '#ff6b6b', '#5bd68a', '#ffb84d', '#c08cff', '#4dd9e6', '#e0a0ff'];
  function plot(id, title, series, extra) {
    const cv = $(id), ctx = cv.getContext('2d');
    const w = cv.width, h = cv.height, l = 44 * dpr, r = 8 * dpr, t = 18 * dpr, b = 16 * dpr;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, w, h);
    let lo = Infinity, hi = -Infinity;
    series.forEach(function (sr) { sr.values.forEach(function (v) { if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
    if (extra && extra.threshold !== undefined) hi = Math.max(hi, extra.threshold);
    if (!(lo <= hi)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    const X = function (i) { return l + (F > 1 ? i / (F - 1) : 0) * (w - l - r); };
    const Y = function (v) { return t + (hi - v) / (hi - lo) * (h - t - b); };
    ctx.font = (11 * dpr) + 'px system-ui, sans-serif';
    ctx.fillStyle = '#aab';
    ctx.fillText(title, l, 12 * dpr);
    ctx.fillText(hi.toPrecision(3), 2, t + 8 * dpr);
    ctx.fillText(lo.toPrecision(3), 2, h - b);
    ctx.strokeStyle = '#333';
    ctx.strokeRect(l, t, w - l - r, h - t - b);
    if (extra && extra.flagged) {
      ctx.fillStyle = 'rgba(255, 80, 80, 0.35)';
      extra.flagged.forEach(function (i) { ctx.fillRect(X(i) - dpr, t, 2 * dpr, h - t - b); });
    }
    if (extra && extra.threshold !== undefined) {
      ctx.strokeStyle = '#ff6b6b';
      ctx.setLineDash([4 * dpr, 4 * dpr]);
      ctx.beginPath(); ctx.moveTo(l, Y(extra.threshold)); ctx.lineTo(w - r, Y(extra.threshold)); ctx.stroke();
    }
    let legend = l + ctx.measureText(title).width + 12 * dpr;
    series.forEach(function (sr, k) {
      ctx.strokeStyle = sr.colour || PALETTE[k % PALETTE.length];
      ctx.lineWidth = dpr;
      ctx.setLineDash(sr.dashed ? [5 * dpr, 3 * dpr] : []);
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < F; i++) {
        const v = sr.values[i];
        if (v === null || v === undefined) { pen = false; continue; }
        if (pen) ctx.lineTo(X(i), Y(v)); else ctx.moveTo(X(i), Y(v));
        pen = true;
      }
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = ctx.strokeStyle;
      ctx.fillText(sr.name, legend, 12 * dpr);
      legend += ctx.measureText(sr.name).width + 10 * dpr;
    });
    ctx.strokeStyle = '#ffffff';
    ctx.setLineDash([]);
    ctx.beginPath(); ctx.moveTo(X(state.index), t); ctx.lineTo(X(state.index), h - b); ctx.stroke();
    cv.plotX = { l: l / dpr, r: r / dpr };
  }
  function drawPlots() {
    const jaw = [], eye = [], err = [];
    meta.solves.forEach(function (sv, s) {
      const tag = S > 1 ? (s === 0 ? ' A' : ' B') : '';
      sv.jaw.forEach(function (c, k) { jaw.push({ name: c.name + tag, values: c.values, colour: PALETTE[k], dashed: s > 0 }); });
      sv.eye.forEach(function (c, k) { eye.push({ name: c.name + tag, values: c.values, colour: PALETTE[k], dashed: s > 0 }); });
      err.push({ name: 'marker RMS' + tag, values: sv.marker_rms_px[state.camera], colour: s === 0 ? '#4ea1ff' : '#ffb84d', dashed: s > 0 });
    });
    plot('p_jaw', 'jaw controls', jaw);
    plot('p_eye', 'gaze (deg)', eye);
    plot('p_err', meta.cameras[state.camera] + ' marker error (px)', err,
         { threshold: meta.thresholds.marker_rms_px, flagged: flaggedIndices });
  }

  // ---- Frames, flags, drawing. ----
  const indexOfFrame = new Map();
  meta.frames.forEach(function (f, i) { indexOfFrame.set(f, i); });
  const flaggedIndices = meta.flagged.map(function (f) { return indexOfFrame.get(f.frame); })
      .filter(function (i) { return i !== undefined; });
  const flaggedSet = new Set(flaggedIndices);
  function isFlagged(i) { return flaggedSet.has(i); }
  let pending = false;
  function scheduleDraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(function () { pending = false; drawAll(); });
  }
  function drawAll() {
    let complete = true;
    for (let s = 0; s < S; s++) {
      const d = drawView(s);
      complete = complete && d.record && (d.plate || !meta.plates);
    }
    drawPlots();
    $('slider').value = state.index;
    $('frameLabel').textContent = 'frame ' + meta.frames[state.index] + '  (' + (state.index + 1) + '/' + F + ')';
    document.querySelectorAll('#flagList li').forEach(function (li) {
      li.classList.toggle('current', Number(li.dataset.index) === state.index);
    });
    api.draws++;
    if (complete && !api.ready) {
      api.ready = true;
      api.readyMs = performance.now();
      $('info').textContent += '   shown in ' + Math.round(api.readyMs) + ' ms';
    }
    // Prefetch the next frames' plates and chunk.
    for (let k = 1; k <= 6; k++) plate(state.camera, state.index + k);
    const nb = Math.floor((state.index + meta.chunk_frames / 2) / meta.chunk_frames);
    if (nb * meta.chunk_frames < F) for (let s = 0; s < S; s++) chunk(s, state.camera, nb);
  }
  function setFrame(i) {
    state.index = Math.max(0, Math.min(F - 1, Math.round(i)));
    scheduleDraw();
  }
  function jumpFlag(dir) {
    if (!flaggedIndices.length) return;
    const sorted = flaggedIndices.slice().sort(function (a, b) { return a - b; });
    let target = dir > 0 ? sorted.find(function (i) { return i > state.index; })
                         : sorted.slice().reverse().find(function (i) { return i < state.index; });
    if (target === undefined) target = dir > 0 ? sorted[0] : sorted[sorted.length - 1];
    setFrame(target);
  }
  function setCamera(c) {
    state.camera = ((c % C) + C) % C;
    $('camera').value = String(state.camera);
    if (!state.fitted) fit();
    scheduleDraw();
  }
  function toggle(layer, on) {
    state.layers[layer] = on === undefined ? !state.layers[layer] : on;
    $('l_' + layer).checked = state.layers[layer];
    scheduleDraw();
  }
  let lastTick = 0;
  function play(now) {
    if (!state.playing) return;
    if (!lastTick) lastTick = now;
    const step = Math.floor((now - lastTick) * meta.fps / 1000);
    if (step > 0) {
      lastTick += step * 1000 / meta.fps;
      setFrame(state.index + step >= F ? 0 : state.index + step);
    }
    requestAnimationFrame(play);
  }
  function setPlaying(on) {
    state.playing = on;
    $('play').textContent = on ? 'pause' : 'play';
    lastTick = 0;
    if (on) requestAnimationFrame(play);
  }

  // ---- Controls. ----
  $('title').textContent = 'sinew review: ' + meta.shot;
  $('info').textContent = F + ' frames (' + meta.frames[0] + '\u2013' + meta.frames[F - 1] + ') at ' + meta.fps +
      ' fps, ' + C + ' camera' + (C === 1 ? '' : 's') + ', ' + meta.flagged.length + ' flagged' +
      (S > 1 ? ', A/B: ' + meta.solves[0].label + ' | ' + meta.solves[1].label : '');
  const slider = $('slider');
  slider.max = String(F - 1);
  slider.addEventListener('input', function () { setFrame(Number(slider.value)); });
  meta.cameras.forEach(function (name, c) {
    const o = document.createElement('option');
    o.value = String(c);
    o.textContent = name;
    $('camera').appendChild(o);
  });
  $('camera').addEventListener('change', function () { setCamera(Number($('camera').value)); });
  LAYERS.forEach(function (l) {
    $('l_' + l).addEventListener('change', function () { toggle(l, $('l_' + l).checked); });
  });
  $('play').addEventListener('click', function () { setPlaying(!state.playing); });
  $('prevFlag').addEventListener('click', function () { jumpFlag(-1); });
  $('nextFlag').addEventListener('click', function () { jumpFlag(1); });
  $('resetZoom').addEventListener('click', function () { fit(); scheduleDraw(); });
  $('flagTitle').textContent = 'Flagged frames (' + meta.flagged.length + ')';
  meta.flagged.slice(0, 500).forEach(function (f) {
    const i = indexOfFrame.get(f.frame);
    if (i === undefined) return;
    const li = document.createElement('li');
    li.dataset.index = String(i);
    li.textContent = f.frame + ': ' + f.why;
    li.addEventListener('click', function () {
      setFrame(i);
      const c = meta.cameras.indexOf(f.camera);
      if (c >= 0) setCamera(c);
    });
    $('flagList').appendChild(li);
  });
  document.addEventListener('keydown', function (e) {
    if (e.target && e.target.tagName === 'SELECT') return;
    const k = e.key;
    let handled = true;
    if (k === 'ArrowRight' || k === 'ArrowLeft') setFrame(state.index + (k === 'ArrowRight' ? 1 : -1) * (e.shiftKey ? 10 : 1));
    else if (k === 'Home') setFrame(0);
    else if (k === 'End') setFrame(F - 1);
    else if (k === ' ') setPlaying(!state.playing);
    else if (k === 'n') jumpFlag(1);
    else if (k === 'p') jumpFlag(-1);
    else if (k === 'c') setCamera(state.camera + 1);
    else if (k >= '1' && k <= '5') toggle(LAYERS[Number(k) - 1]);
    else if (k === '+' || k === '=') zoomAt(1.25, views[0].width / 2, views[0].height / 2);
    else if (k === '-') zoomAt(0.8, views[0].width / 2, views[0].height / 2);
    else if (k === '0') { fit(); scheduleDraw(); }
    else handled = false;
    if (handled) e.preventDefault();
  });
  views.forEach(function (cv) {
    cv.addEventListener('wheel', function (e) {
      e.preventDefault();
      const r = cv.getBoundingClientRect();
      zoomAt(Math.exp(-e.deltaY * 0.002), (e.clientX - r.left) * dpr, (e.clientY - r.top) * dpr);
    }, { passive: false });
    let drag = null;
    cv.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
    window.addEventListener('mouseup', function () { drag = null; });
    window.addEventListener('mousemove', function (e) {
      if (!drag) return;
      state.tx += (e.clientX - drag[0]) * dpr;
      state.ty += (e.clientY - drag[1]) * dpr;
      state.fitted = true;
      drag = [e.clientX, e.clientY];
      scheduleDraw();
    });
  });
  document.querySelectorAll('#plots canvas').forEach(function (cv) {
    cv.addEventListener('click', function (e) {
      const r = cv.getBoundingClientRect(), p = cv.plotX || { l: 44, r: 8 };
      const u = (e.clientX - r.left - p.l) / Math.max(1, r.width - p.l - p.r);
      setFrame(u * (F - 1));
    });
  });
  window.addEventListener('resize', resize);
  resize();
})();
)JS";

}  // namespace sinew
