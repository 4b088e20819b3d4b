// Linkage geometry for drawing: joint positions, progress along a path, view boxes.

// Joint positions (n+1, 2) of the configuration `theta` (n,) with lengths `L` (n,).
export function joints(L, theta) {
  const n = L.length;
  const pts = new Float64Array(2 * (n + 1));
  let x = 0, y = 0;
  for (let i = 0; i < n; i++) {
    x += L[i] * Math.cos(theta[i]);
    y += L[i] * Math.sin(theta[i]);
    pts[2 * i + 2] = x;
    pts[2 * i + 3] = y;
  }
  return pts;
}

// Progress parameter (K,) in [0, 1]: normalised arc length of the path in angle space.
export function progressOf(path) {
  const K = path.length;
  const s = new Float64Array(K);
  for (let k = 1; k < K; k++) {
    let d = 0;
    const a = path[k - 1], b = path[k];
    for (let i = 0; i < a.length; i++) d += (b[i] - a[i]) ** 2;
    s[k] = s[k - 1] + Math.sqrt(d);
  }
  const total = s[K - 1];
  for (let k = 0; k < K; k++) s[k] = total > 0 ? s[k] / total : k / Math.max(K - 1, 1);
  return s;
}

// The sample of `s` (sorted) nearest below `p`: every drawn frame is an exactly closed sample.
export function sampleAt(s, p) {
  let lo = 0, hi = s.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (s[mid] <= p) lo = mid; else hi = mid - 1;
  }
  return lo;
}

// A view box holding every joint of up to 64 frames of each configuration list.
export function viewBox(L, configs) {
  let xmin = 0, xmax = 0, ymin = 0, ymax = 0;
  for (const list of configs) {
    const stride = Math.max(1, Math.floor(list.length / 64));
    for (let k = 0; k < list.length; k += stride) {
      const pts = joints(L, list[k]);
      for (let i = 0; i < pts.length; i += 2) {
        xmin = Math.min(xmin, pts[i]); xmax = Math.max(xmax, pts[i]);
        ymin = Math.min(ymin, pts[i + 1]); ymax = Math.max(ymax, pts[i + 1]);
      }
    }
    const last = joints(L, list[list.length - 1]);
    for (let i = 0; i < last.length; i += 2) {
      xmin = Math.min(xmin, last[i]); xmax = Math.max(xmax, last[i]);
      ymin = Math.min(ymin, last[i + 1]); ymax = Math.max(ymax, last[i + 1]);
    }
  }
  const pad = 0.06 * Math.max(xmax - xmin, ymax - ymin, 1e-9);
  return { xmin: xmin - pad, xmax: xmax + pad, ymin: ymin - pad, ymax: ymax + pad };
}
