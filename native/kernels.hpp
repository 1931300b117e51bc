// rollpack native engine: the contact law's sub-models as small stateless kernels.
//
// Each kernel takes plain numbers and returns plain numbers. They are not bound to Python:
// tests/test_engines.py checks them through the engine against analytic two-disk cases, and
// tests/test_engines_agree.py against YADE, step for step.
// Every expression is written in the order of evaluation that YADE 2023.02a uses
// for the same quantity (docs/manual/engines/yade-step.md, section in brackets), one
// rounding per operation: the engine is compiled with -ffp-contract=off so no
// multiply-add is fused, and this file must not be reassociated "for speed".
// Units: SI (m, N, N*m, rad, s).
#pragma once

#include <algorithm>
#include <cmath>

namespace rollpack {

struct Vec2 {
    double x = 0.0, y = 0.0;
};

inline double sgn(double t) { return double((t > 0) - (t < 0)); }

// ------------------------------------------------------------------ stiffness at creation [5.1, 5.2]

// Pair stiffnesses of a disk-disk contact as YADE's Ip2_CohFrictMat_CohFrictMat_CohFrictPhys forms
// them from per-disk materials young = kn/r, poisson = ks/kn: the harmonic form
// 2*E1R1*E2R2/(E1R1 + E2R2), which equals kn (ks) to within 2 ulp for every pair of radii. We
// evaluate it rather than taking kn itself so that both engines hold the very same numbers.
struct PairStiffness {
    double kn, ks;
};

inline PairStiffness pair_stiffness(double kn, double ks, double r1, double r2) {
    const double ea = kn / r1, eb = kn / r2, nu = ks / kn;
    const double knp = ((((2.0 * ea) * r1) * eb) * r2) / ((ea * r1) + (eb * r2));
    const double ksp = ((((((2.0 * ea) * r1) * nu) * eb) * r2) * nu) / (((ea * r1) * nu) + ((eb * r2) * nu));
    return {knp, ksp};
}

// Rolling stiffness kr = kn*(b*d_min)^2 [N*m/rad], d_min the smaller diameter.
inline double rolling_stiffness(double kn, double b, double r1, double r2) {
    const double a = (b * 2.0) * std::min(r1, r2);
    return (kn * a) * a;
}

// ------------------------------------------------------------------ normal spring [6.1 step 2]

// Linear normal spring: fn = kn*overlap [N]; a contact whose overlap is negative has ended.
inline double normal_force(double kn, double overlap) { return kn * (overlap - 0.0); }

inline double normal_energy(double kn, double overlap) { return 0.5 * kn * overlap * overlap; }

// ------------------------------------------------------------------ tangential spring [3.3, 6.1 steps 4-6]

// Relative velocity at the contact with YADE's ratcheting correction: the translational part is
// scaled by alpha = (r1+r2)/((r1+r2) - overlap) and the rotational lever arms are the radii.
inline Vec2 incident_velocity(Vec2 v1, Vec2 v2, double w1, double w2, double r1, double r2, Vec2 n,
                              double overlap) {
    const double alpha = (r1 + r2) / ((r1 + r2) - overlap);
    return {((v2.x - v1.x) * alpha + w2 * (r2 * n.y)) + w1 * (r1 * n.y),
            ((v2.y - v1.y) * alpha - w2 * (r2 * n.x)) - w1 * (r1 * n.x)};
}

// Shear displacement increment: the tangential part of the relative velocity times dt.
inline Vec2 shear_increment(Vec2 u, Vec2 n, double dt) {
    const double sn = u.x * n.x + u.y * n.y;
    return {(u.x - sn * n.x) * dt, (u.y - sn * n.y) * dt};
}

// Carry the stored shear force into the new tangent plane: first-order rotation by the angle
// o = (n_old x n)_z, not renormalised (as YADE does).
inline Vec2 rotate_shear(Vec2 fs, double o) { return {fs.x - fs.y * o, fs.y + fs.x * o}; }

// One elastic increment of the tangential spring followed by the Coulomb cap |fs| <= tan(phi)*fn
// (strict test, the stored force is the capped one): the disk-disk form [6.1 step 5-6].
inline Vec2 tangential_update(Vec2 fs, double ks, Vec2 dus, double fn, double tan_phi) {
    fs = {fs.x - ks * dus.x, fs.y - ks * dus.y};
    const double norm = std::sqrt(fs.x * fs.x + fs.y * fs.y);
    const double fmax = std::max(0.0, 0.0 + fn * tan_phi);
    if (norm > fmax) {
        const double rho = fmax / norm;
        fs = {rho * fs.x, rho * fs.y};
    }
    return fs;
}

// The wall form of the same cap, on squares [6.2 step 4]; walls are frictionless here, so this
// only ever returns a (signed) zero, but it is kept exact.
inline Vec2 tangential_update_wall(Vec2 fs, double ks, Vec2 dus, Vec2 N, double tan_phi) {
    fs = {fs.x - ks * dus.x, fs.y - ks * dus.y};
    const double fmax2 = (N.x * N.x + N.y * N.y) * (tan_phi * tan_phi);
    const double f2 = fs.x * fs.x + fs.y * fs.y;
    if (f2 > fmax2) {
        const double ratio = std::sqrt(fmax2) / std::sqrt(f2);
        fs = {fs.x * ratio, fs.y * ratio};
    }
    return fs;
}

inline double tangential_energy(double ks, Vec2 fs) { return 0.5 * (fs.x * fs.x + fs.y * fs.y) / ks; }

// ------------------------------------------------------------------ rolling spring [3.4, 6.1 step 8]

// Relative rotation theta_r = (theta1 - theta1_0) - (theta2 - theta2_0), wrapped to [-pi, pi], from
// the orientation quaternions (w, z) now and at contact creation, as YADE's ScGeom6D does it
// (the angle-axis form of q1*conj(q1_0)*q2_0*conj(q2)).
inline double relative_rotation(double q1w, double q1z, double q10w, double q10z, double q2w, double q2z,
                                double q20w, double q20z) {
    const double aw = q1w * q10w + q1z * q10z, az = q1z * q10w - q1w * q10z;
    const double bw = q20w * q2w + q20z * q2z, bz = q20z * q2w - q20w * q2z;
    double dw = aw * bw - az * bz, dz = aw * bz + az * bw;
    const double nn = dz * dz + dw * dw;
    if (nn > 0) {
        const double s = std::sqrt(nn);
        dw = dw / s;
        dz = dz / s;
    }
    const double m = std::sqrt(dz * dz);
    if (m == 0) return 0.0;
    const double theta = 2.0 * std::atan2(m, std::fabs(dw));
    const double e = dz / (dw < 0 ? -m : m);
    return theta * e;
}

// Rolling moment on body 1 is -M, on body 2 +M, with M = kr*theta_r [N*m].
inline double rolling_moment(double kr, double theta_r) { return 0.0 + kr * theta_r; }

inline double rolling_energy(double kr, double theta_r) { return 0.5 * kr * theta_r * theta_r; }

// ------------------------------------------------------------------ local damping [9.1, 9.2]

// Cundall's non-viscous local damping applied to one acceleration component a [m/s^2 or rad/s^2]
// given the half-step velocity v: a*(1 - delta*sgn(a*(v + dt/2*a))).
inline double damped(double a, double v, double dt, double delta) {
    return a * (1.0 - delta * sgn(a * (v + (0.5 * dt) * a)));
}

// One translational velocity component update: force f [N], mass m, gravity g [m/s^2] either
// damped with the force (damp_gravity) or added after damping (the study's rule).
inline double velocity_update(double v, double f, double m, double g, double dt, double delta, bool damp_gravity) {
    double a = damp_gravity ? f / m + g : f / m;
    a = damped(a, v, dt, delta);
    if (!damp_gravity) a = a + g;
    return v + dt * a;
}

}  // namespace rollpack
