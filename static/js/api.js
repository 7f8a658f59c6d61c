// Thin client of the gncvt REST API (same origin only).

export class ApiError extends Error {
  constructor(status, error) {
    super(error?.message || `The server answered HTTP ${status}.`);
    this.status = status;
    this.code = error?.code || 'http_error';
    this.field = error?.field || null;
  }
}

/** The server could not be reached at all (fetch rejected: server down, network gone). */
export class NetworkError extends Error {
  constructor() {
    super(`The server did not answer: is it running? (no answer from ${location.host})`);
    this.network = true;
  }
}

/** A sentence for any error a request may end in (never "TypeError: Failed to fetch"). */
export function errorText(e) {
  if (e instanceof ApiError || e instanceof NetworkError) return e.message;
  if (e instanceof TypeError) return new NetworkError().message;
  return e?.message || String(e);
}

async function send(path, init) {
  try {
    return await fetch(path, init);
  } catch (e) {
    if (e?.name === 'AbortError') throw e;
    throw new NetworkError();
  }
}

async function handle(res) {
  const type = res.headers.get('content-type') || '';
  if (!res.ok) {
    let body = null;
    try { body = type.includes('json') ? await res.json() : { error: { message: await res.text() } }; } catch { /* empty */ }
    throw new ApiError(res.status, body?.error || { message: `The server answered HTTP ${res.status}.` });
  }
  return type.includes('json') ? res.json() : res.text();
}

export async function getJson(path) {
  return handle(await send(path, { headers: { Accept: 'application/json' } }));
}

export async function getText(path) {
  return handle(await send(path));
}

/** A CSV answer as text (Accept: text/csv); a non-2xx answer throws its ApiError. */
export async function getCsv(path) {
  return handle(await send(path, { headers: { Accept: 'text/csv' } }));
}

/** DELETE; the JSON answer, a non-2xx answer throws its ApiError. */
export async function deleteJson(path) {
  return handle(await send(path, { method: 'DELETE', headers: { Accept: 'application/json' } }));
}

export async function postJson(path, body) {
  return handle(await send(path, {
    method: 'POST', headers: { 'Content-Type': 'application/json', Accept: 'application/json' }, body: JSON.stringify(body),
  }));
}

export async function postCsv(path, text) {
  return handle(await send(path, {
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
