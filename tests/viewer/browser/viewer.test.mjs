// The viewer in a real browser: starts `vmdsm view` on a small dataset, drives the page in
// headless Chromium (the system's, through playwright-core) and checks what a user would see.
//
//   node viewer.test.mjs --vmdsm PATH --dataset PATH [--chromium /usr/bin/chromium]
//                        [--screenshot out.png] [--view-args "--nodes 3 --dsm page"]
//                        [--expect-node "rank 1"]
//
// --view-args are added to `vmdsm view`'s command line (the cluster run: --nodes 3 starts the
// supervisor and two workers); --expect-node is a name the per-node table must show.
//
// Exit status 0 when every check passes, 1 otherwise (each failure is printed).
import { spawn } from 'node:child_process';
import { connect } from 'node:net';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const args = Object.fromEntries(process.argv.slice(2).reduce((acc, a, i, all) => {
  if (a.startsWith('--')) acc.push([a.slice(2), all[i + 1]]);
  return acc;
}, []));
const vmdsmPath = args.vmdsm, dataset = args.dataset;
const chromiumPath = args.chromium || '/usr/bin/chromium';
if (!vmdsmPath || !dataset) {
  console.error('usage: node viewer.test.mjs --vmdsm PATH --dataset PATH [--chromium PATH] [--screenshot PNG]');
  process.exit(2);
}

let failures = 0;
const check = (ok, what, detail = '') => {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? ' — ' + detail : ''}`);
  if (!ok) failures++;
  return ok;
};
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// ------------------------------------------------------------------ start the server
function startViewer() {
  const extra = args['view-args'] ? args['view-args'].split(' ').filter((x) => x) : [];
  const child = spawn(vmdsmPath, ['view', dataset, '--port', '0', '--threads', '2', '--width', '1600', '--height', '1000', ...extra],
    { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  child.stderr.on('data', (d) => process.stderr.write('[vmdsm] ' + d));
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('vmdsm view printed no URL within 30 s:\n' + out)), 30000);
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/open (http:\/\/\S+)/);
      if (m) { clearTimeout(timer); resolve({ child, url: m[1], log: () => out }); }
    });
    child.on('exit', (code) => reject(new Error(`vmdsm view exited with ${code}:\n${out}`)));
  });
}

// Mean absolute difference (0..255) of two grey thumbnails from canvasThumb.
const diff = (a, b) => a.reduce((s, v, i) => s + Math.abs(v - b[i]), 0) / a.length;

const flags = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];

const viewer = await startViewer();
const url = new URL(viewer.url);
const base = `${url.protocol}//${url.host}`;
const token = url.searchParams.get('token');
console.log(`vmdsm view at ${base} (token ${token.length} hex digits)`);
const userDataDir = mkdtempSync(join(tmpdir(), 'vmdsm-chromium-'));
let context;
try {
  // ---------------------------------------------------------------- HTTP without the token
  check(/^[0-9a-f]{64}$/.test(token), 'URL carries a 64-hex-digit token');
  check(['127.0.0.1'].includes(url.hostname), 'listens on loopback', url.hostname);
  for (const path of ['/', '/?token=', `/?token=${'0'.repeat(64)}`, `/?token=${token.slice(0, 63)}`, '/ws', '/favicon.ico']) {
    const r = await fetch(base + path);
    check(r.status === 403, `GET ${path.replace(token.slice(0, 63), '<token[0..63]>')} without the right token is refused`, `status ${r.status}`);
  }
  const ok = await fetch(viewer.url);
  check(ok.status === 200 && (await ok.text()).includes('<canvas id="view"'), 'GET with the token serves the page', `status ${ok.status}`);

  // ---------------------------------------------------------------- the page
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: chromiumPath, headless: true, args: flags,
    // A smaller window keeps frames cheap (CI also runs this under ASan); the screenshot for
    // docs/ gets a full-size one.
    viewport: args.screenshot ? { width: 1440, height: 900 } : { width: 1100, height: 700 },
    acceptDownloads: true,
  });
  const page = context.pages()[0] || await context.newPage();
  const consoleErrors = [];
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  const requests = [];
  page.on('request', (r) => requests.push(r.url()));

  // Strangers without the token hold 200 connections, half idle and half in the middle of a
  // request head, while the page loads (docs/viewer.md "Security model"):
  // the page and its WebSocket are still served at once. Before, 64 of them locked it out.
  const held = await Promise.all(Array.from({ length: 200 }, (_, i) => new Promise((resolve) => {
    const s = connect(Number(url.port), url.hostname);
    s.on('error', () => {});
    s.on('connect', () => {
      if (i % 2) s.write('GET /?token=x HTTP/1.1\r\nHost: a\r\n');
      resolve(s);
    });
  })));
  await sleep(200);
  const loadStart = Date.now();
  await page.goto(viewer.url, { timeout: 5000 });
  const gotoMs = Date.now() - loadStart;
  check(gotoMs < 2000, 'the page loads while 200 idle connections are held', `${gotoMs} ms`);
  const V = (expr) => page.evaluate(`window.vmdsmViewer.${expr}`);
  const waitFinal = async (afterSeq, what) => {
    try {
      await page.waitForFunction((s) => {
        const v = window.vmdsmViewer, f = v.lastFrame;
        return v.pictureSeq >= s && f && f.final && f.seq >= v.pictureSeq;
      }, afterSeq, { timeout: 30000, polling: 50 });
      return true;
    } catch (e) {
      check(false, `${what}: a final frame arrives`, JSON.stringify(await V('lastFrame')));
      return false;
    }
  };
  const thumb = () => page.evaluate(() => {
    const c = document.getElementById('view');
    const W = 96, H = 60;
    const t = document.createElement('canvas');
    t.width = W; t.height = H;
    const g = t.getContext('2d');
    g.drawImage(c, 0, 0, W, H);
    const d = g.getImageData(0, 0, W, H).data;
    const out = [];
    for (let i = 0; i < d.length; i += 4) out.push(0.3 * d[i] + 0.59 * d[i + 1] + 0.11 * d[i + 2]);
    return out;
  });

  await waitFinal(1, 'first frame');
  const loadMs = Date.now() - loadStart;
  check(loadMs < 5000, 'and shows its first frame (its WebSocket was served too)', `${loadMs} ms`);
  for (const s of held) s.destroy();
  check((await V('framesShown')) >= 1, 'the first frame is shown');
  const t0 = await thumb();
  const spread = Math.max(...t0) - Math.min(...t0);
  check(spread > 40, 'the first frame shows the surface (not a blank canvas)', `grey range ${spread.toFixed(0)}`);
  const statsBefore = await V('statsCount');
  const framesText0 = await page.textContent('#sFrames');

  // ---------------------------------------------------------------- drag to orbit
  const box = await page.locator('#stage').boundingBox();
  const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
  let seq = await V('seq');
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 20; i++) { await page.mouse.move(cx + i * 12, cy + i * 3); await sleep(16); }
  await page.mouse.up();
  await waitFinal(seq + 1, 'orbit');
  const t1 = await thumb();
  check(diff(t0, t1) > 3, 'dragging orbits the camera: the frame changes', `mean |Δ| ${diff(t0, t1).toFixed(2)}`);
  const log = await V('frameLog');
  const previews = log.filter((f) => !f.final);
  const scales = [...new Set(previews.map((f) => f.scale))].sort((a, b) => a - b).join(', ');
  console.log(`     (${log.length} frames so far, ${previews.length} reduced-resolution previews while dragging` +
              (previews.length ? ` at scales ${scales}; full frame ${log[log.length - 1].renderMs.toFixed(0)} ms)` : ')'));
  const cam0 = (await V('view')).camera;

  // ---------------------------------------------------------------- isovalue slider
  const iso0 = (await V('view')).isovalue;
  const hb = await page.locator('#histWrap').boundingBox();
  seq = await V('seq');
  const y = hb.y + hb.height / 2;
  await page.mouse.move(hb.x + hb.width * 0.30, y);
  await page.mouse.down();
  for (let i = 1; i <= 10; i++) { await page.mouse.move(hb.x + hb.width * (0.30 - i * 0.012), y); await sleep(16); }
  await page.mouse.up();
  await waitFinal(seq + 1, 'isovalue');
  const iso1 = (await V('view')).isovalue;
  check(Math.abs(iso1 - iso0) > 1, 'the slider moves the isovalue', `${iso0.toFixed(2)} → ${iso1.toFixed(2)}`);
  const readout = Number(await page.textContent('#isoValue'));
  check(Math.abs(readout - iso1) < 0.5, 'the isovalue readout follows', `${readout}`);
  const t2 = await thumb();
  check(diff(t1, t2) > 1.5, 'a new isovalue changes the frame', `mean |Δ| ${diff(t1, t2).toFixed(2)}`);
  const cam1 = (await V('view')).camera;
  check(JSON.stringify(cam0) === JSON.stringify(cam1), 'the slider does not move the camera');

  // ---------------------------------------------------------------- statistics
  await sleep(600);
  const statsAfter = await V('statsCount');
  check(statsAfter > statsBefore, 'statistics messages keep arriving', `${statsBefore} → ${statsAfter}`);
  const framesText1 = await page.textContent('#sFrames');
  check(Number(framesText1) > Number(framesText0), 'the frame counter in the panel advances', `${framesText0} → ${framesText1}`);
  check(/ms$/.test(await page.textContent('#sRender')), 'render time is shown', await page.textContent('#sRender'));
  const nodeRow = await page.textContent('#nodes tbody tr');
  const expectNode = args['expect-node'] || 'local';
  check(nodeRow && nodeRow.includes(expectNode), `the per-node table lists the node (${expectNode})`, nodeRow || '');
  const plotInk = await page.evaluate(() => {
    const c = document.getElementById('plotFps');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
    return n;
  });
  check(plotInk > 50, 'the frame-rate plot is drawn', `${plotInk} pixels`);

  // ---------------------------------------------------------------- mode, effects, diagnostic
  const toggles = [
    ['#mode button[data-v="mip"]', 'MIP mode'],
    ['#mode button[data-v="iso"]', 'back to the isosurface'],
    ['label:has(#fxShadows)', 'shadows'],
    ['#diag button[data-v="tiles"]', 'diagnostic view: tiles'],
    ['#diag button[data-v="bricks"]', 'diagnostic view: bricks'],
    ['#diag button[data-v="off"]', 'diagnostic view off'],
  ];
  let prev = await thumb();
  for (const [sel, what] of toggles) {
    seq = await V('seq');
    await page.click(sel);
    await waitFinal(seq + 1, what);
    const t = await thumb();
    check(diff(prev, t) > 0.5, `${what} changes the frame`, `mean |Δ| ${diff(prev, t).toFixed(2)}`);
    prev = t;
  }
  check((await V('view')).effects.shadows === true, 'the shadows toggle is on in the view state');

  // ---------------------------------------------------------------- MIP with the effects on
  // Effects that do not apply to a MIP are ignored (no error, the page stays consistent) and
  // come back with the isosurface.
  seq = await V('seq');
  await page.click('label:has(#fxHighlights)');
  await waitFinal(seq + 1, 'highlights');
  const isoFx = await thumb();
  seq = await V('seq');
  await page.click('#mode button[data-v="mip"]');
  const mipShown = await waitFinal(seq + 1, 'MIP with shadows and highlights on');
  const mipFx = await thumb();
  check(mipShown && diff(isoFx, mipFx) > 0.5, 'MIP with shadows and highlights on is rendered',
        `mean |Δ| ${diff(isoFx, mipFx).toFixed(2)}`);
  const toastShown = await page.evaluate(() => document.getElementById('toast').classList.contains('show'));
  check(!toastShown, 'and shows no error', await page.textContent('#toast'));
  const fxDisabled = await page.evaluate(() => ['fxShadows', 'fxHighlights', 'fxDepth'].map((id) => document.getElementById(id).disabled));
  check(fxDisabled.every((d) => d), 'the effect toggles are off limits in MIP mode', JSON.stringify(fxDisabled));
  const fxKept = (await V('view')).effects;
  check(fxKept.shadows === true && fxKept.phong === true, 'the view state keeps the effects for the isosurface', JSON.stringify(fxKept));
  seq = await V('seq');
  await page.click('#mode button[data-v="iso"]');
  await waitFinal(seq + 1, 'back to the isosurface with its effects');
  const isoBack = await thumb();
  check(diff(isoFx, isoBack) < 0.5, 'back to the isosurface, the same picture with its effects',
        `mean |Δ| ${diff(isoFx, isoBack).toFixed(2)}`);
  const fxEnabled = await page.evaluate(() => ['fxShadows', 'fxHighlights', 'fxDepth'].map((id) => !document.getElementById(id).disabled));
  check(fxEnabled.every((e) => e), 'and the effect toggles are usable again', JSON.stringify(fxEnabled));
  seq = await V('seq');
  await page.click('label:has(#fxHighlights)');
  await waitFinal(seq + 1, 'highlights off');

  // ---------------------------------------------------------------- DVR and the transfer-function editor
  // Switch to DVR, edit the transfer function (add a point, drag it, remove it, a colour map, the
  // window), the DVR settings, then MIP and back: every step renders, no error arrives, and the
  // page's state and the server's agree (the frame after a round trip is the frame before it).
  const errorsBefore = (await V('errors')).length;
  const isoBefore = await thumb();
  const tfState = () => V('view').then((v) => v.transfer_function);
  seq = await V('seq');
  await page.click('#mode button[data-v="dvr"]');
  await waitFinal(seq + 1, 'DVR mode');
  let dvrT = await thumb();
  check(diff(isoBefore, dvrT) > 0.5, 'DVR mode changes the frame', `mean |Δ| ${diff(isoBefore, dvrT).toFixed(2)}`);
  const shown = await page.evaluate(() => ['tfSection', 'dvrSection'].map((id) => !document.getElementById(id).classList.contains('hidden')));
  check(shown.every((x) => x), 'DVR shows the transfer-function editor and the DVR settings', JSON.stringify(shown));
  const dvrFxOff = await page.evaluate(() => ['fxShadows', 'fxHighlights', 'fxDepth'].every((id) => document.getElementById(id).disabled));
  check(dvrFxOff, 'the surface effects are off limits in DVR mode');
  const mapNames = await page.evaluate(() => [...document.getElementById('tfMap').options].map((o) => o.value));
  check(mapNames.includes('viridis') && mapNames.includes('grayscale') && mapNames.length >= 5,
        'the colour maps are the server\'s', mapNames.join(','));

  const tb = await page.locator('#tf').boundingBox();
  const nPoints0 = (await tfState()).opacity.length;
  // Add a point low down at 80% of the canvas (inside the window: the data range at first), far
  // below the ramp there, so that the change shows on any data set.
  seq = await V('seq');
  await page.mouse.click(tb.x + tb.width * 0.8, tb.y + tb.height * 0.85);
  await waitFinal(seq + 1, 'a transfer-function point added');
  let tf1 = await tfState();
  check(tf1.opacity.length === nPoints0 + 1, 'a click adds a control point', `${nPoints0} → ${tf1.opacity.length}`);
  const added = tf1.opacity.findIndex((p) => Math.abs(p[0] - 0.8) < 0.03);
  check(added > 0 && tf1.opacity[added][1] < 0.25, 'where the click was', JSON.stringify(tf1.opacity));
  const tAdded = await thumb();
  check(diff(dvrT, tAdded) > 0.3, 'and changes the frame', `mean |Δ| ${diff(dvrT, tAdded).toFixed(2)}`);
  // Drag it up.
  const [px, py] = [tb.x + tb.width * tf1.opacity[added][0], tb.y + tb.height * 0.85];
  seq = await V('seq');
  await page.mouse.move(px, py);
  await page.mouse.down();
  for (let i = 1; i <= 6; i++) { await page.mouse.move(px, py - i * tb.height * 0.1); await sleep(20); }
  await page.mouse.up();
  await waitFinal(seq + 1, 'a transfer-function point dragged');
  const tf2 = await tfState();
  check(tf2.opacity.length === tf1.opacity.length && tf2.opacity[added][1] > tf1.opacity[added][1] + 0.3,
        'dragging moves the point', `${tf1.opacity[added][1]} → ${tf2.opacity[added][1]}`);
  const tDragged = await thumb();
  check(diff(tAdded, tDragged) > 0.3, 'and changes the frame', `mean |Δ| ${diff(tAdded, tDragged).toFixed(2)}`);
  // Remove it again.
  seq = await V('seq');
  // The editor's geometry (viewer.js tfGeom): opacity 1 at 13 px from the top, 0 at 4 px from the bottom.
  const ry = tb.y + (tb.height - 4) - tf2.opacity[added][1] * (tb.height - 4 - 13);
  await page.mouse.dblclick(tb.x + tb.width * tf2.opacity[added][0], ry);
  await waitFinal(seq + 1, 'a transfer-function point removed');
  const tf3 = await tfState();
  check(tf3.opacity.length === nPoints0, 'a double-click removes the point', JSON.stringify(tf3.opacity));
  // A colour map.
  seq = await V('seq');
  await page.selectOption('#tfMap', 'viridis');
  await waitFinal(seq + 1, 'colour map');
  check((await tfState()).colormap === 'viridis', 'the colour map is in the view state');
  const tViridis = await thumb();
  check(diff(dvrT, tViridis) > 0.3, 'a colour map changes the frame', `mean |Δ| ${diff(dvrT, tViridis).toFixed(2)}`);
  // The window, from its fields.
  const d = (await page.evaluate(() => window.vmdsmViewer.view)).dvr.window;
  seq = await V('seq');
  const lo = d[0] + 0.2 * (d[1] - d[0]);
  await page.fill('#winLo', String(lo));
  await page.press('#winLo', 'Enter');
  await waitFinal(seq + 1, 'DVR window');
  const dWin = (await V('view')).dvr.window;
  check(Math.abs(dWin[0] - lo) < 1e-6 && dWin[1] === d[1], 'the window field sets the DVR window', JSON.stringify(dWin));
  const tWin = await thumb();
  check(diff(tViridis, tWin) > 0.3, 'and changes the frame', `mean |Δ| ${diff(tViridis, tWin).toFixed(2)}`);
  // Step, method, shading.
  seq = await V('seq');
  await page.evaluate(() => { const s = document.getElementById('dvrStep'); s.value = '1.5'; s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); });
  await page.click('#dvrMethod button[data-v="preintegrated"]');
  await page.click('label:has(#dvrShading)');
  await waitFinal(seq + 1, 'DVR step, method and shading');
  const dv = (await V('view')).dvr;
  check(dv.step === 1.5 && dv.method === 'preintegrated' && dv.shading === true, 'step, method and shading are in the view state', JSON.stringify(dv));
  dvrT = await thumb();
  check(diff(tWin, dvrT) > 0.3, 'and change the frame', `mean |Δ| ${diff(tWin, dvrT).toFixed(2)}`);
  // MIP: the same transfer function, a window of its own.
  const tfDvr = JSON.stringify(await tfState());
  seq = await V('seq');
  await page.click('#mode button[data-v="mip"]');
  await waitFinal(seq + 1, 'MIP from DVR');
  const mipT = await thumb();
  check(diff(dvrT, mipT) > 0.5, 'MIP from DVR changes the frame', `mean |Δ| ${diff(dvrT, mipT).toFixed(2)}`);
  check(JSON.stringify(await tfState()) === tfDvr, 'MIP keeps the transfer function');
  check((await page.textContent('#winLabel')) === 'MIP window', 'the window fields are the MIP window\'s now');
  const mw = (await V('view')).mip.window;
  seq = await V('seq');
  const mhi = mw[0] + 0.5 * (mw[1] - mw[0]);
  await page.fill('#winHi', String(mhi));
  await page.press('#winHi', 'Enter');
  await waitFinal(seq + 1, 'MIP window');
  const vMip = await V('view');
  check(Math.abs(vMip.mip.window[1] - mhi) < 1e-6 && JSON.stringify(vMip.dvr.window) === JSON.stringify(dWin),
        'the MIP window moves, the DVR window stays', `${JSON.stringify(vMip.mip.window)} / ${JSON.stringify(vMip.dvr.window)}`);
  const mipT2 = await thumb();
  check(diff(mipT, mipT2) > 0.3, 'the MIP window changes the frame', `mean |Δ| ${diff(mipT, mipT2).toFixed(2)}`);
  // Back to DVR and to the isosurface: the same pictures as before.
  seq = await V('seq');
  await page.click('#mode button[data-v="dvr"]');
  await waitFinal(seq + 1, 'back to DVR');
  check(diff(dvrT, await thumb()) < 0.5, 'back to DVR, the same picture', `mean |Δ| ${diff(dvrT, await thumb()).toFixed(2)}`);
  seq = await V('seq');
  await page.click('#mode button[data-v="iso"]');
  await waitFinal(seq + 1, 'back to the isosurface from DVR');
  check(diff(isoBefore, await thumb()) < 0.5, 'back to the isosurface, the same picture', `mean |Δ| ${diff(isoBefore, await thumb()).toFixed(2)}`);
  const hiddenAgain = await page.evaluate(() => ['tfSection', 'dvrSection'].every((id) => document.getElementById(id).classList.contains('hidden')));
  check(hiddenAgain, 'the isosurface hides the transfer-function editor');
  const errs = (await V('errors')).slice(errorsBefore);
  check(errs.length === 0, 'no error arrived while switching and editing', errs.join(' | '));

  // ---------------------------------------------------------------- surfaces
  // Add a surface (a marker appears on the histogram), recolour it, then DVR and MIP ignore it
  // with no error, and the isosurface shows it again; remove it.
  const surfErrs0 = (await V('errors')).length;
  const isoNoSurf = await thumb();
  const histInk = () => page.evaluate(() => {
    const c = document.getElementById('hist');
    const d = c.getContext('2d').getImageData(0, 0, c.width, 3).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++;
    return n;  // the markers' heads in the top rows
  });
  const ink0 = await histInk();
  seq = await V('seq');
  await page.click('#addSurface');
  await waitFinal(seq + 1, 'a surface added');
  let vs = await V('view');
  check(vs.surfaces.length === 1 && vs.surfaces[0].isovalue > vs.isovalue, 'Add surface adds one above the slider\'s', JSON.stringify(vs.surfaces));
  check((await histInk()) > ink0, 'the histogram shows a marker for it', `${ink0} → ${await histInk()} pixels`);
  // Move it below the slider's isovalue, where it is the outer surface and shows.
  seq = await V('seq');
  await page.evaluate((iso) => {
    const r = document.querySelector('#surfList .surf input[type=range]');
    r.value = String(iso); r.dispatchEvent(new Event('input')); r.dispatchEvent(new Event('change'));
  }, vs.isovalue * 0.6);
  await waitFinal(seq + 1, 'the added surface moved');
  vs = await V('view');
  const tOuter = await thumb();
  check(Math.abs(vs.surfaces[0].isovalue - (await V('view')).isovalue * 0.6) < 1 && diff(isoNoSurf, tOuter) > 0.5,
        'its isovalue slider moves it and the frame shows it', `iso ${vs.surfaces[0].isovalue.toFixed(1)}, mean |Δ| ${diff(isoNoSurf, tOuter).toFixed(2)}`);
  seq = await V('seq');
  await page.evaluate(() => {
    const c = document.querySelector('#surfList .surf input[type=color]');
    c.value = '#ff2020'; c.dispatchEvent(new Event('input'));
  });
  await waitFinal(seq + 1, 'the added surface recoloured');
  vs = await V('view');
  const tRed = await thumb();
  check(vs.surfaces[0].color[0] === 1 && diff(tOuter, tRed) > 0.3, 'its colour changes the frame',
        `${JSON.stringify(vs.surfaces[0].color)}, mean |Δ| ${diff(tOuter, tRed).toFixed(2)}`);
  for (const m of ['dvr', 'mip', 'iso']) {
    seq = await V('seq');
    await page.click(`#mode button[data-v="${m}"]`);
    await waitFinal(seq + 1, `${m} with an added surface`);
  }
  check(diff(tRed, await thumb()) < 0.5, 'DVR, MIP and back: the same isosurface picture with the added surface');
  seq = await V('seq');
  await page.click('#surfList .surf button');
  await waitFinal(seq + 1, 'the added surface removed');
  check((await V('view')).surfaces.length === 0 && diff(isoNoSurf, await thumb()) < 0.5, 'removing it gives the frame without it back');
  const surfErrs = (await V('errors')).slice(surfErrs0);
  check(surfErrs.length === 0, 'no error arrived while adding, editing and removing surfaces', surfErrs.join(' | '));

  // ---------------------------------------------------------------- zoom with the wheel
  seq = await V('seq');
  const dist = (c) => Math.hypot(c.eye[0] - c.target[0], c.eye[1] - c.target[1], c.eye[2] - c.target[2]);
  const d0 = dist((await V('view')).camera);
  await page.mouse.move(cx, cy);
  for (let i = 0; i < 5; i++) { await page.mouse.wheel(0, -120); await sleep(20); }
  await waitFinal(seq + 1, 'zoom');
  const d1 = dist((await V('view')).camera);
  check(d1 < d0 * 0.8, 'the wheel zooms in', `distance ${d0.toFixed(1)} → ${d1.toFixed(1)}`);

  // ---------------------------------------------------------------- bad messages and the token, from the page
  const wsChecks = await page.evaluate(async (tok) => {
    const open = (q) => new Promise((resolve) => {
      const ws = new WebSocket(`ws://${location.host}/ws${q}`);
      ws.binaryType = 'arraybuffer';
      const got = [];
      ws.onmessage = (e) => { if (typeof e.data === 'string') got.push(JSON.parse(e.data)); };
      ws.onopen = () => resolve({ ws, got, open: true });
      ws.onerror = () => resolve({ ws, got, open: false });
    });
    const noToken = await open('');
    const wrong = await open('?token=' + 'f'.repeat(64));
    const good = await open('?token=' + tok);
    const next = () => new Promise((r) => { const n = good.got.length; const t = setInterval(() => { if (good.got.length > n) { clearInterval(t); r(good.got[good.got.length - 1]); } }, 10); });
    await new Promise((r) => setTimeout(r, 200));  // hello
    const replies = [];
    for (const m of ['{bad json', '{"type":"view","seq":5}', '{"type":"nope","seq":6}', 'x'.repeat(20000)]) {
      const p = next();
      good.ws.send(m);
      replies.push(await p);
    }
    const stillOpen = good.ws.readyState === WebSocket.OPEN;
    good.ws.close();
    return { noToken: noToken.open, wrong: wrong.open, goodOpen: good.open, hello: good.got[0] && good.got[0].type,
             replies: replies.map((r) => r.type), stillOpen };
  }, token);
  check(!wsChecks.noToken, 'a WebSocket without the token is refused');
  check(!wsChecks.wrong, 'a WebSocket with a wrong token is refused');
  check(wsChecks.goodOpen && wsChecks.hello === 'hello', 'a WebSocket with the token gets the hello');
  check(wsChecks.replies.every((t) => t === 'error') && wsChecks.replies.length === 4, 'bad messages are answered with errors', wsChecks.replies.join(','));
  check(wsChecks.stillOpen, 'the connection survives bad messages');

  // ---------------------------------------------------------------- save frame and record a session
  const [png] = await Promise.all([page.waitForEvent('download', { timeout: 20000 }), page.click('#save')]);
  const pngPath = join(userDataDir, 'frame.png');
  await png.saveAs(pngPath);
  const pngBytes = readFileSync(pngPath);
  check(png.suggestedFilename().endsWith('.png') && pngBytes.subarray(1, 4).toString() === 'PNG',
        'Save frame downloads a PNG', `${png.suggestedFilename()}, ${pngBytes.length} bytes`);

  await page.click('#record');
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) { await page.mouse.move(cx - i * 10, cy); await sleep(20); }
  await page.mouse.up();
  await sleep(200);
  const [sess] = await Promise.all([page.waitForEvent('download', { timeout: 20000 }), page.click('#record')]);
  const sessPath = join(process.cwd(), 'recorded_session.json');  // kept for inspection
  await sess.saveAs(sessPath);
  const session = JSON.parse(readFileSync(sessPath, 'utf8'));
  const f0 = session.frames && session.frames[0];
  check(session.format === 'vmdsm-session' && session.version === 1 && session.frames.length >= 3 &&
        f0 && Array.isArray(f0.camera.eye) && typeof f0.isovalue === 'number' && Number.isInteger(f0.timestep),
        'Record writes a session file with camera, isovalue and timestep per frame', `${session.frames ? session.frames.length : 0} frames`);
  // The same keys as the sample that tests/viewer/session_format_test.cpp feeds to the cluster's
  // session parser (what `vmdsm session` replays), so the two cannot drift apart unnoticed.
  if (args.sample) {
    const sample = JSON.parse(readFileSync(args.sample, 'utf8'));
    // The scene (the recording's look, for the replay) came after the sample was recorded.
    const keys = (o) => Object.keys(o).filter((k) => k !== 'scene').sort().join(',');
    check(keys(session) === keys(sample) && keys(session.frames[0]) === keys(sample.frames[0]) &&
          keys(session.frames[0].camera) === keys(sample.frames[0].camera),
          'the recording has the keys of the sample the session parser is tested with',
          `${keys(session)} / ${keys(session.frames[0])}`);
  }

  // The recording carries its look as a scene file, and `vmdsm session` replays it with it.
  const vNow = await V('view');
  const sc = session.scene;
  check(sc && sc.mode === 'isosurface' && JSON.stringify(sc.transfer_function) === JSON.stringify(vNow.transfer_function) &&
        JSON.stringify(sc.dvr.window) === JSON.stringify(vNow.dvr.window) && sc.dvr.method === vNow.dvr.method &&
        Array.isArray(sc.lights) && sc.surfaces.length === 1 + vNow.surfaces.length,
        'the recording carries its look: mode, transfer function, DVR settings, surfaces, lights',
        sc ? JSON.stringify({ mode: sc.mode, tf: sc.transfer_function, dvr: sc.dvr }) : 'no scene');
  const replayOut = join(userDataDir, 'replay.png');
  const replay = await new Promise((resolve) => {
    const p = spawn(vmdsmPath, ['session', '--dataset', dataset, '--session', sessPath, '--width', '96', '--height', '72',
                                '-o', replayOut, '-q'], { stdio: ['ignore', 'pipe', 'pipe'] });
    let err = '';
    p.stderr.on('data', (d) => { err += d; });
    p.on('exit', (code) => resolve({ code, err }));
  });
  check(replay.code === 0, 'vmdsm session replays the recording with its scene', replay.err.trim().split('\n').slice(-2).join(' | '));

  // ---------------------------------------------------------------- nothing from the network, no errors
  const foreign = requests.filter((r) => !r.startsWith(base) && !r.startsWith('blob:') && !r.startsWith('data:'));
  check(foreign.length === 0, 'the page requests nothing from anywhere else', foreign.join(' '));
  const unexpected = consoleErrors.filter((e) => !/403|WebSocket connection to .* failed/.test(e));
  check(unexpected.length === 0, 'no errors in the page console', unexpected.join(' | '));

  // ---------------------------------------------------------------- screenshot for docs/
  if (args.screenshot) {
    seq = await V('seq');
    await page.click('#reset');
    await page.click('label:has(#fxHighlights)');
    await waitFinal(seq + 1, 'screenshot view');
    // Turn the camera a little and come closer, so the view is not the default one, then settle.
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    for (let i = 1; i <= 6; i++) { await page.mouse.move(cx + i * 8, cy - i * 2); await sleep(20); }
    await page.mouse.up();
    await page.mouse.wheel(0, -90);
    await waitFinal((await V('pictureSeq')), 'screenshot settle');
    // DVR, so that the transfer-function editor over the histogram is on the page too.
    seq = await V('seq');
    await page.click('#mode button[data-v="dvr"]');
    await waitFinal(seq + 1, 'screenshot in DVR');
    const sv = await V('view');
    console.log(`     screenshot view: mode ${sv.mode}, transfer function ${JSON.stringify(sv.transfer_function)}, ` +
                `dvr ${JSON.stringify(sv.dvr)}, frame ${JSON.stringify(await V('lastFrame'))}`);
    await sleep(1500);  // a second of plots
    await page.evaluate(() => { document.getElementById('panel').scrollTop = 0; });
    await page.screenshot({ path: args.screenshot });
    console.log(`     screenshot written to ${args.screenshot}`);
  }
} catch (e) {
  check(false, 'the test ran to the end', String(e && e.stack || e));
} finally {
  if (context) await context.close().catch(() => {});
  rmSync(userDataDir, { recursive: true, force: true });
  // SIGTERM must stop the server cleanly (exit status 0) and quickly.
  const exited = new Promise((r) => viewer.child.once('exit', (code, sig) => r({ code, sig })));
  viewer.child.kill('SIGTERM');
  const res = await Promise.race([exited, sleep(10000).then(() => null)]);
  if (!res) viewer.child.kill('SIGKILL');
  check(res && res.code === 0, 'vmdsm view stops cleanly on SIGTERM', JSON.stringify(res));
}
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
