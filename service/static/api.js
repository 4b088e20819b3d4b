// The service's API from the page: relative URLs, errors as the API's own message.

export class ApiError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}

function describeDetail(detail) {
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => {
      const loc = (d.loc || []).filter((x) => x !== "body" && x !== "query").join(".");
      return loc ? `${loc}: ${d.msg}` : d.msg;
    }).join("\n");
  }
  return JSON.stringify(detail);
}

// GET (no body) or POST `body` as JSON to `path`; `format` picks an export; `key` the bearer key.
export async function api(path, { body, format, key } = {}) {
  const headers = { Accept: "application/json" };
  if (key) headers.Authorization = `Bearer ${key}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const url = format && format !== "json" ? `${path}?format=${format}` : path;
  const response = await fetch(url, {
    method: body === undefined ? "GET" : "POST",
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (!response.ok) {
    let message = `${response.status} ${response.statusText}`;
    const text = await response.text();
    try { message = describeDetail(JSON.parse(text).detail); } catch (_) { if (text) message = text; }
    if (response.status === 401) message += "\n(enter the service's API key above)";
    throw new ApiError(response.status, `${response.status}: ${message}`);
  }
  return format && format !== "json" && format !== "joint_trajectory" ? response.text() : response.json();
}
