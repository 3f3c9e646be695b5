// The page in a real headless Chromium against a live motionsearch-web
// (started by browser_test.cc in front of a LocalCluster). Phase "main":
// load, query by take and by upload, hits equal the gRPC answer (files the
// harness wrote with `motionsearch query --server ... --json`), both canvases
// draw a skeleton that moves, export downloads the range's frames, bad input
// shows its error. Phase "down" (the cluster stopped): the page shows the
// error. A screenshot of every state goes to --artifacts. Prints "ok: ..." per
// check; exits 1 at the first failure.
import fs from 'node:fs';
import path from 'node:path';
import { parseArgs, loadPuppeteer, launch, openPage, sleep } from './page_common.mjs';

const args = parseArgs(process.argv.slice(2));
const log = (s) => console.log(s);
let shot = 0;

class CheckFailed extends Error {}
function check(cond, what, detail) {
  if (!cond) throw new CheckFailed(`FAIL: ${what}${detail !== undefined ? `: ${typeof detail === 'string' ? detail : JSON.stringify(detail)}` : ''}`);
  log(`ok: ${what}`);
}

async function screenshot(page, name) {
  const file = path.join(args.artifacts, `${args.phase}-${String(++shot).padStart(2, '0')}-${name}.png`);
  await page.screenshot({ path: file, fullPage: true });
  log(`  screenshot ${file}`);
}

// The hits as the page holds them, compared with the CLI's JSON over gRPC.
function compareHits(pageHits, expectedFile, what) {
  const expected = JSON.parse(fs.readFileSync(expectedFile, 'utf8')).results;
  check(expected.length > 0, `${what}: the gRPC answer has hits`, expected.length);
  check(pageHits.length === expected.length, `${what}: as many hits as the gRPC answer`, { page: pageHits.length, grpc: expected.length });
  expected.forEach((e, i) => {
    const h = pageHits[i];
    const same = h.motion_id === e.motion_id && h.rank === e.rank && h.frames[0] === e.frames[0] && h.frames[1] === e.frames[1] &&
      h.query_frames[0] === e.query_frames[0] && h.query_frames[1] === e.query_frames[1] && h.mirrored === e.mirrored &&
      Math.abs(h.score - e.score) <= 1e-6 * Math.max(1, Math.abs(e.score));
    if (!same) throw new CheckFailed(`FAIL: ${what}: hit ${i + 1} differs: page ${JSON.stringify(h)} vs gRPC ${JSON.stringify(e)}`);
  });
  log(`ok: ${what}: the ${expected.length} hits equal the gRPC answer (id, rank, score, frames, query frames, mirrored)`);
}

const errorCount = (page) => page.evaluate(() => window.motionsearchPage.errors);

async function listedHitIds(page) {
  return page.$$eval('[data-testid=hit-row]', (rows) => rows.map((r) => r.dataset.id));
}

async function searchAndWait(page) {
  const before = await page.evaluate(() => window.motionsearchPage.timing.searches.length + window.motionsearchPage.errors);
  await page.click('[data-testid=search-button]');
  await page.waitForFunction((n) => window.motionsearchPage.timing.searches.length + window.motionsearchPage.errors > n, { timeout: 30000 }, before);
}

// How many pixels of a canvas differ from its background, and a digest of them.
async function canvasPixels(page, id) {
  return page.evaluate((id) => {
    const src = document.getElementById(id);
    const c = document.createElement('canvas');
    c.width = src.width;
    c.height = src.height;
    const g = c.getContext('2d');
    g.drawImage(src, 0, 0);
    const data = g.getImageData(0, 0, c.width, c.height).data;
    const bg = [data[0], data[1], data[2]];  // the corner is background (no skeleton reaches it)
    let differing = 0;
    let bright = 0;
    const mask = [];
    for (let i = 0; i < data.length; i += 4) {
      const d = Math.abs(data[i] - bg[0]) + Math.abs(data[i + 1] - bg[1]) + Math.abs(data[i + 2] - bg[2]);
      if (d > 30) differing++;
      // The bones are light (0x9fb3d9) or orange (0xffa431); the grid is dark.
      const isBone = data[i] + data[i + 1] + data[i + 2] > 330;
      if (isBone) { bright++; mask.push(i / 4); }
    }
    return { differing, bright, mask };
  }, id);
}

function maskDifference(a, b) {
  const sa = new Set(a.mask);
  const sb = new Set(b.mask);
  let n = 0;
  for (const p of sa) if (!sb.has(p)) n++;
  for (const p of sb) if (!sa.has(p)) n++;
  return n;
}

async function scrubTo(page, value) {
  await page.$eval('[data-testid=scrub]', (el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }, value);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
}

async function checkSkeletons(page, what, errorsBefore) {
  await page.waitForFunction((n) => window.motionsearchPage.viewerReady || window.motionsearchPage.errors > n, { timeout: 30000 }, errorsBefore);
  check(await page.evaluate(() => window.motionsearchPage.viewerReady), `${what}: the viewer loads both takes`, await page.evaluate(() => window.motionsearchPage.lastError));
  await scrubTo(page, 0);
  const q0 = await canvasPixels(page, 'query-canvas');
  const h0 = await canvasPixels(page, 'hit-canvas');
  check(q0.bright > 100, `${what}: the query canvas draws a skeleton`, `${q0.bright} bone pixels`);
  check(h0.bright > 100, `${what}: the hit canvas draws a skeleton`, `${h0.bright} bone pixels`);
  await scrubTo(page, 600);
  const q1 = await canvasPixels(page, 'query-canvas');
  const h1 = await canvasPixels(page, 'hit-canvas');
  const dq = maskDifference(q0, q1);
  const dh = maskDifference(h0, h1);
  check(dq > 50, `${what}: the query skeleton moves between two times`, `${dq} pixels changed`);
  check(dh > 50, `${what}: the hit skeleton moves between two times`, `${dh} pixels changed`);
}

async function waitForDownload(dir, timeoutMs) {
  const end = Date.now() + timeoutMs;
  while (Date.now() < end) {
    const done = fs.readdirSync(dir).filter((f) => f.endsWith('.bvh'));
    if (done.length) return path.join(dir, done[0]);
    await sleep(100);
  }
  throw new CheckFailed(`FAIL: no .bvh downloaded into ${dir} within ${timeoutMs} ms`);
}

function bvhFrameCount(text) {
  const m = /^Frames:\s*(\d+)/m.exec(text);
  if (!m) return { header: -1, lines: -1 };
  const after = text.slice(text.indexOf('\n', text.indexOf('Frame Time:')) + 1);
  const lines = after.split('\n').filter((l) => l.trim() !== '').length;
  return { header: Number(m[1]), lines };
}

async function selectTake(page, id) {
  await page.$eval('[data-testid=take-filter]', (el, v) => { el.value = v; el.dispatchEvent(new Event('input')); }, id);
  await page.waitForSelector(`[data-testid=take-row][data-id="${id}"]`, { timeout: 10000 });
  await page.click(`[data-testid=take-row][data-id="${id}"]`);
}

async function mainPhase(browser) {
  const page = await openPage(browser, args.url, log);
  const takes = await page.evaluate(() => window.motionsearchPage.takes);
  check(takes.total > 0 && takes.ids.length > 0, 'the page lists the takes', takes);
  check(await page.$eval('[data-testid=error]', (e) => e.hidden), 'no error on load', await page.evaluate(() => window.motionsearchPage.lastError));
  await screenshot(page, 'loaded');

  // A query by take: the whole take, as `query --motion ID`.
  await selectTake(page, args.take);
  await searchAndWait(page);
  check((await page.evaluate(() => window.motionsearchPage.lastError)) === null, 'the take query answers', await page.evaluate(() => window.motionsearchPage.lastError));
  const takeHits = await page.evaluate(() => window.motionsearchPage.hits);
  compareHits(takeHits, args['expected-take'], 'query by take');
  check(JSON.stringify(await listedHitIds(page)) === JSON.stringify(takeHits.map((h) => h.motion_id)), 'query by take: the table lists those hits in order');
  await screenshot(page, 'take-query-hits');

  let errorsBefore = await errorCount(page);
  await page.click('[data-testid=hit-row]');
  await checkSkeletons(page, 'take query, hit 1', errorsBefore);
  await page.click('[data-testid=play]');
  await sleep(700);
  await page.click('[data-testid=play]');
  await screenshot(page, 'take-query-viewer');

  // Export hit 1's range: a real download through the link.
  const downloads = args.downloads;
  fs.mkdirSync(downloads, { recursive: true });
  const cdp = await page.createCDPSession();
  await cdp.send('Browser.setDownloadBehavior', { behavior: 'allow', downloadPath: downloads });
  await page.click('[data-testid=hit-row] [data-testid=export-link]');
  const file = await waitForDownload(downloads, 20000);
  await sleep(300);
  const text = fs.readFileSync(file, 'utf8');
  const frames = bvhFrameCount(text);
  const hit = takeHits[0];
  const want = hit.frames[1] - hit.frames[0];
  check(text.startsWith('HIERARCHY'), `the export downloads a BVH (${path.basename(file)})`, text.slice(0, 40));
  check(frames.header === want && frames.lines === want, `the exported BVH has the range's ${want} frames`, frames);

  // A hybrid: the query take's lower body with another take's upper body.
  if (args['hybrid-take']) {
    await page.evaluate(() => { document.getElementById('hybrid').open = true; });
    await page.click('#hybrid-on');
    await page.click('#hybrid-add');
    await page.$eval('#hybrid-parts .part-take', (el, v) => { el.value = v; }, args['hybrid-take']);
    await searchAndWait(page);
    check((await page.evaluate(() => window.motionsearchPage.lastError)) === null, 'the hybrid query answers', await page.evaluate(() => window.motionsearchPage.lastError));
    const request = await page.evaluate(() => window.motionsearchPage.searchRequest);
    const want = [{ node: 'lower_body', source: { motion_id: args.take } }, { node: 'upper_body', source: { motion_id: args['hybrid-take'] } }];
    check(JSON.stringify(request.parts) === JSON.stringify(want), 'the hybrid request has its two parts', request);
    compareHits(await page.evaluate(() => window.motionsearchPage.hits), args['expected-hybrid'], 'hybrid query');
    await screenshot(page, 'hybrid-query-hits');
    await page.click('#hybrid-on');
  }

  // A query by upload.
  await page.click('#source-upload');
  const input = await page.$('[data-testid=upload-file]');
  await input.uploadFile(args.upload);
  await page.waitForFunction(() => window.motionsearchPage.query.upload_id || window.motionsearchPage.errors > 0, { timeout: 30000 });
  const q = await page.evaluate(() => window.motionsearchPage.query);
  check(q.source === 'upload' && !!q.upload_id, 'the upload is accepted', { query: q, error: await page.evaluate(() => window.motionsearchPage.lastError) });
  await searchAndWait(page);
  check((await page.evaluate(() => window.motionsearchPage.lastError)) === null, 'the upload query answers', await page.evaluate(() => window.motionsearchPage.lastError));
  compareHits(await page.evaluate(() => window.motionsearchPage.hits), args['expected-upload'], 'query by upload');
  errorsBefore = await errorCount(page);
  await page.click('[data-testid=hit-row]');
  await checkSkeletons(page, 'upload query, hit 1', errorsBefore);
  await screenshot(page, 'upload-query-viewer');

  // Bad input: an unknown take and a file that is no motion.
  await page.click('#source-take');
  await page.$eval('[data-testid=query-take]', (el) => { el.value = 'no_such_take'; el.dispatchEvent(new Event('change')); });
  await page.waitForFunction(() => window.motionsearchPage.lastError !== null, { timeout: 20000 });
  let err = await page.evaluate(() => window.motionsearchPage.lastError);
  check(err.httpStatus === 404 && err.status === 'NOT_FOUND', 'an unknown take shows 404 NOT_FOUND', err);
  check(await page.$eval('[data-testid=error]', (e) => !e.hidden && e.textContent.includes('404')), 'the error is on the page');
  await screenshot(page, 'unknown-take');
  const inputs = `${downloads}-inputs`;
  fs.mkdirSync(inputs, { recursive: true });
  const badBvh = path.join(inputs, 'not_a_motion.bvh');
  fs.writeFileSync(badBvh, 'HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n');
  errorsBefore = await page.evaluate(() => window.motionsearchPage.errors);
  await (await page.$('[data-testid=upload-file]')).uploadFile(badBvh);
  await page.waitForFunction((n) => window.motionsearchPage.errors > n, { timeout: 20000 }, errorsBefore);
  err = await page.evaluate(() => window.motionsearchPage.lastError);
  check(err.httpStatus === 400 && err.status === 'INVALID_ARGUMENT' && err.message.length > 0, 'a bad file shows 400 INVALID_ARGUMENT with its message', err);
  await screenshot(page, 'bad-file');
  await page.close();
}

async function downPhase(browser) {
  const page = await openPage(browser, args.url, log);
  // Whatever fails first (the status, the list, or the search), a 5xx error must be on the page.
  let errors = await page.evaluate(() => window.motionsearchPage.errors);
  if (errors === 0) {
    await page.$eval('[data-testid=query-take]', (el, v) => { el.value = v; el.dispatchEvent(new Event('change')); }, args.take);
    await page.waitForFunction(() => window.motionsearchPage.query.motion_id || window.motionsearchPage.errors > 0, { timeout: 20000 });
    if ((await page.evaluate(() => window.motionsearchPage.errors)) === 0) await searchAndWait(page);
  }
  const err = await page.evaluate(() => window.motionsearchPage.lastError);
  check(err !== null && err.httpStatus >= 502 && err.httpStatus <= 504, 'a stopped cluster shows a 5xx error', err);
  const banner = await page.$eval('[data-testid=error]', (e) => (e.hidden ? '' : document.getElementById('error-text').textContent));
  check(banner.includes(String(err.httpStatus)) && banner.includes(err.status), `the page says so: ${banner.trim()}`);
  await screenshot(page, 'cluster-down');
  await page.close();
}

async function main() {
  for (const k of ['url', 'artifacts', 'phase', 'node-modules']) if (!args[k]) throw new Error(`missing --${k}`);
  fs.mkdirSync(args.artifacts, { recursive: true });
  const puppeteer = loadPuppeteer(args['node-modules']);
  const browser = await launch(puppeteer, args.chromium);
  try {
    if (args.phase === 'main') await mainPhase(browser);
    else if (args.phase === 'down') await downPhase(browser);
    else throw new Error(`unknown --phase '${args.phase}' (main, down)`);
  } finally {
    await browser.close();
  }
  log(`PASSED: phase ${args.phase}`);
}

main().catch((e) => {
  console.log(e instanceof CheckFailed ? e.message : `FAIL: ${e.stack || e}`);
  process.exit(1);
});
