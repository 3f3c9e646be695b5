// The page: takes, query, hits and the side-by-side viewer, wired to the JSON
// API of docs/web.md. Only one page of takes is ever in the DOM, so the list
// stays fast with tens of thousands of takes, and three.js (the viewer) is
// loaded only after the first page of takes is listed. `window.motionsearchPage` is a
// read-only view of the state, for the browser tests and the timing script.
import { api, ApiError } from './api.js';
import { BodyDiagram } from './body.js';

const $ = (id) => document.getElementById(id);
const kTakesPerPage = 50;

const state = {
  ready: false,
  status: null,
  nodes: [],
  leaves: [],
  takes: { offset: 0, total: 0, rows: [], partial: false, loads: 0 },
  query: { source: 'take', motion: null, upload: null, frames: null },
  hits: [],
  response: null,
  searchRequest: null,
  selectedHit: null,
  lastError: null,
  errors: 0,
  timing: { firstTakesRenderMs: null, firstTakesListedAt: null, lastSearchRoundTripMs: null, lastSearchServerMs: null, searches: [] },
  frameTimes: [],  // ms between animation frames while playing
  renderTimes: [], // ms spent posing and drawing both views per frame while playing
  player: { playing: false, t: 0, speed: 1, loop: true, length: 0 },
};
let body = null;
let queryView = null;
let hitView = null;
const animationCache = new Map();

// ---- errors ------------------------------------------------------------

function showError(e, context) {
  const err = e instanceof ApiError ? e : new ApiError(0, 'PAGE_ERROR', e && e.message ? e.message : String(e), context || '');
  state.lastError = { httpStatus: err.httpStatus, status: err.status, message: err.message, path: err.path, context: context || '' };
  state.errors += 1;
  $('error-text').textContent = `${context ? context + ' failed — ' : ''}${err.describe()}`;
  $('error').hidden = false;
  console.error(context, err);
}

function clearError() {
  $('error').hidden = true;
}

async function guarded(context, fn) {
  try {
    return await fn();
  } catch (e) {
    showError(e, context);
    return undefined;
  }
}

// ---- status ------------------------------------------------------------

async function loadStatus() {
  const s = await api.status();
  state.status = s;
  state.nodes = s.nodes;
  state.leaves = s.nodes.filter((n) => n.leaf).map((n) => n.name);
  const backend = s.backend ? `${s.backend.mode} ${s.backend.target}` : '';
  $('status').textContent = `${s.num_motions} takes · ${s.num_shards} shards · ${s.healthy ? 'healthy' : 'NOT healthy'} · ${backend}`;
  const shardSelect = $('take-shard');
  for (let i = 0; i < s.num_shards; ++i) shardSelect.add(new Option(String(i), String(i)));
  const preset = $('preset');
  for (const name of Object.keys(s.presets || {})) preset.add(new Option(name, name));
  body = new BodyDiagram($('body-diagram'), $('weights'), s.nodes, () => {
    refreshHighlight();
  });
  const baseNode = $('hybrid-base-node');
  for (const n of s.nodes) baseNode.add(new Option(n.name, n.name));
  baseNode.value = 'lower_body';
}

// ---- takes -------------------------------------------------------------

function takesFilter() {
  return {
    q: $('take-filter').value.trim(),
    min_duration_s: $('take-min').value,
    max_duration_s: $('take-max').value,
    shard: $('take-shard').value,
  };
}

async function loadTakes(offset) {
  const started = performance.now();
  const answer = await api.motions({ ...takesFilter(), offset, limit: kTakesPerPage });
  Object.assign(state.takes, { offset: answer.offset, total: answer.total, rows: answer.motions, partial: answer.partial });
  renderTakes();
  state.takes.loads += 1;
  if (state.timing.firstTakesRenderMs === null) {
    // From the navigation's start: the first page of takes is in the DOM.
    state.timing.firstTakesListedAt = performance.now();
    state.timing.firstTakesRenderMs = state.timing.firstTakesListedAt - started;
    performance.mark('takes-listed');
  }
}

function renderTakes() {
  const tbody = $('takes-body');
  const rows = state.takes.rows.map((m) => {
    const tr = document.createElement('tr');
    tr.dataset.testid = 'take-row';
    tr.dataset.id = m.id;
    if (state.query.motion && state.query.motion.id === m.id) tr.className = 'selected';
    for (const v of [m.id, m.duration_s.toFixed(1), Number(m.fps.toFixed(2)), m.num_frames, m.shard]) {
      const td = document.createElement('td');
      td.textContent = String(v);
      tr.appendChild(td);
    }
    tr.addEventListener('click', () => pickTake(m));
    return tr;
  });
  tbody.replaceChildren(...rows);
  const { offset, total } = state.takes;
  const last = Math.min(offset + rows.length, total);
  $('takes-count').textContent = total ? `${offset + 1}–${last} of ${total}${state.takes.partial ? ' (partial)' : ''}` : 'no takes';
  $('takes-prev').disabled = offset === 0;
  $('takes-next').disabled = last >= total;
}

let filterTimer = null;
function onFilterChanged() {
  clearTimeout(filterTimer);
  filterTimer = setTimeout(() => guarded('listing the takes', () => loadTakes(0)), 200);
}

// ---- query -------------------------------------------------------------

function pickTake(m) {
  state.query.motion = m;
  state.query.frames = [0, m.num_frames];
  $('query-take').value = m.id;
  $('source-take').checked = true;
  state.query.source = 'take';
  syncRangeInputs();
  renderTakes();
}

async function onQueryTakeTyped() {
  const id = $('query-take').value.trim();
  if (!id) return;
  const found = await guarded(`looking up take '${id}'`, () => api.motion(id));
  if (found) pickTake(found);
  else $('query-take').value = state.query.motion ? state.query.motion.id : '';
}

function queryLength() {
  if (state.query.source === 'upload') return state.query.upload ? state.query.upload.num_frames : 0;
  return state.query.motion ? state.query.motion.num_frames : 0;
}

function syncRangeInputs() {
  const n = queryLength();
  if (!state.query.frames || state.query.frames[1] > n) state.query.frames = [0, n];
  $('query-begin').value = state.query.frames[0];
  $('query-end').value = state.query.frames[1];
  $('query-begin').max = $('query-end').max = String(n);
  drawTimeline();
}

function drawTimeline() {
  const c = $('timeline-canvas');
  const g = c.getContext('2d');
  const n = queryLength();
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = '#c9cfe6';
  g.fillRect(0, 8, c.width, 12);
  if (!n) {
    $('query-range-info').textContent = 'no query yet';
    return;
  }
  const [a, b] = state.query.frames;
  g.fillStyle = '#4a7bd0';
  g.fillRect((a / n) * c.width, 4, Math.max(2, ((b - a) / n) * c.width), 20);
  const fps = state.query.source === 'upload' ? state.query.upload.fps : state.query.motion.fps;
  $('query-range-info').textContent = `${b - a} of ${n} frames (${((b - a) / fps).toFixed(2)} s)`;
}

function timelineFrame(ev) {
  const c = $('timeline-canvas');
  const r = c.getBoundingClientRect();
  return Math.round(Math.min(Math.max((ev.clientX - r.left) / r.width, 0), 1) * queryLength());
}

function setupTimeline() {
  const c = $('timeline-canvas');
  let anchor = null;
  c.addEventListener('pointerdown', (ev) => {
    if (!queryLength()) return;
    anchor = timelineFrame(ev);
    c.setPointerCapture(ev.pointerId);
  });
  c.addEventListener('pointermove', (ev) => {
    if (anchor === null) return;
    const f = timelineFrame(ev);
    state.query.frames = [Math.min(anchor, f), Math.max(anchor, f)];
    syncRangeInputs();
  });
  c.addEventListener('pointerup', () => {
    anchor = null;
    if (state.query.frames[1] <= state.query.frames[0]) state.query.frames = [0, queryLength()];
    syncRangeInputs();
  });
  const typed = () => {
    const a = Number($('query-begin').value);
    const b = Number($('query-end').value);
    state.query.frames = [a, b];
    drawTimeline();
  };
  $('query-begin').addEventListener('change', typed);
  $('query-end').addEventListener('change', typed);
}

async function onUpload() {
  const files = [...$('upload-file').files];
  if (files.length === 0) return;
  $('upload-info').textContent = `uploading ${files.map((f) => f.name).join(', ')}…`;
  const u = await guarded('uploading the query file', () => api.upload(files));
  if (!u) {
    $('upload-info').textContent = 'upload refused';
    return;
  }
  state.query.upload = u;
  state.query.source = 'upload';
  state.query.frames = [0, u.num_frames];
  $('source-upload').checked = true;
  $('upload-info').textContent = `${u.name}: ${u.num_frames} frames at ${u.fps} fps (${u.upload_id})`;
  syncRangeInputs();
}

function addHybridPart() {
  const row = document.createElement('div');
  row.className = 'part-row';
  const node = document.createElement('select');
  for (const n of state.nodes) node.add(new Option(n.name, n.name));
  node.value = 'upper_body';
  const take = Object.assign(document.createElement('input'), { placeholder: 'take id', className: 'part-take' });
  const from = Object.assign(document.createElement('input'), { type: 'number', placeholder: 'from', min: '0' });
  const to = Object.assign(document.createElement('input'), { type: 'number', placeholder: 'to', min: '0' });
  const remove = Object.assign(document.createElement('button'), { type: 'button', textContent: '×' });
  remove.addEventListener('click', () => row.remove());
  row.append(node, take, from, to, remove);
  row.hybridPart = () => {
    const source = { motion_id: take.value.trim() };
    if (from.value !== '' || to.value !== '') source.frames = [from.value === '' ? 0 : Number(from.value), to.value === '' ? null : Number(to.value)];
    return { node: node.value, source };
  };
  $('hybrid-parts').appendChild(row);
}

function querySource() {
  const [a, b] = state.query.frames || [];
  const whole = a === 0 && b === queryLength();
  if (state.query.source === 'upload') {
    if (!state.query.upload) throw new ApiError(0, 'NO_QUERY', 'choose a file to upload first', 'query');
    return whole ? { upload_id: state.query.upload.upload_id } : { upload_id: state.query.upload.upload_id, frames: [a, b] };
  }
  if (!state.query.motion) throw new ApiError(0, 'NO_QUERY', 'pick a take (or type its id) first', 'query');
  return whole ? { motion_id: state.query.motion.id } : { motion_id: state.query.motion.id, frames: [a, b] };
}

function searchRequest() {
  if (!state.status) throw new ApiError(0, 'NO_STATUS', 'the server status could not be read (see the error before); reload the page', 'query');
  const source = querySource();
  const request = {};
  if ($('hybrid-on').checked) {
    request.parts = [{ node: $('hybrid-base-node').value, source }, ...[...$('hybrid-parts').children].map((r) => r.hybridPart())];
  } else {
    request.query = source;
  }
  request.top_n = Number($('top-n').value) || 10;
  const preset = $('preset').value;
  const presetWeights = preset ? state.status.presets[preset] : null;
  if (preset) request.preset = preset;
  // Only the weights that differ from the preset's (or from 1 without one).
  const weights = {};
  for (const n of state.nodes) {
    const base = presetWeights ? presetWeights[n.name] ?? 0 : 1;
    if (body.weights[n.name] !== base) weights[n.name] = body.weights[n.name];
  }
  if (Object.keys(weights).length) request.weights = weights;
  if ($('mode').value) request.mode = $('mode').value;
  if ($('mirror').value) request.mirror = $('mirror').value === '1';
  if ($('include-self').checked) request.include_self = true;
  return request;
}

async function search() {
  let request;
  try {
    request = searchRequest();
  } catch (e) {
    showError(e, 'making the query');
    return;
  }
  $('search-button').disabled = true;
  $('search-info').textContent = 'searching…';
  const started = performance.now();
  try {
    const answer = await api.search(request);
    const roundTrip = performance.now() - started;
    state.searchRequest = request;
    state.response = answer;
    state.hits = answer.hits;
    state.queryAnimationSource = { ...request.query || request.parts[0].source, mirror: false };
    renderHits();
    state.timing.lastSearchRoundTripMs = performance.now() - started;
    state.timing.lastSearchServerMs = answer.elapsed_ms;
    state.timing.searches.push({ roundTripMs: roundTrip, renderedMs: state.timing.lastSearchRoundTripMs, serverMs: answer.elapsed_ms });
    clearError();
  } catch (e) {
    $('search-info').textContent = '';
    showError(e, 'the search');
  } finally {
    $('search-button').disabled = false;
  }
}

// ---- hits --------------------------------------------------------------

function renderHits() {
  const r = state.response;
  $('search-info').textContent = `${r.hits.length} of ${r.motions_searched} takes searched · ${r.elapsed_ms.toFixed(1)} ms on the server`;
  const cov = $('coverage');
  if (r.partial || r.shards_answered < r.shards_total) {
    const errs = (r.shard_errors || []).map((e) => (typeof e === 'string' ? e : JSON.stringify(e))).join('; ');
    cov.textContent = `Partial answer: ${r.shards_answered} of ${r.shards_total} shards answered${errs ? ` — ${errs}` : ''}`;
    cov.hidden = false;
  } else {
    cov.hidden = true;
  }
  const rows = r.hits.map((h, i) => {
    const tr = document.createElement('tr');
    tr.dataset.testid = 'hit-row';
    tr.dataset.id = h.motion_id;
    tr.dataset.rank = String(h.rank);
    const cells = [
      String(h.rank),
      h.motion_id + (h.mirrored ? ' (mirrored)' : ''),
      h.score.toFixed(3),
      `${h.frames[0]}–${h.frames[1]}`,
      h.query_frames && h.query_frames[1] > 0 ? `${h.query_frames[0]}–${h.query_frames[1]}` : '',
    ];
    for (const c of cells) {
      const td = document.createElement('td');
      td.textContent = c;
      tr.appendChild(td);
    }
    const bars = document.createElement('td');
    bars.appendChild(scoreBars(h.node_scores));
    tr.appendChild(bars);
    const actions = document.createElement('td');
    const link = document.createElement('a');
    link.href = api.exportUrl(h.motion_id, h.frames, h.mirrored);
    link.download = `${h.motion_id}_${h.frames[0]}-${h.frames[1]}.bvh`;
    link.textContent = 'BVH';
    link.className = 'export';
    link.dataset.testid = 'export-link';
    link.addEventListener('click', (ev) => ev.stopPropagation());
    actions.appendChild(link);
    tr.appendChild(actions);
    tr.addEventListener('click', () => guarded(`loading hit ${h.motion_id}`, () => watch(i)));
    return tr;
  });
  $('results-body').replaceChildren(...rows);
}

function scoreBars(scores) {
  const div = document.createElement('div');
  div.className = 'bars';
  const lo = Math.min(0, ...scores);
  const hi = Math.max(1, ...scores);
  scores.forEach((s, i) => {
    const node = state.nodes[i];
    const span = document.createElement('span');
    span.style.height = `${Math.max(1, ((s - lo) / (hi - lo)) * 18)}px`;
    if (node && node.leaf) span.className = 'leaf';
    span.title = `${node ? node.name : i}: ${s.toFixed(3)}`;
    div.appendChild(span);
  });
  return div;
}

// ---- viewer ------------------------------------------------------------

async function animationOf(id, mirror) {
  const key = `${id}|${mirror ? 1 : 0}`;
  if (!animationCache.has(key)) {
    const promise = api.animation(id, null, mirror);
    animationCache.set(key, promise);
    promise.catch(() => animationCache.delete(key));
  }
  return animationCache.get(key);
}

// The leaves to highlight: the weighted leaves, or the hit's best-scoring
// ones (within 0.1 of its best leaf score) — the "highlight" control says which.
function highlightedLeaves(hit) {
  if (!hit) return new Set();
  if ($('highlight').value === 'weighted') return new Set(state.leaves.filter((n) => body.effective(n)));
  const leafScores = state.nodes.map((n, i) => [n, hit.node_scores[i]]).filter(([n]) => n.leaf && body.effective(n.name));
  if (leafScores.length === 0) return new Set();
  const best = Math.max(...leafScores.map(([, s]) => s));
  return new Set(leafScores.filter(([, s]) => s >= best - 0.1).map(([n]) => n.name));
}

function refreshHighlight() {
  const leaves = highlightedLeaves(state.selectedHit);
  if (queryView) queryView.setHighlight(leaves);
  if (hitView) hitView.setHighlight(leaves);
  state.highlighted = [...leaves];
}

async function watch(i) {
  await loadViewer();
  const hit = state.hits[i];
  state.selectedHit = hit;
  state.viewerReady = false;
  for (const tr of $('results-body').children) tr.classList.toggle('selected', tr.dataset.rank === String(hit.rank));
  const src = state.queryAnimationSource;
  const queryAnim = src.upload_id
    ? { bvh: state.query.upload.bvh, joint_nodes: state.query.upload.joint_nodes, fps: state.query.upload.fps, frames: [0, state.query.upload.num_frames], id: state.query.upload.name }
    : await animationOf(src.motion_id, false);
  const hitAnim = await animationOf(hit.motion_id, hit.mirrored);
  const queryStart = hit.query_frames && hit.query_frames[1] > 0 ? hit.query_frames[0] : (src.frames ? src.frames[0] : 0);
  queryView.load({ bvhText: queryAnim.bvh, jointNodes: queryAnim.joint_nodes, fps: queryAnim.fps, firstFrame: queryAnim.frames[0], startFrame: queryStart });
  hitView.load({ bvhText: hitAnim.bvh, jointNodes: hitAnim.joint_nodes, fps: hitAnim.fps, firstFrame: hitAnim.frames[0], startFrame: hit.frames[0] });
  const queryRange = hit.query_frames && hit.query_frames[1] > 0 ? (hit.query_frames[1] - hit.query_frames[0]) / queryAnim.fps : queryView.remaining();
  state.player.rangeLength = Math.max((hit.frames[1] - hit.frames[0]) / hitAnim.fps, queryRange);
  state.player.fullLength = Math.max(queryView.remaining(), hitView.remaining());
  $('query-caption').textContent = `query: ${src.upload_id ? state.query.upload.name : src.motion_id} from frame ${queryStart}`;
  $('hit-caption').textContent = `hit #${hit.rank}: ${hit.motion_id}${hit.mirrored ? ' (mirrored)' : ''} frames ${hit.frames[0]}–${hit.frames[1]}`;
  $('viewer-info').textContent = `${hit.motion_id} · score ${hit.score.toFixed(3)}`;
  refreshHighlight();
  setTime(0);
  state.viewerReady = true;
}

function playerLength() {
  return state.player.loop ? state.player.rangeLength || 0 : state.player.fullLength || 0;
}

function setTime(t) {
  const len = playerLength();
  state.player.t = len > 0 ? ((t % len) + len) % len : 0;
  queryView.setTime(state.player.t);
  hitView.setTime(state.player.t);
  $('time').textContent = `${state.player.t.toFixed(2)} s`;
  if (!scrubbing) $('scrub').value = String(len > 0 ? Math.round((state.player.t / len) * 1000) : 0);
}

let scrubbing = false;
let lastFrame = null;

function tick(now) {
  if (state.player.playing && queryView.loaded) {
    if (lastFrame !== null) {
      const dt = now - lastFrame;
      state.frameTimes.push(dt);
      if (state.frameTimes.length > 2000) state.frameTimes.shift();
      const started = performance.now();
      setTime(state.player.t + (dt / 1000) * state.player.speed);
      queryView.render();
      hitView.render();
      state.renderTimes.push(performance.now() - started);
      if (state.renderTimes.length > 2000) state.renderTimes.shift();
    }
    lastFrame = now;
  } else {
    lastFrame = null;
    queryView.render();
    hitView.render();
  }
  requestAnimationFrame(tick);
}

// The viewer module (and three.js with it), imported once, on first need.
let viewerLoading = null;
function loadViewer() {
  if (!viewerLoading) {
    viewerLoading = import('./viewer.js').then(({ SkeletonView }) => {
      queryView = new SkeletonView($('query-canvas'));
      hitView = new SkeletonView($('hit-canvas'));
      requestAnimationFrame(tick);
    });
    viewerLoading.catch(() => { viewerLoading = null; });
  }
  return viewerLoading;
}

function setupPlayer() {
  $('play').addEventListener('click', () => {
    state.player.playing = !state.player.playing && !!queryView && queryView.loaded;
    $('play').textContent = state.player.playing ? '❚❚ pause' : '▶ play';
  });
  $('scrub').addEventListener('input', () => {
    if (!queryView || !queryView.loaded) return;
    scrubbing = true;
    setTime((Number($('scrub').value) / 1000) * playerLength());
    scrubbing = false;
  });
  $('speed').addEventListener('change', () => { state.player.speed = Number($('speed').value); });
  $('loop').addEventListener('change', () => {
    state.player.loop = $('loop').checked;
    if (queryView && queryView.loaded) setTime(Math.min(state.player.t, playerLength()));
  });
  $('highlight').addEventListener('change', refreshHighlight);
}

// ---- start -------------------------------------------------------------

function copy(v) {
  return v === undefined ? undefined : JSON.parse(JSON.stringify(v));
}

window.motionsearchPage = Object.freeze({
  get ready() { return state.ready; },
  get takes() { return { offset: state.takes.offset, total: state.takes.total, ids: state.takes.rows.map((m) => m.id), loads: state.takes.loads }; },
  get query() { return copy(state.query.source === 'upload' ? { source: 'upload', upload_id: state.query.upload && state.query.upload.upload_id, frames: state.query.frames } : { source: 'take', motion_id: state.query.motion && state.query.motion.id, frames: state.query.frames }); },
  get searchRequest() { return copy(state.searchRequest); },
  get hits() { return copy(state.hits); },
  get response() { return copy(state.response); },
  get selectedHit() { return copy(state.selectedHit); },
  get viewerReady() { return !!state.viewerReady; },
  get highlighted() { return copy(state.highlighted || []); },
  get player() { return copy(state.player); },
  get lastError() { return copy(state.lastError); },
  get errors() { return state.errors; },
  get timing() { return copy(state.timing); },
  get frameTimes() { return state.frameTimes.slice(); },
  get renderTimes() { return state.renderTimes.slice(); },
});

async function start() {
  $('error-close').addEventListener('click', clearError);
  window.addEventListener('error', (ev) => showError(ev.error || ev.message, 'the page'));
  window.addEventListener('unhandledrejection', (ev) => showError(ev.reason, 'the page'));
  setupTimeline();
  setupPlayer();
  for (const id of ['take-filter', 'take-min', 'take-max', 'take-shard']) $(id).addEventListener('input', onFilterChanged);
  $('takes-prev').addEventListener('click', () => guarded('listing the takes', () => loadTakes(Math.max(0, state.takes.offset - kTakesPerPage))));
  $('takes-next').addEventListener('click', () => guarded('listing the takes', () => loadTakes(state.takes.offset + kTakesPerPage)));
  $('query-take').addEventListener('change', onQueryTakeTyped);
  $('upload-file').addEventListener('change', onUpload);
  $('source-take').addEventListener('change', () => { state.query.source = 'take'; state.query.frames = null; syncRangeInputs(); });
  $('source-upload').addEventListener('change', () => { state.query.source = 'upload'; state.query.frames = null; syncRangeInputs(); });
  $('hybrid-add').addEventListener('click', addHybridPart);
  $('search-button').addEventListener('click', search);
  $('preset').addEventListener('change', () => {
    const p = $('preset').value;
    body.setAll(p ? state.status.presets[p] : Object.fromEntries(state.nodes.map((n) => [n.name, 1])));
  });
  // The list does not need the status: both at once, for a fast first render.
  await Promise.all([guarded('reading the server status', loadStatus), guarded('listing the takes', () => loadTakes(0))]);
  if (!state.status) $('status').textContent = 'no server status (see the error above)';
  drawTimeline();
  state.ready = true;
  await guarded('loading the 3D viewer (three.js)', loadViewer);
}

start();
