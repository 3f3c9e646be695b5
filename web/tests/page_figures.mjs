// The page's figures (not a test): prints what headless Chromium measures
// against a running motionsearch-web. page-figures.sh starts the servers.
//   --what list     --url URL [--runs 5]          first render with the takes listed
//   --what query    --url URL --take ID [--frames A:B] [--runs 30]  search round trips from the page
//   --what playback --url URL --take ID [--seconds 10]  frame times playing a hit of that query
import { parseArgs, loadPuppeteer, launch, openPage, sleep } from './page_common.mjs';

const args = parseArgs(process.argv.slice(2));
const log = (s) => console.log(s);
const quiet = () => {};

function stats(xs) {
  const s = [...xs].sort((a, b) => a - b);
  const at = (q) => s[Math.min(s.length - 1, Math.floor(q * s.length))];
  return { n: s.length, median: at(0.5), p90: at(0.9), p99: at(0.99), max: s[s.length - 1] };
}
const ms = (v) => `${v.toFixed(1)} ms`;
const fmt = (st) => `median ${ms(st.median)}, p90 ${ms(st.p90)}, max ${ms(st.max)} (n=${st.n})`;

async function list(browser) {
  const runs = Number(args.runs || 5);
  const listed = [];
  const loaded = [];
  let total = 0;
  for (let i = 0; i < runs; ++i) {
    const page = await openPage(browser, args.url, quiet);
    await page.waitForFunction(() => window.motionsearchPage.timing.firstTakesListedAt !== null, { timeout: 30000 });
    // The frame after the rows are in the DOM has painted them.
    const t = await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => {
      const painted = performance.now();
      const nav = performance.getEntriesByType('navigation')[0];
      r({ listed: window.motionsearchPage.timing.firstTakesListedAt, painted, load: nav.loadEventEnd, total: window.motionsearchPage.takes.total,
        rows: document.querySelectorAll('[data-testid=take-row]').length });
    })));
    listed.push(t.painted);
    loaded.push(t.load);
    total = t.total;
    if (i === 0) log(`  ${t.rows} rows in the DOM of ${t.total} takes`);
    await page.close();
  }
  log(`first render with ${total} takes listed (navigation start to the frame after the first page of rows): ${fmt(stats(listed))}`);
  log(`load event: ${fmt(stats(loaded))}`);
}

async function pickQuery(page) {
  await page.$eval('[data-testid=query-take]', (el, v) => { el.value = v; el.dispatchEvent(new Event('change')); }, args.take);
  await page.waitForFunction((id) => window.motionsearchPage.query.motion_id === id, { timeout: 20000 }, args.take);
  if (args.frames) {
    const [a, b] = args.frames.split(':').map(Number);
    await page.$eval('#query-begin', (el, v) => { el.value = String(v); el.dispatchEvent(new Event('change')); }, a);
    await page.$eval('#query-end', (el, v) => { el.value = String(v); el.dispatchEvent(new Event('change')); }, b);
  }
}

async function searchOnce(page) {
  const n = await page.evaluate(() => window.motionsearchPage.timing.searches.length + window.motionsearchPage.errors);
  await page.click('[data-testid=search-button]');
  await page.waitForFunction((n) => window.motionsearchPage.timing.searches.length + window.motionsearchPage.errors > n, { timeout: 30000 }, n);
  const err = await page.evaluate(() => window.motionsearchPage.lastError);
  if (err) throw new Error(`search failed: ${JSON.stringify(err)}`);
}

async function query(browser) {
  const page = await openPage(browser, args.url, log);
  await pickQuery(page);
  const runs = Number(args.runs || 30);
  await searchOnce(page);  // warm: the take's first query
  for (let i = 0; i < runs; ++i) await searchOnce(page);
  const all = (await page.evaluate(() => window.motionsearchPage.timing.searches)).slice(1);
  const hits = await page.evaluate(() => window.motionsearchPage.hits.length);
  log(`query ${args.take}${args.frames ? ` frames ${args.frames}` : ''} (${hits} hits), from the click to the answer parsed: ${fmt(stats(all.map((s) => s.roundTripMs)))}`);
  log(`  ... to the hits rendered: ${fmt(stats(all.map((s) => s.renderedMs)))}`);
  log(`  ... of which the search on the server (elapsed_ms): ${fmt(stats(all.map((s) => s.serverMs)))}`);
  await page.close();
}

async function playback(browser) {
  const page = await openPage(browser, args.url, log);
  await pickQuery(page);
  await searchOnce(page);
  // The first hit at 120 fps whose id the API can address ('/' in an id is not routed: docs/web.md).
  const hits = await page.evaluate(() => window.motionsearchPage.hits);
  const hit = hits.find((h) => Math.round(h.fps) === 120 && !h.motion_id.includes('/'));
  if (!hit) throw new Error(`no 120 fps hit among ${hits.map((h) => h.motion_id)}`);
  await page.click(`[data-testid=hit-row][data-rank="${hit.rank}"]`);
  await page.waitForFunction(() => window.motionsearchPage.viewerReady, { timeout: 30000 });
  await page.$eval('#loop', (el) => { el.checked = false; el.dispatchEvent(new Event('change')); });
  await page.click('[data-testid=play]');
  await sleep(Number(args.seconds || 10) * 1000);
  await page.click('[data-testid=play]');
  const frames = await page.evaluate(() => window.motionsearchPage.frameTimes);
  const work = await page.evaluate(() => window.motionsearchPage.renderTimes);
  const st = stats(frames);
  const budget = st.median;  // the display's frame interval
  const dropped = frames.filter((f) => f > 1.5 * budget).length;
  log(`playback of query ${args.take} and hit ${hit.motion_id} (${hit.fps.toFixed(2)} fps), ${frames.length} animation frames:`);
  log(`  frame interval ${fmt(st)}; ${dropped} frames over 1.5x the median interval (dropped)`);
  log(`  posing and drawing both skeletons per frame: ${fmt(stats(work))}`);
  log(`  take frames per display frame at 1x: ${(hit.fps * budget / 1000).toFixed(2)}`);
  await page.close();
}

const what = { list, query, playback }[args.what];
if (!what || !args.url) {
  console.error('usage: page_figures.mjs --what list|query|playback --url URL --node-modules DIR [--take ID] ...');
  process.exit(2);
}
const browser = await launch(loadPuppeteer(args['node-modules']), args.chromium);
try {
  await what(browser);
} finally {
  await browser.close();
}
