// rollpack native engine: see engine.hpp. Section numbers refer to ../shared/yade-disk-step.md.
#include "engine.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rollpack {

Engine::Engine(ContactModel model, Dynamics dyn, double skin)
    : model_(model), dyn_(dyn), skin_(skin), tan_phi_(std::tan(std::atan(model.mu))) {
    if (!(skin > 0)) throw std::invalid_argument("neighbour skin must be > 0");
    if (!(dyn.dt > 0)) throw std::invalid_argument("dt must be > 0");
}

void Engine::add_disks(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& r,
                       const std::vector<double>& mass, const std::vector<double>& inertia) {
    if (!x_.empty() || !walls_.empty()) throw std::logic_error("disks are added once, before the walls");
    const std::size_t n = x.size();
    if (y.size() != n || r.size() != n || mass.size() != n || inertia.size() != n)
        throw std::invalid_argument("x, y, r, mass and inertia must have the same length");
    for (std::size_t k = 0; k < n; ++k)
        if (!(r[k] > 0) || !(mass[k] > 0) || !(inertia[k] > 0))
            throw std::invalid_argument("every disk needs radius, mass and inertia > 0");
    x_ = x; y_ = y; r_ = r; m_ = mass; inertia_ = inertia;
    vx_.assign(n, 0.0); vy_.assign(n, 0.0); w_.assign(n, 0.0);
    qw_.assign(n, 1.0); qz_.assign(n, 0.0);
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
    x_[id] = x; y_[id] = y; qw_[id] = qw; qz_[id] = qz; vx_[id] = vx; vy_[id] = vy; w_[id] = w;
    need_rebuild_ = true;
}

void Engine::set_blocked(int id, bool bx, bool by, bool rot) {
    if (id < 0 || id >= n_disks()) throw std::out_of_range("no disk with that id");
    blocked_[id] = uint8_t((bx ? 1 : 0) | (by ? 2 : 0) | (rot ? 4 : 0));
}

void Engine::set_wall_velocity(int wall_id, double vx, double vy) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls()) throw std::out_of_range("no wall with that id");
    walls_[k].vx = vx;
    walls_[k].vy = vy;
}

void Engine::start_servo(int wall_id, double force, double speed, int period) {
    const int k = wall_id - n_disks();
    if (k < 0 || k >= n_walls()) throw std::out_of_range("no wall with that id");
    if (!(force > 0) || !(speed > 0) || period < 1) throw std::invalid_argument("servo needs force, speed > 0, period >= 1");
    servo_on_ = true;
    servo_wall_ = wall_id;
    servo_force_ = force;
    servo_speed_ = speed;
    servo_period_ = period;
    servo_iter0_ = iter_;
}

void Engine::set_threads(int n) {
    if (n < 1) throw std::invalid_argument("threads must be >= 1");
    threads_ = n;
}

void Engine::run(int64_t steps) {
#ifdef _OPENMP
    omp_set_num_threads(threads_);
#endif
    for (int64_t s = 0; s < steps; ++s) step();
}

// ------------------------------------------------------------------ neighbour list

bool Engine::must_rebuild() const {
    if (need_rebuild_ || xref_.size() != x_.size() || wref_.size() != walls_.size()) return true;
    double d2 = 0.0;
    const int n = n_disks();
#pragma omp parallel for reduction(max : d2) schedule(static)
    for (int k = 0; k < n; ++k) {
        const double dx = x_[k] - xref_[k], dy = y_[k] - yref_[k];
        d2 = std::max(d2, dx * dx + dy * dy);
    }
    const double dd = std::sqrt(d2);
    double dw = 0.0;
    for (std::size_t k = 0; k < walls_.size(); ++k) dw = std::max(dw, std::fabs(walls_[k].pos - wref_[k]));
    // a pair's gap shrinks by at most the two displacements since the list was built
    return 2.0 * dd >= skin_ || dd + dw >= skin_;
}

void Engine::rebuild() {
    const int n = n_disks();
    const int nb = n + n_walls();
    std::vector<Contact> fresh;
    if (n > 0) {
        double rmax = 0, xmin = x_[0], xmax = x_[0], ymin = y_[0], ymax = y_[0];
        for (int k = 0; k < n; ++k) {
            rmax = std::max(rmax, r_[k]);
            xmin = std::min(xmin, x_[k]); xmax = std::max(xmax, x_[k]);
            ymin = std::min(ymin, y_[k]); ymax = std::max(ymax, y_[k]);
        }
        const double cell = 2.0 * rmax + skin_;
        const int nx = std::max(1, std::min(4096, int((xmax - xmin) / cell) + 1));
        const int ny = std::max(1, std::min(4096, int((ymax - ymin) / cell) + 1));
        auto cx = [&](double v) { return std::min(nx - 1, std::max(0, int((v - xmin) / cell))); };
        auto cy = [&](double v) { return std::min(ny - 1, std::max(0, int((v - ymin) / cell))); };
        std::vector<int32_t> head(std::size_t(nx) * ny, -1), next(n, -1);
        for (int k = n - 1; k >= 0; --k) {  // each cell's chain in ascending id
            const std::size_t c = std::size_t(cy(y_[k])) * nx + cx(x_[k]);
            next[k] = head[c];
            head[c] = k;
        }
        int nthreads = 1;
#ifdef _OPENMP
        nthreads = threads_;
#endif
        std::vector<std::vector<Contact>> parts(nthreads);
#pragma omp parallel num_threads(nthreads)
        {
            int tid = 0;
#ifdef _OPENMP
            tid = omp_get_thread_num();
#endif
            const int lo = int(int64_t(n) * tid / nthreads), hi = int(int64_t(n) * (tid + 1) / nthreads);
            std::vector<Contact>& out = parts[tid];
            std::vector<int32_t> nb_ids;
            for (int i = lo; i < hi; ++i) {
                nb_ids.clear();
                const int ci = cx(x_[i]), cj = cy(y_[i]);
                for (int b = std::max(0, cj - 1); b <= std::min(ny - 1, cj + 1); ++b)
                    for (int a = std::max(0, ci - 1); a <= std::min(nx - 1, ci + 1); ++a)
                        for (int j = head[std::size_t(b) * nx + a]; j >= 0; j = next[j]) {
                            if (j <= i) continue;
                            const double dx = x_[j] - x_[i], dy = y_[j] - y_[i], s = r_[i] + r_[j] + skin_;
                            if (dx * dx + dy * dy < s * s) nb_ids.push_back(j);
                        }
                std::sort(nb_ids.begin(), nb_ids.end());
                for (int j : nb_ids) {
                    Contact c;
                    c.i = i;
                    c.j = j;
                    out.push_back(c);
                }
                for (int w = 0; w < n_walls(); ++w) {
                    const Wall& W = walls_[w];
                    const double p = W.axis == 0 ? x_[i] : y_[i];
                    if (std::fabs(p - W.pos) < r_[i] + skin_) {
                        Contact c;
                        c.i = i;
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
    // carry every real contact's history over; one that left the candidates stays a candidate
    std::vector<Contact> merged;
    merged.reserve(fresh.size() + 16);
    std::size_t a = 0, b = 0;
    auto key_less = [](const Contact& p, const Contact& q) { return p.i < q.i || (p.i == q.i && p.j < q.j); };
    while (a < fresh.size() || b < contacts_.size()) {
        if (b < contacts_.size() && !contacts_[b].real) { ++b; continue; }
        if (b >= contacts_.size()) { merged.push_back(fresh[a++]); continue; }
        if (a >= fresh.size() || key_less(contacts_[b], fresh[a])) { merged.push_back(contacts_[b++]); continue; }
        if (key_less(fresh[a], contacts_[b])) { merged.push_back(fresh[a++]); continue; }
        merged.push_back(contacts_[b++]);
        ++a;
    }
    contacts_.swap(merged);
    // per body, its pairs in ascending pair index: the order YADE sums a body's forces in
    inc_start_.assign(nb + 1, 0);
    for (const Contact& c : contacts_) { ++inc_start_[c.i + 1]; ++inc_start_[c.j + 1]; }
    for (int k = 0; k < nb; ++k) inc_start_[k + 1] += inc_start_[k];
    inc_.assign(inc_start_[nb], 0);
    std::vector<int32_t> fill(inc_start_.begin(), inc_start_.end() - 1);
    for (std::size_t p = 0; p < contacts_.size(); ++p) {
        inc_[fill[contacts_[p].i]++] = int32_t(p);
        inc_[fill[contacts_[p].j]++] = int32_t(p);
    }
    xref_ = x_;
    yref_ = y_;
    wref_.resize(walls_.size());
    for (std::size_t k = 0; k < walls_.size(); ++k) wref_[k] = walls_[k].pos;
    need_rebuild_ = false;
    ++rebuilds_;
}

// ------------------------------------------------------------------ one pair

void Engine::compute_disk_pair(Contact& c) const {
    const int i = c.i, j = c.j;
    const double dx = x_[j] - x_[i], dy = y_[j] - y_[i];
    const double r1 = r_[i], r2 = r_[j];
    bool is_new = false;
    if (!c.real) {
        const double D = r1 + r2;  // [3.1]: the test is D^2 - |d|^2 < 0, not overlap >= 0
        if (D * D - (dx * dx + dy * dy) < 0) { c.active = false; return; }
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
    const double cpx = x_[i] + s1 * n.x, cpy = y_[i] + s1 * n.y;
    const double o = is_new ? 0.0 : c.nox * n.y - c.noy * n.x;  // [3.3]
    c.nox = n.x;
    c.noy = n.y;
    const Vec2 u = incident_velocity({vx_[i], vy_[i]}, {vx_[j], vy_[j]}, w_[i], w_[j], r1, r2, n, pen);
    const Vec2 dus = shear_increment(u, n, dyn_.dt);
    // rolling reference [3.4]
    if (is_new) {
        c.q10w = qw_[i]; c.q10z = qz_[i]; c.q20w = qw_[j]; c.q20z = qz_[j];
        c.bending = 0.0;
    } else {
        c.bending = relative_rotation(qw_[i], qz_[i], c.q10w, c.q10z, qw_[j], qz_[j], c.q20w, c.q20z);
    }
    // law [6.1]
    Vec2 fs{c.fsx, c.fsy};
    if (c.iter_made_real == iter_) fs = {0.0, 0.0};
    const double fn = normal_force(c.kn, pen);
    if (-fn > 0) {  // separated: the contact ends, its history is lost, no force this step
        c.real = false;
        c.active = false;
        c.fsx = c.fsy = 0.0;
        return;
    }
    fs = rotate_shear(fs, o);
    fs = tangential_update(fs, c.ks, dus, fn, c.tan_phi);
    c.fsx = fs.x;
    c.fsy = fs.y;
    const double fx = -(fn * n.x) - fs.x, fy = -(fn * n.y) - fs.y;
    const double a1x = cpx - x_[i], a1y = cpy - y_[i];
    const double a2x = cpx - x_[j], a2y = cpy - y_[j];
    c.t1 = a1x * fy - a1y * fx;
    c.t2 = -(a2x * fy - a2y * fx);
    c.mz = rolling_moment(c.kr, c.bending);
    c.fx = fx;
    c.fy = fy;
    c.pen = pen; c.nx = n.x; c.ny = n.y; c.cx = cpx; c.cy = cpy; c.fn = fn;
    c.active = true;
}

void Engine::compute_wall_pair(Contact& c) const {
    const int d = c.i;
    const Wall& W = walls_[c.j - n_disks()];
    const int ax = W.axis;
    const double p2 = ax == 0 ? x_[d] : y_[d];
    const double r = r_[d];
    const double dist = (p2 + 0.0) - W.pos;  // [4]
    bool is_new = false;
    if (!c.real) {
        if (std::fabs(dist) > r) { c.active = false; return; }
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
    const double cpx = ax == 0 ? W.pos : x_[d], cpy = ax == 0 ? y_[d] : W.pos;
    const double pen = -(std::fabs(dist) - r);
    const double o = is_new ? 0.0 : c.nox * n.y - c.noy * n.x;
    c.nox = n.x;
    c.noy = n.y;
    const Vec2 u = incident_velocity({W.vx, W.vy}, {vx_[d], vy_[d]}, 0.0, w_[d], r, r, n, pen);
    const Vec2 dus = shear_increment(u, n, dyn_.dt);
    // law [6.2]
    if (pen < 0) {
        c.real = false;
        c.active = false;
        c.fsx = c.fsy = 0.0;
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
    c.fx = fx; c.fy = fy; c.t1 = tw; c.t2 = tw; c.mz = 0.0;
    c.pen = pen; c.nx = n.x; c.ny = n.y; c.cx = cpx; c.cy = cpy; c.fn = fn; c.bending = 0.0;
    c.active = true;
}

// ------------------------------------------------------------------ forces and motion

void Engine::accumulate() {
    const int n = n_disks();
    const int nb = n + n_walls();
#pragma omp parallel for schedule(static)
    for (int b = 0; b < nb; ++b) {
        double fx = 0.0, fy = 0.0, t = 0.0;
        for (int32_t k = inc_start_[b]; k < inc_start_[b + 1]; ++k) {
            const Contact& c = contacts_[inc_[k]];
            if (!c.active) continue;
            const bool wall_pair = c.j >= n;
            // YADE's body 1 is disk i of a disk pair, and the wall of a wall pair
            const bool body1 = wall_pair ? (b == c.j) : (b == c.i);
            if (body1) {
                fx += c.fx; fy += c.fy; t += c.t1;
                if (!wall_pair) t += -c.mz;
            } else {
                fx += -c.fx; fy += -c.fy; t += c.t2;
                if (!wall_pair) t += c.mz;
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
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) {
        const uint8_t bl = blocked_[k];
        if (!(bl & 1)) vx_[k] = velocity_update(vx_[k], fx_[k], m_[k], 0.0, dt, delta, dg);
        if (!(bl & 2)) vy_[k] = velocity_update(vy_[k], fy_[k], m_[k], g, dt, delta, dg);
        if (!(bl & 4)) {
            const double alpha = damped(t_[k] / inertia_[k], w_[k], dt, delta);
            w_[k] = w_[k] + dt * alpha;
        }
        x_[k] = x_[k] + vx_[k] * dt;
        y_[k] = y_[k] + vy_[k] * dt;
        double qw = qw_[k], qz = qz_[k];
        const double w = w_[k];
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
        qw_[k] = qw;
        qz_[k] = qz;
    }
    for (Wall& W : walls_) W.pos = W.pos + (W.axis == 0 ? W.vx : W.vy) * dt;
}

void Engine::step() {
    if (must_rebuild()) rebuild();
    const int n = n_disks();
    const int64_t nc = int64_t(contacts_.size());
#pragma omp parallel for schedule(static)
    for (int64_t p = 0; p < nc; ++p) {
        Contact& c = contacts_[p];
        if (c.j < n) compute_disk_pair(c);
        else compute_wall_pair(c);
    }
    accumulate();
    integrate();
    if (servo_on_ && (iter_ - servo_iter0_) % servo_period_ == 0) {
        Wall& W = walls_[servo_wall_ - n];
        const double f = W.axis == 0 ? W.fx : W.fy;  // the disks push the top wall up: f > 0
        const double err = std::max(-1.0, std::min(1.0, (f - servo_force_) / servo_force_));
        if (W.axis == 0) { W.vx = servo_speed_ * err; W.vy = 0.0; }
        else { W.vx = 0.0; W.vy = servo_speed_ * err; }
    }
    iter_ += 1;
    time_ += dyn_.dt;
}

double Engine::elastic_energy() const {
    double e = 0.0;
    for (const Contact& c : contacts_) {
        if (!c.real || !c.active) continue;
        e += normal_energy(c.kn, c.pen) + tangential_energy(c.ks, {c.fsx, c.fsy}) + rolling_energy(c.kr, c.bending);
    }
    return e;
}

}  // namespace rollpack
