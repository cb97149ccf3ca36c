/* Compiled kernels of the per-step path (see _native.py): the denoiser's irregular parts, which cost a
 * fixed ~5-10 us per tensor op in torch or numpy and run ~20 ops each there.
 *
 * Plain C99 on raw float32 / int64 / uint8 arrays, no Python API: loaded with ctypes. Built without
 * -ffast-math and with -ffp-contract=off, so that the arithmetic is the same float32 operations, in the same
 * order, as the numpy code it replaces (window_knn gives the same indices, bit for bit).
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#ifdef __SSE__
#include <xmmintrin.h>
#endif

#define FAR 1e15f /* knn.py's _FAR: where invalid points and the window's padding sit */
#define LANES 8   /* points searched together, one per SIMD lane */

/* Inserts v[l] into each lane's ascending list b[0 .. k-1][l], dropping its largest entry:
 * b[a] = min(b[a], max(b[a-1], v)), from the top down, without branches. */
static void insert_lanes(float *b, const float *v, int64_t k)
{
#ifdef __SSE__
    for (int64_t q = 0; q < LANES; q += 4) {
        const __m128 x = _mm_loadu_ps(v + q);
        for (int64_t a = k - 1; a > 0; --a) {
            const __m128 up = _mm_max_ps(_mm_loadu_ps(b + (a - 1) * LANES + q), x);
            _mm_storeu_ps(b + a * LANES + q, _mm_min_ps(_mm_loadu_ps(b + a * LANES + q), up));
        }
        _mm_storeu_ps(b + q, _mm_min_ps(_mm_loadu_ps(b + q), x));
    }
#else
    for (int64_t l = 0; l < LANES; ++l) {
        for (int64_t a = k - 1; a > 0; --a) {
            const float up = b[(a - 1) * LANES + l] > v[l] ? b[(a - 1) * LANES + l] : v[l];
            b[a * LANES + l] = b[a * LANES + l] < up ? b[a * LANES + l] : up;
        }
        b[l] = b[l] < v[l] ? b[l] : v[l];
    }
#endif
}

/* knn.py's _window_knn_numpy (given the same azimuth order) for float32 clouds.
 * p (b, m, dim) points; order (b, m) the stable azimuth order; valid (b, m) 0/1; k <= w + 1;
 * all_valid: every point of every cloud is valid. out (b, m, k): each point's neighbours, ascending in the
 * sorted order (ties broken towards the lower window position, as numpy's keyed partition does).
 * Returns 0; -1 when out of memory; -2 for sizes out of range (k < 1, k > w + 1, w < 0, m < 1). */
int window_knn(const float *p, const int64_t *order, const uint8_t *valid, int64_t b, int64_t m, int64_t dim,
               int64_t k, int64_t w, int all_valid, int64_t *out)
{
    if (k < 1 || w < 0 || k > w + 1 || m < 1 || dim < 1) return -2;
    const int64_t h = w / 2, span = m + w + LANES; /* LANES more: the last lanes may run past the cloud */
    float *pad = malloc(sizeof(float) * (size_t)(dim * span));  /* coordinate-major, sorted, padded */
    uint8_t *vs = malloc((size_t)span);                          /* validity in the padded sorted order */
    float *best_d = malloc(sizeof(float) * (size_t)(k * LANES));
    int64_t *best_c = malloc(sizeof(int64_t) * (size_t)k);
    float *dist = malloc(sizeof(float) * (size_t)((w + 1) * LANES)); /* the window distances of LANES points */
    int32_t below[LANES];                                        /* per lane: entries below its k-th */
    if (!pad || !vs || !best_d || !best_c || !dist) {
        free(pad); free(vs); free(best_d); free(best_c); free(dist);
        return -1;
    }
    for (int64_t c = 0; c < b; ++c) {
        const float *pc = p + c * m * dim;
        const int64_t *oc = order + c * m;
        const uint8_t *vc = valid + c * m;
        int64_t *outc = out + c * m * k;
        for (int64_t i = 0; i < dim * span; ++i) pad[i] = FAR;
        for (int64_t i = 0; i < span; ++i) vs[i] = 0;
        for (int64_t i = 0; i < m; ++i) {
            const int64_t src = oc[i];
            vs[h + i] = vc[src] ? 1 : 0;
            if (all_valid || vs[h + i])
                for (int64_t d = 0; d < dim; ++d) pad[d * span + h + i] = pc[src * dim + d];
        }
        for (int64_t i0 = 0; i0 < m; i0 += LANES) {
            const int64_t lanes = m - i0 < LANES ? m - i0 : LANES;
            /* the window distances of points i0 .. i0 + lanes - 1, laid out dist[j][lane] so that every
             * loop below runs across the lanes: (x_d - y_d)^2 summed over d in order, each step rounded to
             * float32 (numpy's sum over a non-contiguous axis adds the slices one after another) */
            for (int64_t j = 0; j <= w; ++j)
                for (int64_t l = 0; l < LANES; ++l) {
                    const float diff = pad[i0 + l + j] - pad[h + i0 + l];
                    dist[j * LANES + l] = diff * diff;
                }
            for (int64_t d = 1; d < dim; ++d) {
                const float *row = pad + d * span;
                for (int64_t j = 0; j <= w; ++j)
                    for (int64_t l = 0; l < LANES; ++l) {
                        const float diff = row[i0 + l + j] - row[h + i0 + l];
                        dist[j * LANES + l] += diff * diff;
                    }
            }
            /* each lane's k-th smallest distance: a sorted list of the k smallest so far, updated without
             * branches (insert v, drop the largest: b[a] = min(b[a], max(b[a-1], v))) */
            for (int64_t a = 0; a < k * LANES; ++a) best_d[a] = INFINITY;
            for (int64_t j = 0; j <= w; ++j) insert_lanes(best_d, dist + j * LANES, k);
            for (int64_t l = 0; l < LANES; ++l) below[l] = 0;
            for (int64_t j = 0; j <= w; ++j)
                for (int64_t l = 0; l < LANES; ++l) below[l] += dist[j * LANES + l] < best_d[(k - 1) * LANES + l];
            for (int64_t l = 0; l < lanes; ++l) {
                const int64_t i = i0 + l;
                const float kth = best_d[(k - 1) * LANES + l];
                /* the k smallest (dist, j), ascending in j: every j below the k-th distance, and of those
                 * equal to it the first ones (numpy's keyed partition breaks ties towards the lower j) */
                int64_t n = 0, ties = k - below[l];
                for (int64_t j = 0; j <= w && n < k; ++j) {
                    const float v = dist[j * LANES + l];
                    const int take = v < kth || (v == kth && ties > 0);
                    ties -= take && v == kth;
                    best_c[n] = j;
                    n += take;
                }
                int64_t *row = outc + oc[i] * k;
                for (int64_t a = 0; a < k; ++a) {
                    int64_t nbr = best_c[a] + i - h;
                    nbr = nbr < 0 ? 0 : (nbr > m - 1 ? m - 1 : nbr);
                    if (!all_valid && !vs[best_c[a] + i]) nbr = i; /* too few valid candidates: the point itself */
                    row[a] = oc[nbr];
                }
            }
        }
    }
    free(pad); free(vs); free(best_d); free(best_c); free(dist);
    return 0;
}

/* One EdgeConv layer's aggregation: out[i, c] = max(0, max_j y[idx[i, j], c] + y[i, w + c]) for the n rows
 * of y (n, ld) (ld >= 2 w: the neighbour part in columns [0, w), the centre part in [w, 2 w)); idx (n, k)
 * rows of y. out (n, w). */
void gather_max_add_relu(const float *y, int64_t ld, const int64_t *idx, int64_t n, int64_t k, int64_t w,
                         float *out)
{
    for (int64_t i = 0; i < n; ++i) {
        float *o = out + i * w;
        const int64_t *nb = idx + i * k;
        const float *first = y + nb[0] * ld;
        for (int64_t c = 0; c < w; ++c) o[c] = first[c];
        for (int64_t j = 1; j < k; ++j) {
            const float *r = y + nb[j] * ld;
            for (int64_t c = 0; c < w; ++c) o[c] = r[c] > o[c] ? r[c] : o[c];
        }
        const float *centre = y + i * ld + w;
        for (int64_t c = 0; c < w; ++c) {
            const float v = o[c] + centre[c];
            o[c] = v > 0.0f ? v : 0.0f;
        }
    }
}

/* The mean neighbour offset: out[i] = (sum_j p[idx[i, j]]) / k - p[i] of points p (n, 3); idx (n, k). */
void neighbour_mean_offset(const float *p, const int64_t *idx, int64_t n, int64_t k, float *out)
{
    for (int64_t i = 0; i < n; ++i) {
        float s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
        for (int64_t j = 0; j < k; ++j) {
            const float *q = p + idx[i * k + j] * 3;
            s0 += q[0]; s1 += q[1]; s2 += q[2];
        }
        out[i * 3 + 0] = s0 / (float)k - p[i * 3 + 0];
        out[i * 3 + 1] = s1 / (float)k - p[i * 3 + 1];
        out[i * 3 + 2] = s2 / (float)k - p[i * 3 + 2];
    }
}

/* Local shape moments (segnet.py's local_moments) of queries q (b, k, 3) among the valid points p (b, n, 3)
   of their cloud (valid (b, n), or NULL: all valid), for ns scales: neighbour j weighs
   w = max(0, 1 - |p_j - q|^2 / sigma^2), sigma = scale * max(base, per_m |q|). Out (b, k, ns * 10) per scale:
   log c, E[d] / sigma (3), Cov(d) / sigma^2 (6: xx yy zz xy xz yz), with d = p_j - q, c = max(sum w, 1e-6) and
   E the w-weighted mean (sums over c). Sums in double of the offsets d, so no cancellation at long range.
   Per query one vectorisable pass of squared distances over the cloud's valid points, then the sums over the
   points within reach of the largest scale. Returns 0, or -1 when out of memory. */
int local_moments(const float *p, const uint8_t *valid, int64_t b, int64_t n, const float *q, int64_t k,
                  const double *scales, int64_t ns, double base, double per_m, float *out)
{
    float *buf = (float *)malloc((size_t)(4 * n + 1) * sizeof(float));
    int64_t *near = (int64_t *)malloc((size_t)(n + 1) * sizeof(int64_t));
    if (!buf || !near) { free(buf); free(near); return -1; }
    float *xs = buf, *ys = buf + n, *zs = buf + 2 * n, *d2 = buf + 3 * n;
    double smax = 0.0;
    for (int64_t s = 0; s < ns; ++s) smax = scales[s] > smax ? scales[s] : smax;
    for (int64_t c = 0; c < b; ++c) {
        int64_t m = 0;  /* the cloud's valid points, as three arrays */
        for (int64_t j = 0; j < n; ++j) {
            if (valid && !valid[c * n + j]) continue;
            xs[m] = p[(c * n + j) * 3]; ys[m] = p[(c * n + j) * 3 + 1]; zs[m] = p[(c * n + j) * 3 + 2]; ++m;
        }
        for (int64_t i = 0; i < k; ++i) {
            const float *qi = q + (c * k + i) * 3;
            const float fx = qi[0], fy = qi[1], fz = qi[2];
            const double qx = fx, qy = fy, qz = fz;
            double r = sqrt(qx * qx + qy * qy + qz * qz) * per_m;
            if (r < base) r = base;
            for (int64_t j = 0; j < m; ++j) {
                const float dx = xs[j] - fx, dy = ys[j] - fy, dz = zs[j] - fz;
                d2[j] = dx * dx + dy * dy + dz * dz;
            }
            const float reach = (float)(smax * r * smax * r * 1.0001);  /* float rounding of d2: keep the edge */
            int64_t cnt = 0;
            for (int64_t j = 0; j < m; ++j) if (d2[j] < reach) near[cnt++] = j;
            float *o = out + (c * k + i) * ns * 10;
            for (int64_t s = 0; s < ns; ++s) {
                const double sig = scales[s] * r, inv = 1.0 / (sig * sig);
                double m0 = 0, m1 = 0, m2 = 0, m3 = 0, m4 = 0, m5 = 0, m6 = 0, m7 = 0, m8 = 0, m9 = 0;
                for (int64_t t = 0; t < cnt; ++t) {
                    const int64_t j = near[t];
                    const double dx = xs[j] - qx, dy = ys[j] - qy, dz = zs[j] - qz;
                    const double w = 1.0 - (dx * dx + dy * dy + dz * dz) * inv;
                    if (w <= 0.0) continue;
                    m0 += w; m1 += w * dx; m2 += w * dy; m3 += w * dz;
                    m4 += w * dx * dx; m5 += w * dy * dy; m6 += w * dz * dz;
                    m7 += w * dx * dy; m8 += w * dx * dz; m9 += w * dy * dz;
                }
                float *f = o + s * 10;
                if (m0 < 1e-6) {  /* (almost) no neighbour: the moments about the origin over c = 1e-6, as the torch path */
                    const double cw = 1e-6;
                    const double mx = (m1 + qx * m0) / cw, my = (m2 + qy * m0) / cw, mz = (m3 + qz * m0) / cw;
                    const double sxx = (m4 + 2 * qx * m1 + qx * qx * m0) / cw, syy = (m5 + 2 * qy * m2 + qy * qy * m0) / cw;
                    const double szz = (m6 + 2 * qz * m3 + qz * qz * m0) / cw;
                    const double sxy = (m7 + qx * m2 + qy * m1 + qx * qy * m0) / cw;
                    const double sxz = (m8 + qx * m3 + qz * m1 + qx * qz * m0) / cw;
                    const double syz = (m9 + qy * m3 + qz * m2 + qy * qz * m0) / cw;
                    f[0] = (float)log(cw);
                    f[1] = (float)((mx - qx) / sig); f[2] = (float)((my - qy) / sig); f[3] = (float)((mz - qz) / sig);
                    f[4] = (float)((sxx - mx * mx) * inv); f[5] = (float)((syy - my * my) * inv);
                    f[6] = (float)((szz - mz * mz) * inv); f[7] = (float)((sxy - mx * my) * inv);
                    f[8] = (float)((sxz - mx * mz) * inv); f[9] = (float)((syz - my * mz) * inv);
                    continue;
                }
                const double ex = m1 / m0, ey = m2 / m0, ez = m3 / m0;
                f[0] = (float)log(m0);
                f[1] = (float)(ex / sig); f[2] = (float)(ey / sig); f[3] = (float)(ez / sig);
                f[4] = (float)((m4 / m0 - ex * ex) * inv); f[5] = (float)((m5 / m0 - ey * ey) * inv);
                f[6] = (float)((m6 / m0 - ez * ez) * inv); f[7] = (float)((m7 / m0 - ex * ey) * inv);
                f[8] = (float)((m8 / m0 - ex * ez) * inv); f[9] = (float)((m9 / m0 - ey * ez) * inv);
            }
        }
    }
    free(buf); free(near);
    return 0;
}
