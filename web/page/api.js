// The page's only link to the world: motionsearch-web's JSON API (docs/web.md).
// Every failure becomes an ApiError carrying the HTTP status and the JSON
// error's status and message, so the page can always say what went wrong.

export class ApiError extends Error {
  constructor(httpStatus, status, message, path) {
    super(message);
    this.httpStatus = httpStatus;  // 0 when the server could not be reached
    this.status = status;          // e.g. "NOT_FOUND", "UNAVAILABLE"
    this.path = path;
  }
  describe() {
    const code = this.httpStatus ? `HTTP ${this.httpStatus} ${this.status}` : this.status;
    return `${code}: ${this.message} (${this.path})`;
  }
}

const kTimeoutMs = 30000;  // above the server's own gRPC deadline (--deadline-ms, 10 s by default)

async function request(method, path, { json, form } = {}) {
  const init = { method, headers: {}, signal: AbortSignal.timeout(kTimeoutMs) };
  if (json !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(json);
  } else if (form !== undefined) {
    init.body = form;
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (e) {
    const why = e.name === 'TimeoutError' ? `no answer within ${kTimeoutMs / 1000} s` : `the web server cannot be reached (${e.message})`;
    throw new ApiError(0, 'NETWORK', why, path);
  }
  const text = await response.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (!response.ok) {
    if (body && body.error) throw new ApiError(response.status, body.error.status || 'ERROR', body.error.message || '', path);
    throw new ApiError(response.status, response.statusText || 'ERROR', text.slice(0, 300) || 'no error message', path);
  }
  if (body === null) throw new ApiError(response.status, 'BAD_ANSWER', `expected JSON, got ${JSON.stringify(text.slice(0, 80))}`, path);
  return body;
}

function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== '') q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `?${s}` : '';
}

export function frameRange(frames) {
  if (!frames) return '';
  const [a, b] = frames;
  return `${a ?? ''}:${b ?? ''}`;
}

export const api = {
  status: () => request('GET', '/api/status'),
  motions: (params) => request('GET', `/api/motions${query(params)}`),
  motion: (id) => request('GET', `/api/motions/${encodeURIComponent(id)}`),
  animation: (id, frames, mirror) =>
    request('GET', `/api/motions/${encodeURIComponent(id)}/animation${query({ frames: frameRange(frames), mirror: mirror ? 1 : '' })}`),
  exportUrl: (id, frames, mirror) =>
    `/api/motions/${encodeURIComponent(id)}/export.bvh${query({ frames: frameRange(frames), mirror: mirror ? 1 : 0 })}`,
  upload: (files) => {
    const form = new FormData();
    for (const f of files) form.append(/\.asf$/i.test(f.name) ? 'asf' : 'file', f, f.name);
    return request('POST', '/api/uploads', { form });
  },
  search: (body) => request('POST', '/api/search', { json: body }),
};
