/* The flight stack of every drone flown in one physics substep: cascaded controller, motor lag, rotor
 * wrench and drag, in double precision and in the order of controller.py / quadrotor.py's numpy path
 * (which is the reference: the tests compare the two). State arrays are indexed by global drone index
 * d = idx[i]; command and output rows by i. `state` rows are (position 3, quaternion x y z w 4, velocity 3,
 * angular velocity 3), world frame, as PyBullet reports them. Built by uav_torchrl/sim/native.py. */
#include <math.h>
#include <stdint.h>

static const double PI = 3.141592653589793; /* math.pi: -std=c99 has no PI */

enum { K_G, K_MASS, K_KV, K_KVZ, K_KI, K_LIM, K_DXY, K_DZ, K_FZMIN, K_FMAX, K_FMAX2, K_KATT, K_KYAW, K_MR, K_KX, K_KY,
       K_KZ, K_CX, K_CY, K_CZ, K_TANTILT, K_DT, K_ALPHA, K_MAXRPM, K_KF, K_DRAGXY, K_DRAGZ, K_ROWS };
/* K_ROWS: the allocation rows 1..3 (tau_x, tau_y, tau_z; 12 values), then the mixer (16 values) */

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double wrap(double a) {
    /* Python's / numpy's float modulo: the result has the sign of the divisor */
    const double two_pi = 2.0 * PI;
    double r = fmod(a + PI, two_pi);
    if (r != 0.0 && r < 0.0) r += two_pi;
    return r - PI;
}

/* out rows (M, 9): the world force (3), torque (3) and the drone's position (3, the force's point) */
void flight_step(int64_t m, const int64_t *idx, const double *rot_all, const double *state, const double *cmd,
                 double *integral, double *yaw_sp, double *rpm_all, const double *wind_all, double *last_thrust,
                 const double *k, double *out) {
    const double *rows = k + K_ROWS, *mixer = k + K_ROWS + 12;
    for (int64_t i = 0; i < m; i++) {
        const int64_t d = idx[i];
        const double *r = rot_all + 9 * d, *v = state + 13 * d + 7, *w = state + 13 * d + 10, *c = cmd + 4 * i;
        double *it = integral + 3 * d;
        /* 1. velocity loop -> desired force (world), with drag feed-forward */
        double ex = c[0] - v[0], ey = c[1] - v[1], ez = c[2] - v[2];
        double fx = k[K_MASS] * (k[K_KV] * ex + it[0]) + k[K_DXY] * v[0];
        double fy = k[K_MASS] * (k[K_KV] * ey + it[1]) + k[K_DXY] * v[1];
        double fz_raw = k[K_MASS] * (k[K_KVZ] * ez + it[2] + k[K_G]) + k[K_DZ] * v[2];
        double fz = clip(fz_raw, k[K_FZMIN], k[K_FMAX]);
        double horiz = hypot(fx, fy);
        double room = k[K_FMAX2] - fz * fz;
        double max_horiz = fmin(fz * k[K_TANTILT], sqrt(room > 0.0 ? room : 0.0));
        int saturated = horiz > max_horiz;
        if (saturated) {
            double s = max_horiz / horiz;
            fx = fx * s;
            fy = fy * s;
        } else {
            it[0] = clip(it[0] + k[K_KI] * ex, -k[K_LIM], k[K_LIM]);
            it[1] = clip(it[1] + k[K_KI] * ey, -k[K_LIM], k[K_LIM]);
        }
        if (fz == fz_raw) it[2] = clip(it[2] + k[K_KI] * ez, -k[K_LIM], k[K_LIM]);
        double norm = sqrt(fx * fx + fy * fy + fz * fz);
        double zx = fx / norm, zy = fy / norm, zz = fz / norm;

        /* 2. desired attitude from thrust direction and yaw setpoint */
        double yaw = atan2(r[3], r[0]);
        double sp = wrap(yaw_sp[d] + c[3] * k[K_DT]);
        double lag = wrap(sp - yaw);
        if (fabs(lag) > 0.5) sp = wrap(yaw + copysign(0.5, lag));
        yaw_sp[d] = sp;
        double cx = cos(sp), cy = sin(sp);
        double yx = -zz * cy, yy = zz * cx, yz = zx * cy - zy * cx;
        double n = sqrt(yx * yx + yy * yy + yz * yz);
        yx = yx / n; yy = yy / n; yz = yz / n;
        double xx = yy * zz - yz * zy, xy = yz * zx - yx * zz, xz = yx * zy - yy * zx;
        double m21 = zx * r[1] + zy * r[4] + zz * r[7];
        double m12 = yx * r[2] + yy * r[5] + yz * r[8];
        double m02 = xx * r[2] + xy * r[5] + xz * r[8];
        double m20 = zx * r[0] + zy * r[3] + zz * r[6];
        double m10 = yx * r[0] + yy * r[3] + yz * r[6];
        double m01 = xx * r[1] + xy * r[4] + xz * r[7];
        double wdx = clip(-k[K_KATT] * (m21 - m12), -k[K_MR], k[K_MR]);
        double wdy = clip(-k[K_KATT] * (m02 - m20), -k[K_MR], k[K_MR]);
        double wdz = -k[K_KYAW] * (m10 - m01) + c[3];

        /* 3. rate loop -> torques, with the gyroscopic term */
        double wx = r[0] * w[0] + r[3] * w[1] + r[6] * w[2];
        double wy = r[1] * w[0] + r[4] * w[1] + r[7] * w[2];
        double wz = r[2] * w[0] + r[5] * w[1] + r[8] * w[2];
        double tx = k[K_KX] * (wdx - wx) + k[K_CX] * wy * wz;
        double ty = k[K_KY] * (wdy - wy) + k[K_CY] * wz * wx;
        double tz = k[K_KZ] * (wdz - wz) + k[K_CZ] * wx * wy;
        double thrust = clip(fx * r[2] + fy * r[5] + fz * r[8], 0.0, k[K_FMAX]);

        /* 4. mixer -> rpm commands; motor lag; rotor wrench */
        double *rpm = rpm_all + 4 * d, w2[4];
        for (int j = 0; j < 4; j++) {
            const double *row = mixer + 4 * j;
            double s = row[0] * thrust + row[1] * tx + row[2] * ty + row[3] * tz;
            double cmd_rpm = clip(s > 0.0 ? sqrt(s) : 0.0, 0.0, k[K_MAXRPM]);
            rpm[j] += k[K_ALPHA] * (cmd_rpm - rpm[j]);
            w2[j] = rpm[j] * rpm[j];
        }
        double total = k[K_KF] * (w2[0] + w2[1] + w2[2] + w2[3]);
        double t[3];
        for (int j = 0; j < 3; j++) {
            const double *row = rows + 4 * j;
            t[j] = row[0] * w2[0] + row[1] * w2[1] + row[2] * w2[2] + row[3] * w2[3];
        }
        last_thrust[d] = total;
        const double *wind = wind_all + 3 * d;
        double ax = v[0] - wind[0], ay = v[1] - wind[1], az = v[2] - wind[2];
        double bx = r[0] * ax + r[3] * ay + r[6] * az;
        double by = r[1] * ax + r[4] * ay + r[7] * az;
        double bz = r[2] * ax + r[5] * ay + r[8] * az;
        double gx = -k[K_DRAGXY] * bx, gy = -k[K_DRAGXY] * by, gz = total - k[K_DRAGZ] * bz;
        double *f = out + 9 * i, *q = out + 9 * i + 3;
        const double *p = state + 13 * d;
        f[6] = p[0]; f[7] = p[1]; f[8] = p[2];
        f[0] = r[0] * gx + r[1] * gy + r[2] * gz;
        f[1] = r[3] * gx + r[4] * gy + r[5] * gz;
        f[2] = r[6] * gx + r[7] * gy + r[8] * gz;
        q[0] = r[0] * t[0] + r[1] * t[1] + r[2] * t[2];
        q[1] = r[3] * t[0] + r[4] * t[1] + r[5] * t[2];
        q[2] = r[6] * t[0] + r[7] * t[1] + r[8] * t[2];
    }
}

/* Row-major rotation matrices of the state rows' quaternions of the drones idx, as Bullet computes them. */
void quat_to_rot(int64_t m, const int64_t *idx, const double *state, double *rot_all) {
    for (int64_t i = 0; i < m; i++) {
        const double *q = state + 13 * idx[i] + 3;
        double *r = rot_all + 9 * idx[i];
        double x = q[0], y = q[1], z = q[2], w = q[3];
        double s = 2.0 / (x * x + y * y + z * z + w * w);
        double xs = x * s, ys = y * s, zs = z * s;
        double wx = w * xs, wy = w * ys, wz = w * zs, xx = x * xs, xy = x * ys, xz = x * zs;
        double yy = y * ys, yz = y * zs, zz = z * zs;
        r[0] = 1.0 - (yy + zz); r[1] = xy - wz; r[2] = xz + wy;
        r[3] = xy + wz; r[4] = 1.0 - (xx + zz); r[5] = yz - wx;
        r[6] = xz - wy; r[7] = yz + wx; r[8] = 1.0 - (xx + yy);
    }
}

/* The baseline planner's speed profile (sim/rival.py, TimedPath): v (n,) starts as the curvature- and
 * cap-limited speeds; a forward pass limits acceleration and a backward pass braking, each by the
 * tangential budget left beside the lateral acceleration v^2 * curvature. The same operations, in the same
 * order, as the Python loops it replaces. */
static double tangential_budget(double speed, double curvature, double max_accel) {
    double lateral = speed * speed * curvature;
    double r = lateral / max_accel;
    if (r > 1.0) r = 1.0;
    double left = 1.0 - r * r;
    return max_accel * sqrt(left > 0.0 ? left : 0.0) + 1e-3;
}

void speed_profile(int64_t n, double *v, const double *ds, const double *curvature, double max_accel) {
    for (int64_t i = 0; i < n - 1; i++) {
        double reach = sqrt(v[i] * v[i] + 2 * tangential_budget(v[i], curvature[i], max_accel) * ds[i]);
        if (reach < v[i + 1]) v[i + 1] = reach;
    }
    for (int64_t i = n - 2; i >= 0; i--) {
        double reach = sqrt(v[i + 1] * v[i + 1] + 2 * tangential_budget(v[i + 1], curvature[i + 1], max_accel) * ds[i]);
        if (reach < v[i]) v[i] = reach;
    }
}
