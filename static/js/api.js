// Thin client of the gncvt REST API (same origin only).

export class ApiError extends Error {
  constructor(status, error) {
    super(error?.message || `HTTP ${status}`);
    this.status = status;
    this.code = error?.code || 'http_error';
    this.field = error?.field || null;
  }
}

async function handle(res) {
  const type = res.headers.get('content-type') || '';
  if (!res.ok) {
    let body = null;
    try { body = type.includes('json') ? await res.json() : { error: { message: await res.text() } }; } catch { /* empty */ }
    throw new ApiError(res.status, body?.error || { message: `HTTP ${res.status}` });
  }
  return type.includes('json') ? res.json() : res.text();
}

export async function getJson(path) {
  return handle(await fetch(path, { headers: { Accept: 'application/json' } }));
}

export async function getText(path) {
  return handle(await fetch(path));
}

export async function postJson(path, body) {
  return handle(await fetch(path, {
    method: 'POST', headers: { 'Content-Type': 'application/json', Accept: 'application/json' }, body: JSON.stringify(body),
  }));
}

export async function postCsv(path, text) {
  return handle(await fetch(path, {
    method: 'POST', headers: { 'Content-Type': 'text/csv', Accept: 'application/json' }, body: text,
  }));
}

export function liveUrl() {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${proto}//${location.host}${apiBase()}/simulations/live`;
}

// The dashboard may be served under a prefix; the API sits beside it.
export function apiBase() {
  return new URL('api/v1', new URL('.', location.href)).pathname.replace(/\/$/, '');
}
