// rollpack native engine: see engine.hpp. Section numbers refer to docs/yade-disk-step.md.
#include "engine.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rollpack {

Engine::Engine(ContactModel model, Dynamics dyn, double skin, Rotation rotation)
    : model_(model), dyn_(dyn), skin_(skin), rotation_(rotation), tan_phi_(std::tan(std::atan(model.mu))) {
    if (!(skin > 0)) throw std::invalid_argument("neighbour skin must be > 0");
    if (!(dyn.dt > 0)) throw std::invalid_argument("dt must be > 0");
}

void Engine::add_disks(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& r,
                       const std::vector<double>& mass, const std::vector<double>& inertia) {
    if (!body_.empty() || !walls_.empty()) throw std::logic_error("disks are added once, before the walls");
    const std::size_t n = x.size();
    if (y.size() != n || r.size() != n || mass.size() != n || inertia.size() != n)
        throw std::invalid_argument("x, y, r, mass and inertia must have the same length");
    for (std::size_t k = 0; k < n; ++k)
        if (!(r[k] > 0) || !(mass[k] > 0) || !(inertia[k] > 0))
            throw std::invalid_argument("every disk needs radius, mass and inertia > 0");
    body_.assign(n, Body{});
    for (std::size_t k = 0; k < n; ++k) {
        body_[k].x = x[k];
        body_[k].y = y[k];
        body_[k].r = r[k];
    }
    m_ = mass; inertia_ = inertia;
    fx_.assign(n, 0.0); fy_.assign(n, 0.0); t_.assign(n, 0.0);
    blocked_.assign(n, 0);
    need_rebuild_ = true;
}

int Engine::add_wall(int axis, double position) {
    if (axis != 0 && axis != 1) throw std::invalid_argument("wall axis must be 0 (x) or 1 (y)");
    Wall w;
    w.axis = axis;
    w.pos = position;
    walls_.push_back(w);
    need_rebuild_ = true;
    return n_disks() + int(walls_.size()) - 1;
}

void Engine::set_disk(int id, double x, double y, double qw, double qz, double vx, double vy, double w) {
    if (id < 0 || id >= n_disks()) throw std::out_of_range("no disk with that id");
    Body& b = body_[id];
    b.x = x; b.y = y; b.qw = qw; b.qz = qz; b.vx = vx; b.vy = vy; b.w = w;
    b.theta = 2.0 * std::atan2(qz, qw);
    need_rebuild_ = true;
}

void Engine::set_blocked(int id, bool bx, bool by, bool rot) {
    if (id < 0 || id >= n_disks()) throw std::out_of_range("no disk with that id");
    blocked_[id] = uint8_t((bx ? 1 : 0) | (by ? 2 : 0) | (rot ? 4 : 0));
}

void Engine::block_disk(int id, bool on) {
    set_blocked(id, on, on, on);
    if (on) { Body& b = body_[id]; b.vx = b.vy = b.w = 0.0; }
}

void Engine::set_wall_velocity(int wall_id, double vx, double vy) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls()) throw std::out_of_range("no wall with that id");
    walls_[k].vx = vx;
    walls_[k].vy = vy;
}

void Engine::set_wall_position(int wall_id, double position) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls() || !walls_[k].active) throw std::out_of_range("no wall with that id");
    walls_[k].pos = position;
    need_rebuild_ = true;  // a jump, not a motion the skin test follows
}

void Engine::remove_wall(int wall_id) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls() || !walls_[k].active) throw std::out_of_range("no wall with that id");
    stop_servo(wall_id);
    Wall& W = walls_[k];
    W.active = false;
    W.vx = W.vy = W.fx = W.fy = W.t = 0.0;
    // its contacts end here, history and all; the rebuild below makes no new pairs with it
    std::size_t out = 0;
    for (std::size_t p = 0; p < hist_.size(); ++p) {
        if (hist_[p].j == wall_id) continue;
        hist_[out] = hist_[p]; force_[out] = force_[p]; geom_[out] = geom_[p];
        ++out;
    }
    hist_.resize(out); force_.resize(out); geom_.resize(out);
    need_rebuild_ = true;
}

void Engine::start_servo(int wall_id, double force, double speed, int period, int outward) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls() || !walls_[k].active) throw std::out_of_range("no wall with that id");
    if (!(force > 0) || !(speed > 0) || period < 1) throw std::invalid_argument("servo needs force, speed > 0, period >= 1");
    if (outward != 1 && outward != -1) throw std::invalid_argument("servo outward must be +1 or -1");
    Servo s;
    s.wall = wall_id; s.outward = outward; s.period = period; s.iter0 = iter_; s.force = force; s.speed = speed;
    for (Servo& o : servos_)
        if (o.wall == wall_id) { o = s; return; }
    servos_.push_back(s);
}

bool Engine::stop_servo(int wall_id) {
    for (std::size_t k = 0; k < servos_.size(); ++k)
        if (servos_[k].wall == wall_id) { servos_.erase(servos_.begin() + k); return true; }
    return false;
}

void Engine::set_threads(int n) {
    if (n < 1) throw std::invalid_argument("threads must be >= 1");
    threads_ = n;
}

void Engine::run(int64_t steps) {
#ifdef _OPENMP
    omp_set_num_threads(threads_);
#endif
    for (int64_t s = 0; s < steps; ++s) step(s + 1 == steps);
}

// ------------------------------------------------------------------ neighbour list

bool Engine::must_rebuild() const {
    if (need_rebuild_ || xref_.size() != body_.size() || wref_.size() != walls_.size()) return true;
    const double dd = std::sqrt(max_disp2_);  // measured by integrate()
    double dw = 0.0;
    for (std::size_t k = 0; k < walls_.size(); ++k) dw = std::max(dw, std::fabs(walls_[k].pos - wref_[k]));
    // a pair's gap shrinks by at most the two displacements since the list was built
    return 2.0 * dd >= skin_ || dd + dw >= skin_;
}

void Engine::rebuild() {
    const int n = n_disks();
    const int nb = n + n_walls();
    std::vector<ContactHistory> fresh;
    if (n > 0) {
        double rmax = 0, xmin = body_[0].x, xmax = body_[0].x, ymin = body_[0].y, ymax = body_[0].y;
        for (const Body& b : body_) {
            rmax = std::max(rmax, b.r);
            xmin = std::min(xmin, b.x); xmax = std::max(xmax, b.x);
            ymin = std::min(ymin, b.y); ymax = std::max(ymax, b.y);
        }
        const double cell = 2.0 * rmax + skin_;
        const int nx = std::max(1, std::min(4096, int((xmax - xmin) / cell) + 1));
        const int ny = std::max(1, std::min(4096, int((ymax - ymin) / cell) + 1));
        auto cx = [&](double v) { return std::min(nx - 1, std::max(0, int((v - xmin) / cell))); };
        auto cy = [&](double v) { return std::min(ny - 1, std::max(0, int((v - ymin) / cell))); };
        std::vector<int32_t> head(std::size_t(nx) * ny, -1), next(n, -1);
        for (int k = n - 1; k >= 0; --k) {  // each cell's chain in ascending id
            const std::size_t c = std::size_t(cy(body_[k].y)) * nx + cx(body_[k].x);
            next[k] = head[c];
            head[c] = k;
        }
        int nthreads = 1;
#ifdef _OPENMP
        nthreads = threads_;
#endif
        std::vector<std::vector<ContactHistory>> parts(nthreads);
#pragma omp parallel num_threads(nthreads)
        {
            int tid = 0;
#ifdef _OPENMP
            tid = omp_get_thread_num();
#endif
            const int lo = int(int64_t(n) * tid / nthreads), hi = int(int64_t(n) * (tid + 1) / nthreads);
            std::vector<ContactHistory>& out = parts[tid];
            std::vector<int32_t> nb_ids;
            for (int i = lo; i < hi; ++i) {
                nb_ids.clear();
                const Body& bi = body_[i];
                const int ci = cx(bi.x), cj = cy(bi.y);
                for (int b = std::max(0, cj - 1); b <= std::min(ny - 1, cj + 1); ++b)
                    for (int a = std::max(0, ci - 1); a <= std::min(nx - 1, ci + 1); ++a)
                        for (int j = head[std::size_t(b) * nx + a]; j >= 0; j = next[j]) {
                            if (j <= i) continue;
                            const Body& bj = body_[j];
                            const double dx = bj.x - bi.x, dy = bj.y - bi.y, s = bi.r + bj.r + skin_;
                            if (dx * dx + dy * dy < s * s) nb_ids.push_back(j);
                        }
                std::sort(nb_ids.begin(), nb_ids.end());
                ContactHistory c;
                c.i = i;
                for (int j : nb_ids) {
                    c.j = j;
                    out.push_back(c);
                }
                for (int w = 0; w < n_walls(); ++w) {
                    const Wall& W = walls_[w];
                    if (!W.active) continue;
                    const double p = W.axis == 0 ? bi.x : bi.y;
                    if (std::fabs(p - W.pos) < bi.r + skin_) {
                        c.j = n + w;
                        out.push_back(c);
                    }
                }
            }
        }
        std::size_t total = 0;
        for (auto& p : parts) total += p.size();
        fresh.reserve(total);
        for (auto& p : parts) fresh.insert(fresh.end(), p.begin(), p.end());
    }
    // carry every real contact over with its history and last forces; one that left the
    // candidates stays a candidate until it separates
    std::vector<ContactHistory> hist;
    std::vector<ContactForce> force;
    std::vector<ContactGeometry> geom;
    hist.reserve(fresh.size() + 16);
    force.reserve(fresh.size() + 16);
    geom.reserve(fresh.size() + 16);
    auto key_less = [](const ContactHistory& p, const ContactHistory& q) {
        return p.i < q.i || (p.i == q.i && p.j < q.j);
    };
    std::size_t a = 0, b = 0;
    auto keep_old = [&](std::size_t k) { hist.push_back(hist_[k]); force.push_back(force_[k]); geom.push_back(geom_[k]); };
    auto take_new = [&](std::size_t k) { hist.push_back(fresh[k]); force.emplace_back(); geom.emplace_back(); };
    while (a < fresh.size() || b < hist_.size()) {
        if (b < hist_.size() && !hist_[b].real) { ++b; continue; }
        if (b >= hist_.size()) { take_new(a++); continue; }
        if (a >= fresh.size() || key_less(hist_[b], fresh[a])) { keep_old(b++); continue; }
        if (key_less(fresh[a], hist_[b])) { take_new(a++); continue; }
        keep_old(b++);
        ++a;
    }
    hist_.swap(hist);
    force_.swap(force);
    geom_.swap(geom);
    // per body, its pairs in ascending pair index: the order YADE sums a body's forces in
    inc_start_.assign(nb + 1, 0);
    for (const ContactHistory& c : hist_) { ++inc_start_[c.i + 1]; ++inc_start_[c.j + 1]; }
    for (int k = 0; k < nb; ++k) inc_start_[k + 1] += inc_start_[k];
    inc_.assign(inc_start_[nb], 0);
    std::vector<int32_t> fill(inc_start_.begin(), inc_start_.end() - 1);
    for (std::size_t p = 0; p < hist_.size(); ++p) {
        const int64_t wall = hist_[p].j >= n ? 1 : 0;
        // YADE's body 1 is disk i of a disk pair and the wall of a wall pair
        inc_[fill[hist_[p].i]++] = (int64_t(p) << 2) | ((wall ? 1 : 0) << 1) | wall;
        inc_[fill[hist_[p].j]++] = (int64_t(p) << 2) | ((wall ? 0 : 1) << 1) | wall;
    }
    xref_.resize(n);
    yref_.resize(n);
    for (int k = 0; k < n; ++k) { xref_[k] = body_[k].x; yref_[k] = body_[k].y; }
    wref_.resize(walls_.size());
    for (std::size_t k = 0; k < walls_.size(); ++k) wref_[k] = walls_[k].pos;
    max_disp2_ = 0.0;
    need_rebuild_ = false;
    ++rebuilds_;
}

// ------------------------------------------------------------------ one pair

inline __attribute__((always_inline)) void Engine::compute_disk_pair(ContactHistory& c, ContactForce& f, ContactGeometry& g) const {
    const Body& b1 = body_[c.i];
    const Body& b2 = body_[c.j];
    const double dx = b2.x - b1.x, dy = b2.y - b1.y;
    const double r1 = b1.r, r2 = b2.r;
    bool is_new = false;
    if (!c.real) {
        const double D = r1 + r2;  // [3.1]: the test is D^2 - |d|^2 < 0, not overlap >= 0
        if (D * D - (dx * dx + dy * dy) < 0) { f.active = false; return; }
        is_new = true;
        c.real = true;
        c.iter_made_real = iter_;
        const PairStiffness k = pair_stiffness(model_.kn, model_.ks, r1, r2);  // [5.1]
        c.kn = k.kn;
        c.ks = k.ks;
        c.tan_phi = tan_phi_;
        c.kr = rolling_stiffness(model_.kn, model_.b, r1, r2);
    }
    // geometry [3.2]
    const double L = std::sqrt(dx * dx + dy * dy);
    const Vec2 n{dx / L, dy / L};
    const double pen = (r1 + r2) - L;
    const double s1 = r1 - 0.5 * pen;
    const double cpx = b1.x + s1 * n.x, cpy = b1.y + s1 * n.y;
    const double o = is_new ? 0.0 : c.nox * n.y - c.noy * n.x;  // [3.3]
    c.nox = n.x;
    c.noy = n.y;
    const Vec2 u = incident_velocity({b1.vx, b1.vy}, {b2.vx, b2.vy}, b1.w, b2.w, r1, r2, n, pen);
    const Vec2 dus = shear_increment(u, n, dyn_.dt);
    // rolling reference [3.4]
    double bending = 0.0;
    if (rotation_ == Rotation::Quaternion) {
        if (is_new) {
            c.q10w = b1.qw; c.q10z = b1.qz; c.q20w = b2.qw; c.q20z = b2.qz;
        } else {
            bending = relative_rotation(b1.qw, b1.qz, c.q10w, c.q10z, b2.qw, b2.qz, c.q20w, c.q20z);
        }
    } else if (is_new) {
        c.q10z = b1.theta;
        c.q20z = b2.theta;
    } else {
        bending = (b1.theta - c.q10z) - (b2.theta - c.q20z);
        if (bending > M_PI || bending < -M_PI) bending = std::remainder(bending, 2.0 * M_PI);
    }
    // law [6.1]
    Vec2 fs{c.fsx, c.fsy};
    if (c.iter_made_real == iter_) fs = {0.0, 0.0};
    const double fn = normal_force(c.kn, pen);
    if (-fn > 0) {  // separated: the contact ends, its history is lost, no force this step
        c.real = false;
        c.fsx = c.fsy = 0.0;
        f.active = false;
        return;
    }
    fs = rotate_shear(fs, o);
    fs = tangential_update(fs, c.ks, dus, fn, c.tan_phi);
    c.fsx = fs.x;
    c.fsy = fs.y;
    const double fx = -(fn * n.x) - fs.x, fy = -(fn * n.y) - fs.y;
    const double a1x = cpx - b1.x, a1y = cpy - b1.y;
    const double a2x = cpx - b2.x, a2y = cpy - b2.y;
    f.fx = fx;
    f.fy = fy;
    f.t1 = a1x * fy - a1y * fx;
    f.t2 = -(a2x * fy - a2y * fx);
    f.mz = rolling_moment(c.kr, bending);
    f.active = true;
    g = ContactGeometry{pen, n.x, n.y, cpx, cpy, fn, bending};
}

inline __attribute__((always_inline)) void Engine::compute_wall_pair(ContactHistory& c, ContactForce& f, ContactGeometry& g) const {
    const Body& b = body_[c.i];
    const Wall& W = walls_[c.j - n_disks()];
    const int ax = W.axis;
    const double p2 = ax == 0 ? b.x : b.y;
    const double r = b.r;
    const double dist = (p2 + 0.0) - W.pos;  // [4]
    bool is_new = false;
    if (!c.real) {
        if (std::fabs(dist) > r) { f.active = false; return; }
        is_new = true;
        c.real = true;
        c.iter_made_real = iter_;
        c.kn = model_.kn;  // [5.2]: constant springs, frictionless
        c.ks = model_.ks;
        c.tan_phi = 0.0;
        c.kr = 0.0;
        c.fsx = c.fsy = 0.0;
    }
    const double sgn = dist > 0 ? 1.0 : -1.0;
    const Vec2 n = ax == 0 ? Vec2{sgn, 0.0 * sgn} : Vec2{0.0 * sgn, sgn};
    const double cpx = ax == 0 ? W.pos : b.x, cpy = ax == 0 ? b.y : W.pos;
    const double pen = -(std::fabs(dist) - r);
    const double o = is_new ? 0.0 : c.nox * n.y - c.noy * n.x;
    c.nox = n.x;
    c.noy = n.y;
    const Vec2 u = incident_velocity({W.vx, W.vy}, {b.vx, b.vy}, 0.0, b.w, r, r, n, pen);
    const Vec2 dus = shear_increment(u, n, dyn_.dt);
    // law [6.2]
    if (pen < 0) {
        c.real = false;
        c.fsx = c.fsy = 0.0;
        f.active = false;
        return;
    }
    const double fn = c.kn * std::max(pen, 0.0);
    const Vec2 N{fn * n.x, fn * n.y};
    Vec2 fs = rotate_shear({c.fsx, c.fsy}, o);
    fs = tangential_update_wall(fs, c.ks, dus, N, c.tan_phi);
    c.fsx = fs.x;
    c.fsy = fs.y;
    const double fx = -N.x - fs.x, fy = -N.y - fs.y;
    const double tw = (r - 0.5 * pen) * (n.x * fy - n.y * fx);
    f = ContactForce{fx, fy, tw, tw, 0.0, true};
    g = ContactGeometry{pen, n.x, n.y, cpx, cpy, fn, 0.0};
}

// ------------------------------------------------------------------ forces and motion

template <bool Record>
void Engine::pairs_and_sums_sequential() {
    // one pass on one thread: each pair's force goes to its bodies as soon as it is known.
    // Every body still receives its contributions in ascending pair index, the order YADE sums
    // them in, so this is the same arithmetic as computing all pairs and then summing; it saves
    // writing and re-reading every pair's force, and the geometry kept for snapshots is written
    // only when a snapshot can follow (Record).
    const int n = n_disks();
    std::fill(fx_.begin(), fx_.end(), 0.0);
    std::fill(fy_.begin(), fy_.end(), 0.0);
    std::fill(t_.begin(), t_.end(), 0.0);
    for (Wall& W : walls_) W.fx = W.fy = W.t = 0.0;
    ContactForce f_scratch;
    ContactGeometry g_scratch;
    const std::size_t nc = hist_.size();
    for (std::size_t p = 0; p < nc; ++p) {
        ContactHistory& h = hist_[p];
        ContactForce& c = Record ? force_[p] : f_scratch;
        ContactGeometry& g = Record ? geom_[p] : g_scratch;
        const int i = h.i, j = h.j;
        if (j < n) {
            compute_disk_pair(h, c, g);
            if (!c.active) continue;
            fx_[i] += c.fx; fy_[i] += c.fy; t_[i] += c.t1;
            fx_[j] += -c.fx; fy_[j] += -c.fy; t_[j] += c.t2;
            t_[i] += -c.mz;
            t_[j] += c.mz;
        } else {
            compute_wall_pair(h, c, g);
            if (!c.active) continue;
            Wall& W = walls_[j - n];
            W.fx += c.fx; W.fy += c.fy; W.t += c.t1;
            fx_[i] += -c.fx; fy_[i] += -c.fy; t_[i] += c.t2;
        }
    }
}

void Engine::accumulate() {
    // more than one thread: every body sums its own pairs, in ascending pair index
    const int n = n_disks();
    const int nb = n + n_walls();
#pragma omp parallel for schedule(static)
    for (int b = 0; b < nb; ++b) {
        double fx = 0.0, fy = 0.0, t = 0.0;
        for (int32_t k = inc_start_[b]; k < inc_start_[b + 1]; ++k) {
            const int64_t e = inc_[k];
            const ContactForce& c = force_[e >> 2];
            if (!c.active) continue;
            if (!(e & 2)) {  // YADE's body 1
                fx += c.fx; fy += c.fy; t += c.t1;
                if (!(e & 1)) t += -c.mz;
            } else {
                fx += -c.fx; fy += -c.fy; t += c.t2;
                if (!(e & 1)) t += c.mz;
            }
        }
        if (b < n) { fx_[b] = fx; fy_[b] = fy; t_[b] = t; }
        else { Wall& W = walls_[b - n]; W.fx = fx; W.fy = fy; W.t = t; }
    }
}

void Engine::integrate() {
    const int n = n_disks();
    const double dt = dyn_.dt, delta = dyn_.damping, g = -dyn_.gravity;
    const bool dg = dyn_.damp_gravity;
    const bool have_ref = xref_.size() == body_.size();
    double d2max = max_disp2_;
#pragma omp parallel for schedule(static) reduction(max : d2max)
    for (int k = 0; k < n; ++k) {
        Body& b = body_[k];
        const uint8_t bl = blocked_[k];
        if (!(bl & 1)) b.vx = velocity_update(b.vx, fx_[k], m_[k], 0.0, dt, delta, dg);
        if (!(bl & 2)) b.vy = velocity_update(b.vy, fy_[k], m_[k], g, dt, delta, dg);
        if (!(bl & 4)) {
            const double alpha = damped(t_[k] / inertia_[k], b.w, dt, delta);
            b.w = b.w + dt * alpha;
        }
        b.x = b.x + b.vx * dt;
        b.y = b.y + b.vy * dt;
        if (rotation_ == Rotation::Angle) {
            b.theta = b.theta + b.w * dt;
        } else {
        double qw = b.qw, qz = b.qz;
        const double w = b.w;
        if (w * w != 0) {
            const double aw = std::sqrt(w * w);
            const double e = w / aw;
            const double h = 0.5 * (aw * dt);
            const double pw = std::cos(h), pz = std::sin(h) * e;
            const double nw = pw * qw - pz * qz, nz = pw * qz + pz * qw;
            qw = nw;
            qz = nz;
        }
        const double q2 = qw * qw + qz * qz;
        if (q2 > 0) {
            const double s = std::sqrt(q2);
            qw = qw / s;
            qz = qz / s;
        }
        b.qw = qw;
        b.qz = qz;
        }
        if (have_ref) {
            const double dx = b.x - xref_[k], dy = b.y - yref_[k];
            d2max = std::max(d2max, dx * dx + dy * dy);
        }
    }
    max_disp2_ = d2max;
    for (Wall& W : walls_) W.pos = W.pos + (W.axis == 0 ? W.vx : W.vy) * dt;
}

void Engine::step(bool record) {
    if (must_rebuild()) rebuild();
    const int n = n_disks();
    if (threads_ == 1) {
        if (record) pairs_and_sums_sequential<true>();
        else pairs_and_sums_sequential<false>();
    } else {
        const int64_t nc = int64_t(hist_.size());
#pragma omp parallel for schedule(static)
        for (int64_t p = 0; p < nc; ++p) {
            if (hist_[p].j < n) compute_disk_pair(hist_[p], force_[p], geom_[p]);
            else compute_wall_pair(hist_[p], force_[p], geom_[p]);
        }
        accumulate();
    }
    integrate();
    for (const Servo& S : servos_) {
        if ((iter_ - S.iter0) % S.period != 0) continue;
        Wall& W = walls_[S.wall - n];
        // P: how hard the disks push the wall outward (> 0 when pressed); negation is exact,
        // so for outward = +1 this is the force component itself, as before walls had servos
        const double comp = W.axis == 0 ? W.fx : W.fy;
        const double f = S.outward > 0 ? comp : -comp;
        const double err = std::max(-1.0, std::min(1.0, (f - S.force) / S.force));
        const double v_out = S.speed * err;
        const double v = S.outward > 0 ? v_out : -v_out;
        if (W.axis == 0) { W.vx = v; W.vy = 0.0; }
        else { W.vx = 0.0; W.vy = v; }
    }
    iter_ += 1;
    time_ += dyn_.dt;
}

double Engine::elastic_energy() const {
    double e = 0.0;
    for (std::size_t p = 0; p < hist_.size(); ++p) {
        const ContactHistory& c = hist_[p];
        if (!c.real || !force_[p].active) continue;
        const ContactGeometry& g = geom_[p];
        e += normal_energy(c.kn, g.pen) + tangential_energy(c.ks, {c.fsx, c.fsy}) + rolling_energy(c.kr, g.bending);
    }
    return e;
}

}  // namespace rollpack
