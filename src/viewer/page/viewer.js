// vmdsm view: the page. Plain JavaScript, no libraries, nothing loaded from the network.
// Protocol and security model: docs/viewer.md.
'use strict';
(() => {
  const $ = (id) => document.getElementById(id);
  const token = new URLSearchParams(location.search).get('token') || '';

  // ---------------------------------------------------------------- small vector maths
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const len = (a) => Math.sqrt(dot(a, a));
  const norm = (a) => { const l = len(a); return l > 0 ? mul(a, 1 / l) : [0, 0, 1]; };
  // Rodrigues' rotation of v about unit axis k by angle a.
  const clone = (o) => JSON.parse(JSON.stringify(o));
  const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));
  const rotate = (v, k, a) => {
    const c = Math.cos(a), s = Math.sin(a);
    return add(add(mul(v, c), mul(cross(k, v), s)), mul(k, dot(k, v) * (1 - c)));
  };

  // ---------------------------------------------------------------- state
  const S = {
    ws: null, connected: false, retryMs: 500, hello: null, limits: null,
    view: null, home: null, seq: 0, pictureSeq: 0, lastKey: '', lastInteracting: false, radius: 1,
    raf: 0, pendingInteracting: false,
    framesShown: 0, lastDrawnFrame: 0, lastFrame: null, shownTimes: [], bytesWindow: [],
    lastStats: null, statsCount: 0, history: [], snapshotPending: false,
    recording: null, frameLog: [], errors: [], sceneWaits: new Map(),
  };
  // For tests and the curious: read-only view of what the page has seen.
  window.vmdsmViewer = {
    get framesShown() { return S.framesShown; },
    get lastFrame() { return S.lastFrame; },
    get frameLog() { return S.frameLog.slice(); },
    get lastStats() { return S.lastStats; },
    get statsCount() { return S.statsCount; },
    get view() { return S.view && JSON.parse(JSON.stringify(S.view)); },
    get seq() { return S.seq; },
    // seq of the last request that changed the picture: the page is up to date once a final
    // frame with seq >= pictureSeq has been shown.
    get pictureSeq() { return S.pictureSeq; },
    get connected() { return S.connected; },
    // Every error message the server sent on this page (the toast shows the last one).
    get errors() { return S.errors.slice(); },
  };

  const canvas = $('view');
  const ctx = canvas.getContext('2d');
  const stage = $('stage');

  // ---------------------------------------------------------------- formatting
  const fmtNum = (v, digits = 3) => {
    if (v === null || v === undefined || !isFinite(v)) return '—';
    const a = Math.abs(v);
    if (a >= 1e9) return (v / 1e9).toFixed(2) + 'G';
    if (a >= 1e6) return (v / 1e6).toFixed(2) + 'M';
    if (a >= 1e4) return (v / 1e3).toFixed(1) + 'k';
    if (a >= 100 || Number.isInteger(v)) return String(Math.round(v));
    return v.toPrecision(digits);
  };
  const fmtBytes = (b) => {
    if (b === null || b === undefined || b < 0) return '—';
    if (b >= 1 << 30) return (b / (1 << 30)).toFixed(2) + ' GiB';
    if (b >= 1 << 20) return (b / (1 << 20)).toFixed(1) + ' MiB';
    if (b >= 1 << 10) return (b / (1 << 10)).toFixed(0) + ' KiB';
    return b + ' B';
  };
  const fmtIso = (v) => {
    const r = S.hello ? S.hello.dataset.valueMax - S.hello.dataset.valueMin : 1;
    const d = r >= 1000 ? 0 : r >= 10 ? 1 : r >= 1 ? 2 : 4;
    return v.toFixed(d);
  };

  let toastTimer = 0;
  const toast = (msg) => {
    const t = $('toast');
    t.textContent = msg;
    t.classList.add('show');
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => t.classList.remove('show'), 4500);
  };
  const setStatus = (text, cls) => {
    $('status').textContent = text;
    $('dot').className = 'dot ' + (cls || '');
  };

  // ---------------------------------------------------------------- connection
  function connect() {
    const ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.binaryType = 'arraybuffer';
    S.ws = ws;
    let opened = false;
    setStatus('connecting…', 'busy');
    ws.onopen = () => { opened = true; S.connected = true; S.retryMs = 500; setStatus('connected', 'ok'); };
    ws.onclose = () => {
      S.connected = false;
      if (S.ws !== ws) return;
      setStatus(opened ? 'disconnected — reconnecting…' : 'cannot connect — retrying…', 'bad');
      setTimeout(connect, S.retryMs);
      S.retryMs = Math.min(5000, S.retryMs * 2);
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === 'string') onText(ev.data);
      else onBinary(ev.data);
    };
  }

  function send(obj) {
    if (S.ws && S.ws.readyState === WebSocket.OPEN) S.ws.send(JSON.stringify(obj));
  }

  function onText(text) {
    let m;
    try { m = JSON.parse(text); } catch (e) { return; }
    if (m.type === 'hello') onHello(m);
    else if (m.type === 'stats') onStats(m);
    else if (m.type === 'scene') {
      const w = S.sceneWaits.get(m.seq);
      if (w) { S.sceneWaits.delete(m.seq); w(m.scene); }
    }
    else if (m.type === 'error') {
      S.errors.push(m.message);
      toast(m.message);
      if (m.seq !== null && m.seq !== undefined && S.snapshotPending) { S.snapshotPending = false; $('save').disabled = false; }
    }
  }

  function onBinary(buf) {
    if (buf.byteLength < 4) return;
    const dv = new DataView(buf);
    const n = dv.getUint32(0, true);
    if (4 + n > buf.byteLength) return;
    let header;
    try { header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n))); } catch (e) { return; }
    const image = new Uint8Array(buf, 4 + n);
    if (header.type === 'snapshot') { saveSnapshot(header, image); return; }
    if (header.type !== 'frame') return;
    const blob = new Blob([image], { type: 'image/jpeg' });
    S.bytesWindow.push([performance.now(), buf.byteLength]);
    createImageBitmap(blob).then((bmp) => {
      if (header.frame <= S.lastDrawnFrame) { bmp.close(); return; }
      S.lastDrawnFrame = header.frame;
      ctx.imageSmoothingEnabled = true;
      ctx.imageSmoothingQuality = 'high';
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      ctx.drawImage(bmp, 0, 0, canvas.width, canvas.height);
      bmp.close();
      S.framesShown++;
      S.lastFrame = header;
      S.frameLog.push(header);
      if (S.frameLog.length > 200) S.frameLog.shift();
      S.shownTimes.push(performance.now());
      $('res').textContent = `${header.width}×${header.height}` +
        (header.final ? '' : `  preview ${Math.round(header.scale * 100)}%`);
      setStatus(header.final ? 'connected' : 'refining…', header.final ? 'ok' : 'busy');
    }).catch(() => {});
  }

  function onHello(m) {
    S.hello = m;
    S.limits = m.limits;
    const d = m.dataset;
    $('dsname').textContent = d.name;
    $('dsinfo').textContent = `${d.dims.join(' × ')} ${d.voxelType} · values ${fmtNum(d.valueMin)} … ${fmtNum(d.valueMax)}`;
    $('source').textContent = 'renderer: ' + m.source;
    $('vmin').textContent = fmtNum(d.valueMin);
    $('vmax').textContent = fmtNum(d.valueMax);
    const iso = $('iso');
    iso.min = d.valueMin;
    iso.max = d.valueMax;
    iso.step = (d.valueMax - d.valueMin) / 1000 || 'any';
    // Only data sets with several timesteps get the timestep slider.
    $('timeSection').classList.toggle('hidden', !(d.timesteps > 1));
    $('timestep').max = Math.max(0, d.timesteps - 1);
    const ext = d.dims.map((n, i) => Math.max(1, n - 1) * d.spacing[i]);
    S.radius = 0.5 * len(ext);
    S.home = JSON.parse(JSON.stringify(m.view));
    if (!S.view) S.view = JSON.parse(JSON.stringify(m.view));
    // A view kept across a reconnect must still fit this server's limits.
    S.view.isovalue = Math.min(d.valueMax, Math.max(d.valueMin, S.view.isovalue));
    S.view.timestep = Math.min(Math.max(0, d.timesteps - 1), S.view.timestep);
    for (const f of S.view.surfaces) f.isovalue = clamp(f.isovalue, d.valueMin, d.valueMax);
    // The renderer's colour maps, sent by the server (the page keeps no list of its own).
    S.colormaps = new Map((m.colormaps || []).map((c) => [c.name, c.points]));
    const sel = $('tfMap');
    sel.textContent = '';
    for (const name of S.colormaps.keys()) {
      const o = document.createElement('option');
      o.value = name;
      o.textContent = name;
      sel.append(o);
    }
    if (!S.colormaps.has(S.view.transfer_function.colormap)) S.view.transfer_function = clone(m.view.transfer_function);
    $('dvrStep').min = m.limits.minDvrStep;
    $('dvrStep').max = m.limits.maxDvrStep;
    syncControls();
    drawHistogram();
    resize();
    S.lastKey = '';  // a new connection needs the view again
    requestSend(false);
  }

  // ---------------------------------------------------------------- sending views
  function frameSize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(16, stage.clientWidth * dpr), h = Math.max(16, stage.clientHeight * dpr);
    const lim = S.limits || { maxWidth: 1920, maxHeight: 1200 };
    const s = Math.min(1, lim.maxWidth / w, lim.maxHeight / h);
    return [Math.max(16, Math.round(w * s)), Math.max(16, Math.round(h * s))];
  }

  function requestSend(interacting) {
    if (!S.view) return;
    // A resting (non-interacting) request wins over an interacting one in the same frame.
    S.pendingInteracting = S.raf ? (S.pendingInteracting && interacting) : interacting;
    if (S.raf) return;
    S.raf = requestAnimationFrame(() => {
      S.raf = 0;
      const [w, h] = frameSize();
      S.view.width = w;
      S.view.height = h;
      // Send only what the server needs: a new picture, or the end of a drag (to refine).
      const key = JSON.stringify(S.view);
      const interacting = S.pendingInteracting;
      const changed = key !== S.lastKey;
      if (!changed && (interacting || !S.lastInteracting)) return;
      S.lastKey = key;
      S.lastInteracting = interacting;
      const msg = Object.assign({ type: 'view', seq: ++S.seq, interacting }, S.view);
      if (changed) S.pictureSeq = S.seq;
      send(msg);
      if (S.recording && changed) recordFrame();
    });
  }

  // ---------------------------------------------------------------- camera
  function orthoUp(c) {
    const f = norm(sub(c.target, c.eye));
    const r = norm(cross(f, c.up));
    c.up = norm(cross(r, f));
  }
  function orbit(dx, dy) {
    const c = S.view.camera;
    const k = 2.6 / Math.max(200, stage.clientHeight);
    let d = sub(c.eye, c.target);
    const up = norm(c.up);
    d = rotate(d, up, -dx * k);
    const right = norm(cross(mul(d, -1), up));
    d = rotate(d, right, -dy * k);
    c.up = rotate(up, right, -dy * k);
    c.eye = add(c.target, d);
    orthoUp(c);
  }
  function pan(dx, dy) {
    const c = S.view.camera;
    const dist = len(sub(c.eye, c.target));
    const perPx = 2 * dist * Math.tan(c.fovy * Math.PI / 360) / Math.max(1, stage.clientHeight);
    const f = norm(sub(c.target, c.eye));
    const r = norm(cross(f, c.up));
    const u = cross(r, f);
    const delta = add(mul(r, -dx * perPx), mul(u, dy * perPx));
    c.eye = add(c.eye, delta);
    c.target = add(c.target, delta);
  }
  function zoom(factor) {
    const c = S.view.camera;
    const d = sub(c.eye, c.target);
    const l = Math.min(S.radius * 40, Math.max(S.radius * 0.02, len(d) * factor));
    c.eye = add(c.target, mul(norm(d), l));
  }

  // Pointer input: mouse, pen and touch through Pointer Events.
  const pointers = new Map();
  let dragMode = null, lastPinch = null;
  stage.addEventListener('contextmenu', (e) => e.preventDefault());
  stage.addEventListener('pointerdown', (e) => {
    if (!S.view) return;
    stage.setPointerCapture(e.pointerId);
    stage.focus({ preventScroll: true });
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (pointers.size === 1) {
      dragMode = (e.button === 2 || e.button === 1 || e.shiftKey || e.ctrlKey || e.metaKey) ? 'pan' : 'orbit';
    } else {
      dragMode = 'pinch';
      lastPinch = pinchState();
    }
    stage.classList.add('dragging');
    e.preventDefault();
  });
  stage.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p || !S.view) return;
    const dx = e.clientX - p.x, dy = e.clientY - p.y;
    p.x = e.clientX; p.y = e.clientY;
    if (dragMode === 'pinch' && pointers.size >= 2) {
      const now = pinchState();
      if (lastPinch && now.d > 0) {
        zoom(lastPinch.d / now.d);
        pan(now.x - lastPinch.x, now.y - lastPinch.y);
      }
      lastPinch = now;
    } else if (dragMode === 'orbit') orbit(dx, dy);
    else if (dragMode === 'pan') pan(dx, dy);
    else return;
    requestSend(true);
  });
  const endPointer = (e) => {
    if (!pointers.delete(e.pointerId)) return;
    if (pointers.size === 0) {
      dragMode = null;
      stage.classList.remove('dragging');
      requestSend(false);
    } else if (pointers.size === 1) {
      dragMode = 'orbit';
      lastPinch = null;
    }
  };
  stage.addEventListener('pointerup', endPointer);
  stage.addEventListener('pointercancel', endPointer);
  function pinchState() {
    const ps = [...pointers.values()];
    const a = ps[0], b = ps[1];
    return { d: Math.hypot(a.x - b.x, a.y - b.y), x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
  }

  // Wheel: mouse wheel and two-finger scroll zoom; a touchpad pinch arrives as ctrl+wheel; shift pans.
  let wheelTimer = 0;
  stage.addEventListener('wheel', (e) => {
    if (!S.view) return;
    e.preventDefault();
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? 400 : 1;
    const dx = e.deltaX * unit, dy = e.deltaY * unit;
    if (e.shiftKey) pan(-dx || -dy, e.deltaX ? -dy : 0);
    else zoom(Math.exp(dy * (e.ctrlKey ? 0.01 : 0.0015)));
    requestSend(true);
    clearTimeout(wheelTimer);
    wheelTimer = setTimeout(() => requestSend(false), 160);
  }, { passive: false });

  stage.addEventListener('keydown', (e) => {
    if (!S.view) return;
    const step = 24;
    let handled = true;
    switch (e.key) {
      case 'ArrowLeft': orbit(-step, 0); break;
      case 'ArrowRight': orbit(step, 0); break;
      case 'ArrowUp': orbit(0, -step); break;
      case 'ArrowDown': orbit(0, step); break;
      case '+': case '=': zoom(0.9); break;
      case '-': case '_': zoom(1 / 0.9); break;
      case 'r': case 'R': resetView(); return;
      default: handled = false;
    }
    if (handled) { e.preventDefault(); requestSend(false); }
  });

  // The camera (and the timestep) of the initial view; everything else stays as it is.
  function resetView() {
    if (!S.home) return;
    S.view.camera = clone(S.home.camera);
    S.view.timestep = S.home.timestep;
    syncControls();
    requestSend(false);
  }

  // ---------------------------------------------------------------- controls
  function syncControls() {
    const v = S.view;
    $('iso').value = v.isovalue;
    $('timestep').value = v.timestep;
    $('tsValue').textContent = String(v.timestep);
    $('isoValue').textContent = fmtIso(v.isovalue);
    for (const b of $('mode').children) b.classList.toggle('on', b.dataset.v === v.mode);
    for (const b of $('diag').children) b.classList.toggle('on', b.dataset.v === v.diagnostic);
    $('fxShadows').checked = v.effects.shadows;
    $('fxHighlights').checked = v.effects.phong;
    $('fxDepth').checked = v.effects.depth_cue;
    // MIP and DVR have no surface effects: the toggles keep their state for the isosurface but
    // are off limits meanwhile (the server ignores them in those modes).
    const iso = v.mode === 'iso';
    for (const id of ['fxShadows', 'fxHighlights', 'fxDepth']) {
      $(id).disabled = !iso;
      $(id).parentElement.classList.toggle('inapplicable', !iso);
    }
    $('histWrap').style.opacity = iso ? '1' : '0.45';
    $('surfSection').style.opacity = iso ? '1' : '0.45';
    syncSurfaces();
    $('tfSection').classList.toggle('hidden', iso);
    $('dvrSection').classList.toggle('hidden', v.mode !== 'dvr');
    $('tfMap').value = v.transfer_function.colormap;
    const win = tfWindow();
    if (win) {
      $('winLabel').textContent = v.mode === 'mip' ? 'MIP window' : 'DVR window';
      if (document.activeElement !== $('winLo')) $('winLo').value = +win[0].toPrecision(6);
      if (document.activeElement !== $('winHi')) $('winHi').value = +win[1].toPrecision(6);
    }
    $('dvrStep').value = v.dvr.step;
    $('dvrStepValue').textContent = v.dvr.step.toFixed(2);
    for (const b of $('dvrMethod').children) b.classList.toggle('on', b.dataset.v === v.dvr.method);
    $('dvrShading').checked = v.dvr.shading;
    drawHistogram();
    drawTf();
  }

  $('iso').addEventListener('input', () => {
    if (!S.view) return;
    S.view.isovalue = Number($('iso').value);
    $('isoValue').textContent = fmtIso(S.view.isovalue);
    drawHistogram();
    requestSend(true);
  });
  $('iso').addEventListener('change', () => requestSend(false));
  $('timestep').addEventListener('input', () => {
    if (!S.view) return;
    S.view.timestep = Number($('timestep').value);
    $('tsValue').textContent = String(S.view.timestep);
    requestSend(true);
  });
  $('timestep').addEventListener('change', () => requestSend(false));
  const segment = (id, apply) => {
    $(id).addEventListener('click', (e) => {
      const b = e.target.closest('button');
      if (!b || !S.view) return;
      apply(b.dataset.v);
      syncControls();
      requestSend(false);
    });
  };
  segment('mode', (v) => { S.view.mode = v; });
  segment('diag', (v) => { S.view.diagnostic = v; });
  // The names of the server's view state (render/view_json.h), the same as in scene files.
  const fx = { fxShadows: 'shadows', fxHighlights: 'phong', fxDepth: 'depth_cue' };
  for (const [id, key] of Object.entries(fx)) {
    $(id).addEventListener('change', () => {
      if (!S.view) return;
      S.view.effects[key] = $(id).checked;
      requestSend(false);
    });
  }
  $('reset').addEventListener('click', resetView);
  segment('dvrMethod', (v) => { S.view.dvr.method = v; });
  $('dvrStep').addEventListener('input', () => {
    if (!S.view) return;
    S.view.dvr.step = Number($('dvrStep').value);
    $('dvrStepValue').textContent = S.view.dvr.step.toFixed(2);
    requestSend(true);
  });
  $('dvrStep').addEventListener('change', () => requestSend(false));
  $('dvrShading').addEventListener('change', () => {
    if (!S.view) return;
    S.view.dvr.shading = $('dvrShading').checked;
    requestSend(false);
  });
  $('tfMap').addEventListener('change', () => {
    if (!S.view) return;
    S.view.transfer_function.colormap = $('tfMap').value;
    drawTf();
    requestSend(false);
  });
  // The window of the mode shown: MIP and DVR each keep their own (the scene's mip.window and
  // dvr.window); the transfer function's positions are fractions of it.
  function tfWindow() {
    if (!S.view) return null;
    return S.view.mode === 'mip' ? S.view.mip.window : S.view.dvr.window;
  }
  function setWindow(lo, hi, interacting) {
    const d = S.hello.dataset;
    const range = (d.valueMax - d.valueMin) || 1;
    // The server's rule: inside the data range widened by its width, lo < hi by a margin.
    lo = clamp(lo, d.valueMin - range, d.valueMax + range);
    hi = clamp(hi, d.valueMin - range, d.valueMax + range);
    const gap = range * 1e-3;
    if (!(hi - lo >= gap)) { if (lo + gap <= d.valueMax + range) hi = lo + gap; else lo = hi - gap; }
    const w = tfWindow();
    w[0] = lo;
    w[1] = hi;
    syncControls();
    requestSend(interacting);
  }
  for (const id of ['winLo', 'winHi']) {
    $(id).addEventListener('change', () => {
      const w = tfWindow();
      if (!w) return;
      const lo = Number($('winLo').value), hi = Number($('winHi').value);
      if (!isFinite(lo) || !isFinite(hi)) { syncControls(); return; }
      setWindow(lo, hi, false);
    });
  }
  $('winReset').addEventListener('click', () => {
    if (!S.hello || !tfWindow()) return;
    setWindow(S.hello.dataset.valueMin, S.hello.dataset.valueMax, false);
  });

  // ---------------------------------------------------------------- surfaces
  // The first surface is the slider's (view.isovalue); the added ones (view.surfaces, at most 7)
  // each have a colour, an isovalue slider and a remove button. Colours are the renderer's
  // linear RGB in [0, 1], shown through the colour input's hex.
  const surfPalette = [[0.36, 0.62, 0.95], [0.45, 0.85, 0.45], [0.92, 0.42, 0.62], [0.95, 0.85, 0.35],
                       [0.55, 0.45, 0.95], [0.35, 0.85, 0.85], [0.95, 0.55, 0.35]];
  const toHex = (c) => '#' + c.map((v) => Math.round(clamp(v, 0, 1) * 255).toString(16).padStart(2, '0')).join('');
  const fromHex = (h) => [1, 3, 5].map((i) => +(parseInt(h.slice(i, i + 2), 16) / 255).toFixed(4));
  const MAX_ADDED = 7;
  function syncSurfaces() {
    const list = $('surfList');
    const fs = S.view.surfaces;
    const d = S.hello ? S.hello.dataset : { valueMin: 0, valueMax: 1 };
    while (list.children.length > fs.length) list.lastChild.remove();
    while (list.children.length < fs.length) {
      const row = document.createElement('div');
      row.className = 'surf';
      const col = document.createElement('input');
      col.type = 'color';
      col.setAttribute('aria-label', 'Surface colour');
      const iso = document.createElement('input');
      iso.type = 'range';
      iso.setAttribute('aria-label', 'Surface isovalue');
      const out = document.createElement('output');
      const rm = document.createElement('button');
      rm.className = 'btn';
      rm.textContent = '×';
      rm.title = 'remove this surface';
      row.append(col, iso, out, rm);
      list.append(row);
      const index = () => [...list.children].indexOf(row);
      col.addEventListener('input', () => {
        S.view.surfaces[index()].color = fromHex(col.value);
        drawHistogram();
        requestSend(false);
      });
      iso.addEventListener('input', () => {
        const f = S.view.surfaces[index()];
        f.isovalue = Number(iso.value);
        out.textContent = fmtIso(f.isovalue);
        drawHistogram();
        requestSend(true);
      });
      iso.addEventListener('change', () => requestSend(false));
      rm.addEventListener('click', () => {
        S.view.surfaces.splice(index(), 1);
        syncControls();
        requestSend(false);
      });
    }
    fs.forEach((f, i) => {
      const [col, iso, out] = list.children[i].children;
      if (document.activeElement !== col) col.value = toHex(f.color);
      iso.min = d.valueMin;
      iso.max = d.valueMax;
      iso.step = (d.valueMax - d.valueMin) / 1000 || 'any';
      if (document.activeElement !== iso) iso.value = f.isovalue;
      out.textContent = fmtIso(f.isovalue);
    });
    $('addSurface').disabled = fs.length >= MAX_ADDED;
  }
  $('addSurface').addEventListener('click', () => {
    if (!S.view || !S.hello || S.view.surfaces.length >= MAX_ADDED) return;
    const d = S.hello.dataset;
    // Halfway from the last surface's isovalue to the top of the data range.
    const last = S.view.surfaces.length ? S.view.surfaces[S.view.surfaces.length - 1].isovalue : S.view.isovalue;
    const iso = +(last + 0.5 * (d.valueMax - last)).toFixed(6);
    S.view.surfaces.push({ isovalue: clamp(iso, d.valueMin, d.valueMax), color: surfPalette[S.view.surfaces.length % surfPalette.length].slice() });
    syncControls();
    requestSend(false);
  });

  // ---------------------------------------------------------------- histogram
  function drawHistogram() {
    const c = $('hist');
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(c.clientWidth * dpr)), h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const g = c.getContext('2d');
    g.clearRect(0, 0, w, h);
    if (!S.hello) return;
    const counts = S.hello.histogram.counts;
    const n = counts.length;
    let max = 0;
    for (const v of counts) max = Math.max(max, Math.log1p(v));
    const d = S.hello.dataset;
    const isoX = S.view ? (S.view.isovalue - d.valueMin) / ((d.valueMax - d.valueMin) || 1) * w : -1;
    const pad = 4 * dpr;
    const grad = g.createLinearGradient(0, pad, 0, h);
    grad.addColorStop(0, 'rgba(98,182,222,0.95)');
    grad.addColorStop(1, 'rgba(98,182,222,0.15)');
    const gradHi = g.createLinearGradient(0, pad, 0, h);
    gradHi.addColorStop(0, 'rgba(240,163,94,0.95)');
    gradHi.addColorStop(1, 'rgba(240,163,94,0.18)');
    for (let i = 0; i < n; i++) {
      const x0 = Math.floor(i / n * w), x1 = Math.ceil((i + 1) / n * w);
      const bh = max > 0 ? Math.log1p(counts[i]) / max * (h - pad) : 0;
      g.fillStyle = x0 >= isoX ? gradHi : grad;
      g.fillRect(x0, h - bh, Math.max(1, x1 - x0), bh);
    }
    // A marker per added surface, in its colour.
    if (S.view) {
      for (const f of S.view.surfaces) {
        const x = (f.isovalue - d.valueMin) / ((d.valueMax - d.valueMin) || 1) * w;
        g.fillStyle = toHex(f.color);
        g.fillRect(Math.round(x) - dpr, 0, 2 * dpr, h);
        g.beginPath();
        g.moveTo(x - 4 * dpr, 0); g.lineTo(x + 4 * dpr, 0); g.lineTo(x, 5 * dpr);
        g.closePath();
        g.fill();
      }
    }
    if (isoX >= 0) {
      g.fillStyle = '#fff';
      g.fillRect(Math.round(isoX) - dpr, 0, 2 * dpr, h);
      g.beginPath();
      g.moveTo(isoX - 5 * dpr, 0); g.lineTo(isoX + 5 * dpr, 0); g.lineTo(isoX, 6 * dpr);
      g.closePath();
      g.fill();
    }
  }

  // ---------------------------------------------------------------- transfer-function editor
  // Over the value histogram: the window's bar at the top (drag its ends to move them, its middle
  // to move both), the opacity curve in the colour map's colours, and its control points. Click
  // adds a point, drag moves one, double-click or right-click removes one (the ends at 0 and 1
  // move only up and down and stay). Positions are fractions of the window, opacity 0 at the
  // bottom to 1 at the top; the server checks the same rules again (view_state.h).
  const TF_PAD = 10, TF_BAR = 9;
  function tfGeom() {
    const c = $('tf');
    const dpr = window.devicePixelRatio || 1;
    const d = S.hello.dataset;
    const w = tfWindow();
    const lo = Math.min(d.valueMin, w[0]), hi = Math.max(d.valueMax, w[1]);
    const W = c.clientWidth, H = c.clientHeight;
    const top = TF_BAR + 4, bottom = H - 4;
    return {
      c, dpr, W, H, top, bottom, lo, hi,
      vx: (v) => (v - lo) / ((hi - lo) || 1) * W,
      xv: (x) => lo + x / (W || 1) * (hi - lo),
      // A control point's position in CSS pixels, and back.
      px: (p) => [(w[0] + p[0] * (w[1] - w[0]) - lo) / ((hi - lo) || 1) * W, bottom - p[1] * (bottom - top)],
      tx: (x) => (lo + x / (W || 1) * (hi - lo) - w[0]) / ((w[1] - w[0]) || 1),
      ty: (y) => clamp((bottom - y) / ((bottom - top) || 1), 0, 1),
    };
  }
  function colormapAt(t) {
    const pts = S.colormaps && S.colormaps.get(S.view.transfer_function.colormap);
    if (!pts || !pts.length) return [t, t, t];
    t = clamp(t, 0, 1);
    for (let i = 1; i < pts.length; i++) {
      if (t <= pts[i][0]) {
        const a = pts[i - 1], b = pts[i];
        const f = (t - a[0]) / ((b[0] - a[0]) || 1);
        return [0, 1, 2].map((k) => a[k + 1] + (b[k + 1] - a[k + 1]) * f);
      }
    }
    const l = pts[pts.length - 1];
    return [l[1], l[2], l[3]];
  }
  const rgb = (c, a = 1) => `rgba(${c.map((v) => Math.round(clamp(v, 0, 1) * 255)).join(',')},${a})`;
  function drawTf() {
    const c = $('tf');
    if (!S.hello || !S.view || $('tfSection').classList.contains('hidden')) return;
    const G = tfGeom();
    const dpr = G.dpr;
    const w = Math.max(1, Math.round(G.W * dpr)), h = Math.max(1, Math.round(G.H * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, G.W, G.H);
    const counts = S.hello.histogram.counts;
    const hmin = S.hello.histogram.min, hmax = S.hello.histogram.max;
    let max = 0;
    for (const v of counts) max = Math.max(max, Math.log1p(v));
    g.fillStyle = 'rgba(127,138,153,0.35)';
    for (let i = 0; i < counts.length; i++) {
      const x0 = G.vx(hmin + i / counts.length * (hmax - hmin)), x1 = G.vx(hmin + (i + 1) / counts.length * (hmax - hmin));
      const bh = max > 0 ? Math.log1p(counts[i]) / max * (G.bottom - G.top) : 0;
      g.fillRect(x0, G.bottom - bh, Math.max(1, x1 - x0), bh);
    }
    const win = tfWindow();
    const wx0 = G.vx(win[0]), wx1 = G.vx(win[1]);
    // The window bar, in the colour map.
    const grad = g.createLinearGradient(wx0, 0, wx1, 0);
    for (let i = 0; i <= 16; i++) grad.addColorStop(i / 16, rgb(colormapAt(i / 16)));
    g.fillStyle = grad;
    g.fillRect(wx0, 1, Math.max(1, wx1 - wx0), TF_BAR - 2);
    g.fillStyle = '#fff';
    g.fillRect(wx0 - 1, 0, 2, TF_BAR);
    g.fillRect(wx1 - 1, 0, 2, TF_BAR);
    g.strokeStyle = 'rgba(255,255,255,0.18)';
    g.setLineDash([3, 3]);
    g.beginPath(); g.moveTo(wx0, TF_BAR); g.lineTo(wx0, G.H); g.moveTo(wx1, TF_BAR); g.lineTo(wx1, G.H); g.stroke();
    g.setLineDash([]);
    // The opacity curve, filled with the colours it gives, then its points.
    const pts = S.view.transfer_function.opacity;
    const fill = g.createLinearGradient(wx0, 0, wx1, 0);
    for (let i = 0; i <= 16; i++) fill.addColorStop(i / 16, rgb(colormapAt(i / 16), 0.55));
    g.beginPath();
    g.moveTo(G.px(pts[0])[0], G.bottom);
    for (const p of pts) { const [x, y] = G.px(p); g.lineTo(x, y); }
    g.lineTo(G.px(pts[pts.length - 1])[0], G.bottom);
    g.closePath();
    g.fillStyle = fill;
    g.fill();
    g.beginPath();
    pts.forEach((p, i) => { const [x, y] = G.px(p); if (i) g.lineTo(x, y); else g.moveTo(x, y); });
    g.strokeStyle = '#e8ecf2';
    g.lineWidth = 1.5;
    g.stroke();
    pts.forEach((p, i) => {
      const [x, y] = G.px(p);
      g.beginPath();
      g.arc(x, y, i === tfDrag.index ? 5 : 4, 0, 2 * Math.PI);
      g.fillStyle = rgb(colormapAt(p[0]));
      g.fill();
      g.strokeStyle = '#fff';
      g.lineWidth = 1.2;
      g.stroke();
    });
    $('tfMin').textContent = fmtNum(G.lo);
    $('tfMax').textContent = fmtNum(G.hi);
    $('tfInfo').textContent = `${pts.length} points`;
  }
  const tfDrag = { index: -1, what: null, pointer: null, grab: 0 };
  function tfHit(e) {
    const G = tfGeom();
    const r = G.c.getBoundingClientRect();
    const x = e.clientX - r.left, y = e.clientY - r.top;
    const pts = S.view.transfer_function.opacity;
    let best = -1, bestD = 9;
    pts.forEach((p, i) => {
      const [px, py] = G.px(p);
      const dd = Math.hypot(px - x, py - y);
      if (dd < bestD) { bestD = dd; best = i; }
    });
    return { G, x, y, point: best };
  }
  // Moves point i to canvas (x, y): between its neighbours, the ends fixed at 0 and 1.
  function tfMove(G, i, x, y) {
    const pts = S.view.transfer_function.opacity;
    const eps = 1e-3;
    let t = G.tx(x);
    if (i === 0) t = 0;
    else if (i === pts.length - 1) t = 1;
    else t = clamp(t, pts[i - 1][0] + eps, pts[i + 1][0] - eps);
    pts[i] = [+t.toFixed(5), +G.ty(y).toFixed(4)];
  }
  $('tf').addEventListener('pointerdown', (e) => {
    if (!S.view || !S.hello || e.button === 2) return;
    const { G, x, y, point } = tfHit(e);
    const win = tfWindow();
    const wx0 = G.vx(win[0]), wx1 = G.vx(win[1]);
    tfDrag.pointer = e.pointerId;
    if (point >= 0) {
      tfDrag.what = 'point';
      tfDrag.index = point;
    } else if (y <= TF_BAR + 2 && Math.abs(x - wx0) <= 6) {
      tfDrag.what = 'lo';
    } else if (y <= TF_BAR + 2 && Math.abs(x - wx1) <= 6) {
      tfDrag.what = 'hi';
    } else if (y <= TF_BAR + 2 && x > wx0 && x < wx1) {
      tfDrag.what = 'window';
      tfDrag.grab = G.xv(x);
    } else {
      // A new point where the click is, if it falls inside the window and the list has room.
      const pts = S.view.transfer_function.opacity;
      const t = G.tx(x);
      if (!(t > 0 && t < 1) || pts.length >= S.limits.maxTfPoints) { tfDrag.pointer = null; return; }
      let i = pts.findIndex((p) => p[0] > t);
      if (i <= 0) { tfDrag.pointer = null; return; }
      if (t - pts[i - 1][0] < 2e-3 || pts[i][0] - t < 2e-3) { tfDrag.pointer = null; return; }
      pts.splice(i, 0, [t, 0]);
      tfMove(G, i, x, y);
      tfDrag.what = 'point';
      tfDrag.index = i;
      requestSend(true);
    }
    $('tf').setPointerCapture(e.pointerId);
    drawTf();
    e.preventDefault();
  });
  $('tf').addEventListener('pointermove', (e) => {
    if (tfDrag.pointer !== e.pointerId || !S.view) return;
    const { G, x, y } = tfHit(e);
    const win = tfWindow();
    if (tfDrag.what === 'point') tfMove(G, tfDrag.index, x, y);
    else if (tfDrag.what === 'lo') { setWindow(Math.min(G.xv(x), win[1]), win[1], true); return; }
    else if (tfDrag.what === 'hi') { setWindow(win[0], Math.max(G.xv(x), win[0]), true); return; }
    else if (tfDrag.what === 'window') {
      const dv = G.xv(x) - tfDrag.grab;
      tfDrag.grab = G.xv(x);
      setWindow(win[0] + dv, win[1] + dv, true);
      return;
    }
    drawTf();
    requestSend(true);
  });
  const tfEnd = (e) => {
    if (tfDrag.pointer !== e.pointerId) return;
    tfDrag.pointer = null;
    tfDrag.what = null;
    tfDrag.index = -1;
    drawTf();
    requestSend(false);
  };
  $('tf').addEventListener('pointerup', tfEnd);
  $('tf').addEventListener('pointercancel', tfEnd);
  const tfRemove = (e) => {
    e.preventDefault();
    if (!S.view) return;
    const { point } = tfHit(e);
    const pts = S.view.transfer_function.opacity;
    if (point <= 0 || point >= pts.length - 1) return;  // the ends stay
    pts.splice(point, 1);
    drawTf();
    requestSend(false);
  };
  $('tf').addEventListener('dblclick', tfRemove);
  $('tf').addEventListener('contextmenu', tfRemove);

  // ---------------------------------------------------------------- statistics
  const nodeColours = ['#f0a35e', '#62b6de', '#9bd36f', '#d877c8', '#e6d15c', '#7f8cf0', '#f07a7a', '#5fd3c4'];
  function onStats(m) {
    S.lastStats = m;
    S.statsCount++;
    $('sRender').textContent = m.renderMs.toFixed(1) + ' ms';
    $('sFrames').textContent = String(m.frame);
    $('sCancelled').textContent = String(m.cancelled);
    $('sCells').textContent = fmtNum(m.cells);
    const tb = $('nodes').tBodies[0];
    while (tb.rows.length > m.nodes.length) tb.deleteRow(-1);
    m.nodes.forEach((nd, i) => {
      const row = tb.rows[i] || tb.insertRow();
      while (row.cells.length < 5) row.insertCell();
      row.cells[0].textContent = '';
      const sw = document.createElement('span');
      sw.className = 'sw-color';
      sw.style.background = nodeColours[i % nodeColours.length];
      row.cells[0].append(sw, document.createTextNode(nd.name));
      row.cells[1].textContent = fmtNum(nd.accesses);
      row.cells[2].textContent = nd.hitRate === null ? '—' : (nd.hitRate * 100).toFixed(1) + '%';
      row.cells[3].textContent = fmtNum(nd.faults);
      // Bytes per second while the frame rendered (the frame's bytes in the tooltip).
      const secs = m.renderMs > 0 ? m.renderMs / 1000 : 0;
      row.cells[4].textContent = nd.bytesIn === null ? '—' : secs > 0 ? fmtBytes(Math.round(nd.bytesIn / secs)) + '/s' : fmtBytes(nd.bytesIn);
      row.cells[4].title = nd.bytesIn === null ? '' : fmtBytes(nd.bytesIn) + ' this frame';
    });
  }

  // Sampled 4 times a second, so the plots advance (and show idle time) even without frames.
  function sample() {
    const now = performance.now();
    while (S.shownTimes.length && now - S.shownTimes[0] > 1000) S.shownTimes.shift();
    while (S.bytesWindow.length && now - S.bytesWindow[0][0] > 1000) S.bytesWindow.shift();
    const fps = S.shownTimes.length;
    const bps = S.bytesWindow.reduce((a, b) => a + b[1], 0);
    const resting = fps === 0 && S.lastFrame && S.lastFrame.final;
    $('sFps').textContent = resting ? 'idle' : fps + ' fps';
    $('pFpsNow').textContent = String(fps);
    $('sStream').textContent = fmtBytes(bps) + '/s';
    const st = S.lastStats;
    const fresh = st && st !== S.lastSampledStats;
    S.lastSampledStats = st;
    const useBytes = st && st.nodes.some((n) => n.bytesIn !== null);
    const nodes = st ? st.nodes.map((n) => (fresh ? (useBytes ? n.bytesIn : n.accesses) : 0)) : [];
    S.history.push({ t: now, fps, nodes });
    while (S.history.length && now - S.history[0].t > 60000) S.history.shift();
    $('pNodeLabel').textContent = useBytes ? 'bytes in / frame per node' : 'accesses / frame per node';
    $('pNodeNow').textContent = st ? (useBytes ? fmtBytes(st.nodes.reduce((a, n) => a + (n.bytesIn || 0), 0))
                                               : fmtNum(st.nodes.reduce((a, n) => a + (n.accesses || 0), 0))) : '';
    plot($('plotFps'), [S.history.map((h) => h.fps)], ['#f0a35e'], now);
    const series = [];
    const width = Math.max(0, ...S.history.map((h) => h.nodes.length));
    for (let i = 0; i < width; i++) series.push(S.history.map((h) => h.nodes[i] || 0));
    plot($('plotNodes'), series, nodeColours, now);
  }
  setInterval(sample, 250);

  function plot(c, series, colours, now) {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(c.clientWidth * dpr)), h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const g = c.getContext('2d');
    g.clearRect(0, 0, w, h);
    g.strokeStyle = 'rgba(255,255,255,0.06)';
    g.lineWidth = 1;
    for (let i = 1; i < 4; i++) { g.beginPath(); g.moveTo(0, i * h / 4); g.lineTo(w, i * h / 4); g.stroke(); }
    let max = 1;
    for (const s of series) for (const v of s) max = Math.max(max, v);
    const times = S.history.map((x) => x.t);
    const pad = 3 * dpr;
    series.forEach((s, k) => {
      g.beginPath();
      s.forEach((v, i) => {
        const x = w - (now - times[i]) / 60000 * w;
        const y = h - pad - v / max * (h - 2 * pad);
        if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
      });
      g.strokeStyle = colours[k % colours.length];
      g.lineWidth = 1.5 * dpr;
      g.stroke();
      if (series.length === 1 && s.length) {
        g.lineTo(w, h); g.lineTo(w - (now - times[0]) / 60000 * w, h); g.closePath();
        g.fillStyle = 'rgba(240,163,94,0.12)';
        g.fill();
      }
    });
    g.fillStyle = 'rgba(217,222,230,0.55)';
    g.font = `${10 * dpr}px ui-monospace, monospace`;
    g.textBaseline = 'top';
    g.fillText(fmtNum(max), 4 * dpr, 2 * dpr);
  }

  // ---------------------------------------------------------------- session recording
  function recordFrame() {
    const v = S.view;
    S.recording.frames.push({
      t: +((performance.now() - S.recording.start) / 1000).toFixed(3),
      camera: JSON.parse(JSON.stringify(v.camera)),
      isovalue: v.isovalue,
      timestep: v.timestep,
      mode: v.mode,
      // What the frame applied: a session file's MIP frame takes no effects.
      effects: v.mode !== 'iso' ? { shadows: false, phong: false, depth_cue: false }
                                : Object.assign({}, v.effects),
    });
    $('recInfo').textContent = `recording… ${S.recording.frames.length} frames`;
  }
  function download(blob, name) {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }
  const stamp = () => new Date().toISOString().replace(/[-:]/g, '').replace(/\..*/, '').replace('T', '-');
  $('record').addEventListener('click', () => {
    if (!S.view) return;
    if (!S.recording) {
      S.recording = { start: performance.now(), created: new Date().toISOString(), frames: [], width: S.view.width, height: S.view.height,
                      view: clone(S.view) };
      $('record').classList.add('on');
      $('recordLabel').textContent = 'Stop';
      recordFrame();
      return;
    }
    const r = S.recording;
    S.recording = null;
    $('record').classList.remove('on');
    $('recordLabel').textContent = 'Record';
    // The look of the recording (its view when Record was pressed) as the server writes it into
    // a scene file: `vmdsm session` replays the recording with it (docs/viewer.md).
    const seq = ++S.seq;
    const got = new Promise((resolve) => {
      S.sceneWaits.set(seq, resolve);
      setTimeout(() => { if (S.sceneWaits.delete(seq)) resolve(null); }, 5000);
    });
    send(Object.assign({ type: 'scene', seq }, r.view));
    got.then((scene) => {
      const session = {
        format: 'vmdsm-session', version: 1,
        dataset: S.hello ? S.hello.dataset.name : '',
        created: r.created, source: 'vmdsm view',
        width: r.width, height: r.height,
        scene,
        frames: r.frames,
      };
      if (!scene) toast('the server sent no scene: the recording has camera, isovalue and timestep only');
      const name = `session-${stamp()}.json`;
      download(new Blob([JSON.stringify(session, null, 1)], { type: 'application/json' }), name);
      $('recInfo').textContent = `saved ${r.frames.length} frames to ${name}`;
    });
  });

  $('save').addEventListener('click', () => {
    if (!S.connected || S.snapshotPending) return;
    S.snapshotPending = true;
    $('save').disabled = true;
    send({ type: 'snapshot', seq: ++S.seq });
  });
  function saveSnapshot(header, image) {
    S.snapshotPending = false;
    $('save').disabled = false;
    const base = (S.hello ? S.hello.dataset.name : 'frame').replace(/\.[^.]*$/, '');
    download(new Blob([image], { type: 'image/png' }), `${base}-${stamp()}.png`);
  }

  // ---------------------------------------------------------------- layout
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(stage.clientWidth * dpr)), h = Math.max(1, Math.round(stage.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
      S.lastDrawnFrame = Math.max(0, S.lastDrawnFrame - 1);  // let the next frame repaint
    }
    drawHistogram();
    drawTf();
  }
  let resizeTimer = 0;
  new ResizeObserver(() => {
    resize();
    requestSend(true);
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => requestSend(false), 200);
  }).observe(stage);

  if (!token) setStatus('no access token in the URL', 'bad');
  connect();
})();
