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
