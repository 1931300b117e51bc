// rollpack native engine: see engine.hpp. Section numbers refer to docs/manual/engines/yade-step.md.
#include "engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#if ROLLPACK_X86
#include <immintrin.h>
#endif

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rollpack {

Engine::Engine(ContactModel model, Dynamics dyn, double skin, Rotation rotation)
    : model_(model), dyn_(dyn), skin_(skin), rotation_(rotation), tan_phi_(std::tan(std::atan(model.mu))) {
    if (!(skin > 0)) throw std::invalid_argument("neighbour skin must be > 0");
    if (!(dyn.dt > 0)) throw std::invalid_argument("dt must be > 0");
    simd_ = cpu_has_avx2();
}

bool Engine::cpu_has_avx2() {
#if ROLLPACK_X86
    return __builtin_cpu_supports("avx2");
#else
    return false;
#endif
}

void Engine::set_simd(bool on) {
    if (on && !cpu_has_avx2()) throw std::invalid_argument("this CPU has no AVX2: the vector pair pass cannot run");
    simd_ = on;
    routed_for_ = 0;  // the thread ranges are cut by the pass's costs (route())
    live_for_ = 0;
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
        if (rotation_ == Rotation::Angle) body_[k].o0 = 0.0;
    }
    idle_.assign(n, IdleOrientation{});
    m_ = mass; inertia_ = inertia;
    load_.assign(n, Load{});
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
    b.x = x; b.y = y; b.vx = vx; b.vy = vy; b.w = w;
    const double theta = 2.0 * std::atan2(qz, qw);
    if (rotation_ == Rotation::Quaternion) { b.o0 = qw; b.o1 = qz; idle_[id].theta = theta; }
    else { b.o0 = theta; b.o1 = 0.0; idle_[id].qw = qw; idle_[id].qz = qz; }
    need_rebuild_ = true;
}

void Engine::fix_disk(int id, bool bx, bool by, bool rot) {
    if (id < 0 || id >= n_disks()) throw std::out_of_range("no disk with that id");
    blocked_[id] = uint8_t((bx ? 1 : 0) | (by ? 2 : 0) | (rot ? 4 : 0));
}

void Engine::set_blocked(int id, bool on) {
    fix_disk(id, on, on, on);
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
    for (std::size_t p = 0; p < key_.size(); ++p) {
        if (key_[p].j == wall_id) continue;
        key_[out] = key_[p]; flag_[out] = flag_[p]; state_[out] = state_[p]; made_real_[out] = made_real_[p];
        force_[out] = force_[p]; geom_[out] = geom_[p];
        ++out;
    }
    key_.resize(out); flag_.resize(out); state_.resize(out); made_real_.resize(out);
    force_.resize(out); geom_.resize(out);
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
    threads_ = n;  // the routing follows on the next step (route())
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
    fresh_.clear();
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
        cell_head_.assign(std::size_t(nx) * ny, -1);
        cell_next_.assign(n, -1);
        for (int k = n - 1; k >= 0; --k) {  // each cell's chain in ascending id
            const std::size_t c = std::size_t(cy(body_[k].y)) * nx + cx(body_[k].x);
            cell_next_[k] = cell_head_[c];
            cell_head_[c] = k;
        }
        int nthreads = 1;
#ifdef _OPENMP
        nthreads = threads_;
#endif
        fresh_parts_.resize(nthreads);
#pragma omp parallel num_threads(nthreads)
        {
            int tid = 0;
#ifdef _OPENMP
            tid = omp_get_thread_num();
#endif
            const int lo = int(int64_t(n) * tid / nthreads), hi = int(int64_t(n) * (tid + 1) / nthreads);
            std::vector<PairKey>& out = fresh_parts_[tid];
            out.clear();
            std::vector<int32_t> nb_ids;
            for (int i = lo; i < hi; ++i) {
                nb_ids.clear();
                const Body& bi = body_[i];
                const int ci = cx(bi.x), cj = cy(bi.y);
                for (int b = std::max(0, cj - 1); b <= std::min(ny - 1, cj + 1); ++b)
                    for (int a = std::max(0, ci - 1); a <= std::min(nx - 1, ci + 1); ++a)
                        for (int j = cell_head_[std::size_t(b) * nx + a]; j >= 0; j = cell_next_[j]) {
                            if (j <= i) continue;
                            const Body& bj = body_[j];
                            const double dx = bj.x - bi.x, dy = bj.y - bi.y, s = bi.r + bj.r + skin_;
                            if (dx * dx + dy * dy < s * s) nb_ids.push_back(j);
                        }
                std::sort(nb_ids.begin(), nb_ids.end());
                for (int j : nb_ids) out.push_back(PairKey{i, j});
                for (int w = 0; w < n_walls(); ++w) {
                    const Wall& W = walls_[w];
                    if (!W.active) continue;
                    const double p = W.axis == 0 ? bi.x : bi.y;
                    if (std::fabs(p - W.pos) < bi.r + skin_) out.push_back(PairKey{i, n + w});
                }
            }
        }
        for (auto& part : fresh_parts_) fresh_.insert(fresh_.end(), part.begin(), part.end());
    }
    // carry every real contact over with its history; one that left the candidates stays a
    // candidate until it separates. Forces and geometry are not carried: run()'s last step
    // writes them for every pair, and nothing reads them before.
    key_next_.clear(); flag_next_.clear(); state_next_.clear(); made_next_.clear();
    const std::size_t cap = fresh_.size() + 16;
    key_next_.reserve(cap); flag_next_.reserve(cap); state_next_.reserve(cap); made_next_.reserve(cap);
    auto key_less = [](const PairKey& p, const PairKey& q) { return p.i < q.i || (p.i == q.i && p.j < q.j); };
    std::size_t a = 0, b = 0;
    const std::size_t na = fresh_.size(), nb_old = key_.size();
    auto keep_old = [&](std::size_t k) {
        key_next_.push_back(key_[k]); flag_next_.push_back(kReal);
        state_next_.push_back(state_[k]); made_next_.push_back(made_real_[k]);
    };
    auto take_new = [&](std::size_t k) {
        key_next_.push_back(fresh_[k]); flag_next_.push_back(0);
        state_next_.emplace_back(); made_next_.push_back(-1);
    };
    while (a < na || b < nb_old) {
        if (b < nb_old && !(flag_[b] & kReal)) { ++b; continue; }
        if (b >= nb_old) { take_new(a++); continue; }
        if (a >= na || key_less(key_[b], fresh_[a])) { keep_old(b++); continue; }
        if (key_less(fresh_[a], key_[b])) { take_new(a++); continue; }
        keep_old(b++);
        ++a;
    }
    key_.swap(key_next_); flag_.swap(flag_next_); state_.swap(state_next_); made_real_.swap(made_next_);
    force_.resize(key_.size());
    geom_.resize(key_.size());
    xref_.resize(n);
    yref_.resize(n);
    for (int k = 0; k < n; ++k) { xref_[k] = body_[k].x; yref_[k] = body_[k].y; }
    wref_.resize(walls_.size());
    for (std::size_t k = 0; k < walls_.size(); ++k) wref_[k] = walls_[k].pos;
    max_disp2_ = 0.0;
    need_rebuild_ = false;
    routed_for_ = 0;
    live_for_ = 0;
    ++rebuilds_;
}

void Engine::route() {
    // Thread t owns a contiguous range of disk ids and the candidates whose i it owns; the
    // ranges are cut where the work is cut in equal parts (below). A disk that a candidate
    // of another thread touches is summed after the pair pass from the stored forces, in
    // ascending candidate index (the order every body sums in), and so is every wall; all
    // other disks are summed during the pass by the thread that owns them, also in ascending
    // index. The sums are therefore the ones a single thread makes, whatever the count.
    const int T = threads_, n = n_disks(), nw = n_walls();
    const std::size_t np = key_.size();
    // cut where the work is halved (thirded, ...): in the scalar pass a real contact costs
    // about five times a candidate that does not touch (bench/BUILDS.md), so each candidate
    // weighs 1 + 4 * real; the vector pass computes every lane of a group of four, so there a
    // candidate weighs 1 + real (the real lane's sums)
    const double w_real = vector_pass() ? 1.0 : 4.0;
    const auto weight = [&](std::size_t p) { return 1.0 + w_real * double(flag_[p] & kReal); };
    lo_.assign(T + 1, n);
    lo_[0] = 0;
    double total = 0.0;
    for (std::size_t p = 0; p < np; ++p) total += weight(p);
    {
        double acc = 0.0;
        int t = 1;
        for (std::size_t p = 0; p < np && t < T; ++p) {
            acc += weight(p);
            while (t < T && acc >= total * double(t) / double(T)) {
                lo_[t] = std::max(lo_[t - 1], p + 1 < np ? int(key_[p + 1].i) : n);
                ++t;
            }
        }
    }
    seg_.assign(T + 1, np);
    for (int t = 0; t < T; ++t)
        seg_[t] = std::size_t(std::lower_bound(key_.begin(), key_.end(), lo_[t],
                                               [](const PairKey& k, int v) { return k.i < v; }) - key_.begin());
    std::vector<int> owner(n);
    for (int t = 0; t < T; ++t)
        for (int k = lo_[t]; k < lo_[t + 1]; ++k) owner[k] = t;
    std::vector<uint8_t> edge(n, 0);
    for (const PairKey& k : key_)
        if (k.j < n && owner[k.i] != owner[k.j]) edge[k.j] = 1;
    // gathered bodies: edge disks by id, then the walls
    gather_body_.assign(n + nw, -1);
    gather_id_.clear();
    int ng = 0;
    gdisk_.assign(T + 1, 0);
    for (int t = 0; t < T; ++t) {
        gdisk_[t] = ng;
        for (int k = lo_[t]; k < lo_[t + 1]; ++k)
            if (edge[k]) { gather_body_[k] = ng++; gather_id_.push_back(k); }
    }
    gdisk_[T] = ng;
    for (int w = 0; w < nw; ++w) { gather_body_[n + w] = ng++; gather_id_.push_back(n + w); }
    gather_start_.assign(ng + 1, 0);
    for (std::size_t p = 0; p < np; ++p) {
        const PairKey k = key_[p];
        uint8_t f = uint8_t(flag_[p] & kReal);
        if (gather_body_[k.i] >= 0) { f |= kGatherI; ++gather_start_[gather_body_[k.i] + 1]; }
        if (gather_body_[k.j] >= 0) { f |= kGatherJ; ++gather_start_[gather_body_[k.j] + 1]; }
        flag_[p] = f;
    }
    for (int g = 0; g < ng; ++g) gather_start_[g + 1] += gather_start_[g];
    gather_list_.assign(gather_start_[ng], 0);
    std::vector<int32_t> fill(gather_start_.begin(), gather_start_.end() - 1);
    for (std::size_t p = 0; p < np; ++p) {
        const PairKey k = key_[p];
        const int64_t wall = k.j >= n ? 1 : 0;
        // YADE's body 1 is disk i of a disk pair and the wall of a wall pair
        if (flag_[p] & kGatherI) gather_list_[fill[gather_body_[k.i]]++] = (int64_t(p) << 2) | ((wall ? 1 : 0) << 1) | wall;
        if (flag_[p] & kGatherJ) gather_list_[fill[gather_body_[k.j]]++] = (int64_t(p) << 2) | ((wall ? 0 : 1) << 1) | wall;
    }
    routed_for_ = T;
    live_for_ = 0;
}

// ------------------------------------------------------------------ one pair

// Whether a candidate that is not a contact stays apart in this step: one test for the pair
// pass and for the vector pass's scan (find_forming), so that both decide alike, to the bit.
// Disks [3.1]: the test is D^2 - |d|^2 < 0, not overlap >= 0; D = r1 + r2, (dx, dy) = x2 - x1.
static inline bool disks_apart(double dx, double dy, double D) { return D * D - (dx * dx + dy * dy) < 0; }
// A disk and a wall [4]: the disk's signed distance from the wall, and whether it exceeds r.
static inline double wall_distance(const Body& b, const Wall& W) { return ((W.axis == 0 ? b.x : b.y) + 0.0) - W.pos; }
static inline bool wall_apart(double dist, double r) { return std::fabs(dist) > r; }

inline __attribute__((always_inline)) bool Engine::compute_disk_pair(std::size_t p, ContactForce& f, ContactGeometry& g) {
    const PairKey key = key_[p];
    const Body& b1 = body_[key.i];
    const Body& b2 = body_[key.j];
    const double dx = b2.x - b1.x, dy = b2.y - b1.y;
    const double r1 = b1.r, r2 = b2.r;
    uint8_t& flag = flag_[p];
    bool is_new = false;
    if (!(flag & kReal)) {
        if (disks_apart(dx, dy, r1 + r2)) { f.active = false; return false; }
        is_new = true;
    }
    ContactState& c = state_[p];
    if (is_new) {
        flag |= kReal;
        made_real_[p] = iter_;
        const PairStiffness k = pair_stiffness(model_.kn, model_.ks, r1, r2);  // [5.1]
        c.kn = k.kn;
        c.ks = k.ks;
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
            c.q10w = b1.o0; c.q10z = b1.o1; c.q20w = b2.o0; c.q20z = b2.o1;
        } else {
            bending = relative_rotation(b1.o0, b1.o1, c.q10w, c.q10z, b2.o0, b2.o1, c.q20w, c.q20z);
        }
    } else if (is_new) {
        c.q10z = b1.o0;
        c.q20z = b2.o0;
    } else {
        bending = (b1.o0 - c.q10z) - (b2.o0 - c.q20z);
        if (bending > M_PI || bending < -M_PI) bending = std::remainder(bending, 2.0 * M_PI);
    }
    // law [6.1]; a contact formed in this step starts with no shear force
    Vec2 fs = is_new ? Vec2{0.0, 0.0} : Vec2{c.fsx, c.fsy};
    const double fn = normal_force(c.kn, pen);
    if (-fn > 0) {  // separated: the contact ends, its history is lost, no force this step
        flag &= uint8_t(~kReal);
        c.fsx = c.fsy = 0.0;
        f.active = false;
        return false;
    }
    fs = rotate_shear(fs, o);
    fs = tangential_update(fs, c.ks, dus, fn, tan_phi_);
    c.fsx = fs.x;
    c.fsy = fs.y;
    const double fx = -(fn * n.x) - fs.x, fy = -(fn * n.y) - fs.y;
    const double a1x = cpx - b1.x, a1y = cpy - b1.y;
    const double a2x = cpx - b2.x, a2y = cpy - b2.y;
    f.fx = fx;
    f.fy = fy;
    f.t1 = a1x * fy - a1y * fx;
    f.t2 = -(a2x * fy - a2y * fx);
    f.mz = rolling_moment(rolling_stiffness(model_.kn, model_.b, r1, r2), bending);
    f.active = true;
    g = ContactGeometry{pen, n.x, n.y, cpx, cpy, fn, bending};
    return true;
}

inline __attribute__((always_inline)) bool Engine::compute_wall_pair(std::size_t p, ContactForce& f, ContactGeometry& g) {
    const PairKey key = key_[p];
    const Body& b = body_[key.i];
    const Wall& W = walls_[key.j - n_disks()];
    const int ax = W.axis;
    const double r = b.r;
    const double dist = wall_distance(b, W);
    uint8_t& flag = flag_[p];
    bool is_new = false;
    if (!(flag & kReal)) {
        if (wall_apart(dist, r)) { f.active = false; return false; }
        is_new = true;
    }
    ContactState& c = state_[p];
    if (is_new) {
        flag |= kReal;
        made_real_[p] = iter_;
        c.kn = model_.kn;  // [5.2]: constant springs, frictionless
        c.ks = model_.ks;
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
        flag &= uint8_t(~kReal);
        c.fsx = c.fsy = 0.0;
        f.active = false;
        return false;
    }
    const double fn = c.kn * std::max(pen, 0.0);
    const Vec2 N{fn * n.x, fn * n.y};
    Vec2 fs = rotate_shear({c.fsx, c.fsy}, o);
    fs = tangential_update_wall(fs, c.ks, dus, N, 0.0);
    c.fsx = fs.x;
    c.fsy = fs.y;
    const double fx = -N.x - fs.x, fy = -N.y - fs.y;
    const double tw = (r - 0.5 * pen) * (n.x * fy - n.y * fx);
    f = ContactForce{fx, fy, tw, tw, 0.0, true};
    g = ContactGeometry{pen, n.x, n.y, cpx, cpy, fn, 0.0};
    return true;
}

// ------------------------------------------------------------------ forces and motion

template <bool Record, bool Routed>
inline __attribute__((always_inline)) void Engine::one_pair(std::size_t p, ContactForce& f_scratch, ContactGeometry& g_scratch) {
    // one candidate: its force goes to its bodies at once. Routed (more than one thread): a
    // body summed in the gather gets nothing here, the pair's force is stored for it instead.
    // The geometry kept for snapshots is written only when a snapshot can follow (Record).
    const int n = n_disks();
    const PairKey k = key_[p];
    const uint8_t route = Routed ? uint8_t(flag_[p] & (kGatherI | kGatherJ)) : uint8_t(0);
    ContactForce& c = (Record || route) ? force_[p] : f_scratch;
    ContactGeometry& g = Record ? geom_[p] : g_scratch;
    const int i = k.i, j = k.j;
    if (j < n) {
        if (!compute_disk_pair(p, c, g)) return;
        if (!(route & kGatherI)) {
            Load& L = load_[i];
            L.fx += c.fx; L.fy += c.fy; L.t += c.t1;
            L.t += -c.mz;
        }
        if (!(route & kGatherJ)) {
            Load& L = load_[j];
            L.fx += -c.fx; L.fy += -c.fy; L.t += c.t2;
            L.t += c.mz;
        }
    } else {
        if (!compute_wall_pair(p, c, g)) return;
        if (!Routed) {
            Wall& W = walls_[j - n];
            W.fx += c.fx; W.fy += c.fy; W.t += c.t1;
        }
        if (!(route & kGatherI)) {
            Load& L = load_[i];
            L.fx += -c.fx; L.fy += -c.fy; L.t += c.t2;
        }
    }
}

template <bool Record, bool Routed>
void Engine::pairs(std::size_t p0, std::size_t p1) {
    // one pass over the candidates [p0, p1), in ascending pair index per body: the order YADE
    // sums them in
    ContactForce f_scratch;
    ContactGeometry g_scratch;
    for (std::size_t p = p0; p < p1; ++p) one_pair<Record, Routed>(p, f_scratch, g_scratch);
}

#if ROLLPACK_X86
// Four records' fields in the lanes of AVX2 registers and back, built from 128-bit loads and
// stores, inserts and unpacks only: no lane-crossing permute (vperm2f128 is eight micro-ops on
// Zen 1, one 128-bit insert or extract is one or two). These move data and compute nothing.

// (p_l[0]) and (p_l[1]) of four records p_0..p_3, lane l from p_l
__attribute__((target("avx2"), always_inline)) static inline void load_pairs4(const double* p0, const double* p1,
                                                                            const double* p2, const double* p3,
                                                                            __m256d& lo, __m256d& hi) {
    const __m256d u02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p0)), _mm_loadu_pd(p2), 1);
    const __m256d u13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p1)), _mm_loadu_pd(p3), 1);
    lo = _mm256_unpacklo_pd(u02, u13);
    hi = _mm256_unpackhi_pd(u02, u13);
}

// the inverse: p_l[0] = lane l of lo, p_l[1] = lane l of hi
__attribute__((target("avx2"), always_inline)) static inline void store_pairs4(__m256d lo, __m256d hi, double* p0,
                                                                             double* p1, double* p2, double* p3) {
    const __m256d t02 = _mm256_unpacklo_pd(lo, hi), t13 = _mm256_unpackhi_pd(lo, hi);
    _mm_storeu_pd(p0, _mm256_castpd256_pd128(t02));
    _mm_storeu_pd(p2, _mm256_extractf128_pd(t02, 1));
    _mm_storeu_pd(p1, _mm256_castpd256_pd128(t13));
    _mm_storeu_pd(p3, _mm256_extractf128_pd(t13, 1));
}

// the stepped fields of four bodies (each a 64-byte Body: x y vx vy w r o0 o1), one per lane
struct Lanes4 {
    __m256d x, y, vx, vy, w, r, o0;
};

__attribute__((target("avx2"), always_inline)) static inline Lanes4 load_bodies(const double* bx, const int32_t* o) {
    Lanes4 L;
    const double *b0 = bx + o[0], *b1 = bx + o[1], *b2 = bx + o[2], *b3 = bx + o[3];
    __m256d o1;
    load_pairs4(b0, b1, b2, b3, L.x, L.y);
    load_pairs4(b0 + 2, b1 + 2, b2 + 2, b3 + 2, L.vx, L.vy);
    load_pairs4(b0 + 4, b1 + 4, b2 + 4, b3 + 4, L.w, L.r);
    load_pairs4(b0 + 6, b1 + 6, b2 + 6, b3 + 6, L.o0, o1);
    return L;
}

// the candidates of the idle list (none a contact) that become ones in this step, ascending: the
// tests of compute_disk_pair and compute_wall_pair, on the same numbers
void Engine::find_forming(const std::vector<int32_t>& idle, std::vector<int32_t>& forming) const {
    const int n = n_disks();
    const std::size_t m = idle.size(), ahead = 16;  // the second body's line on its way
    forming.clear();
    for (std::size_t x = 0; x < m; ++x) {
        if (x + ahead < m) {
            const int32_t j = key_[idle[x + ahead]].j;
            if (j < n) _mm_prefetch(reinterpret_cast<const char*>(&body_[j]), _MM_HINT_T0);
        }
        const int32_t p = idle[x];
        const PairKey k = key_[p];
        const Body& b1 = body_[k.i];
        if (k.j < n) {
            const Body& b2 = body_[k.j];
            if (!disks_apart(b2.x - b1.x, b2.y - b1.y, b1.r + b2.r)) forming.push_back(p);
        } else if (!wall_apart(wall_distance(b1, walls_[k.j - n]), b1.r)) {
            forming.push_back(p);
        }
    }
}

// The same pass, four contacts at a time in the four lanes of AVX2 registers, for angle rotation
// and the steps that keep no geometry: the real contacts and the candidates that become ones in
// this step, in ascending pair index (the others add nothing to any body). Each lane evaluates
// the very expressions of compute_disk_pair (the same operations in the same order, each
// correctly rounded as in scalar code, and no multiply-add: the target enables AVX2 only, not
// FMA), and the forces are then summed into the bodies lane by lane in ascending pair index. So
// every bit is the scalar pass's.
// A pair that is not the common case takes the scalar path in its turn: a contact that forms or
// ends in this step, a relative rotation that must be wrapped; a group of four with a wall pair
// is all scalar.
template <bool Routed>
__attribute__((target("avx2"))) void Engine::pairs_avx2(int t) {
    const int n = n_disks();
    // the lanes: the real contacts (lanes_[t].live, ascending) and the candidates that become
    // contacts in this step (forming, ascending), merged in ascending index. A candidate that is neither
    // adds nothing to any body in the scalar pass, so leaving it out keeps every sum's order.
    std::vector<int32_t>& live = lanes_[t].live;
    std::vector<int32_t>& next = lanes_[t].next;
    std::vector<int32_t>& forming = lanes_[t].forming;
    std::vector<int32_t>& idle = lanes_[t].idle;
    std::vector<int32_t>& ended = lanes_[t].ended;
    find_forming(idle, forming);
    next.clear();
    ended.clear();
    ContactForce f_scratch;
    ContactGeometry g_scratch;
    const double* bx = reinterpret_cast<const double*>(body_.data());  // a Body is 8 doubles: field f of body i is bx[8*i + f]
    static_assert(sizeof(Body) == 8 * sizeof(double), "Body must be 8 doubles");
    static_assert(sizeof(ContactState) == 10 * sizeof(double), "ContactState must be 10 doubles");
    static_assert(sizeof(PairKey) == 8, "PairKey must be two int32");
    const __m256d zero = _mm256_setzero_pd(), half = _mm256_set1_pd(0.5), two = _mm256_set1_pd(2.0);
    const __m256d signbit = _mm256_set1_pd(-0.0);
    const __m256d pi = _mm256_set1_pd(M_PI), mpi = _mm256_set1_pd(-M_PI);
    const __m256d dt = _mm256_set1_pd(dyn_.dt), tan_phi = _mm256_set1_pd(tan_phi_);
    const __m256d kn_model = _mm256_set1_pd(model_.kn), b_model = _mm256_set1_pd(model_.b);
    alignas(32) double FX[4], FY[4], T1[4], T2[4], MZ[4];
    std::size_t a = 0, b = 0;
    const std::size_t na = live.size(), nf = forming.size();
    auto take = [&]() -> int32_t {
        return (b >= nf || (a < na && live[a] < forming[b])) ? live[a++] : forming[b++];
    };
    auto scalar = [&](int32_t q) {
        const bool was_real = flag_[q] & kReal;
        one_pair<false, Routed>(std::size_t(q), f_scratch, g_scratch);
        if (flag_[q] & kReal) next.push_back(q);
        else if (was_real) ended.push_back(q);
    };
    const std::size_t ahead = 8;  // contacts: two groups ahead
    while (na + nf - a - b >= 4) {
        // the live contacts two groups on: their bodies and states on their way into the cache
        // while this group computes (the group is longer than the core's reorder window, so
        // without this each group waits for its own loads)
        if (a + ahead + 4 <= na) {
            for (std::size_t l = a + ahead; l < a + ahead + 4; ++l) {
                const int32_t q = live[l];
                const PairKey k = key_[q];
                _mm_prefetch(reinterpret_cast<const char*>(&body_[k.i]), _MM_HINT_T0);
                _mm_prefetch(reinterpret_cast<const char*>(&body_[k.j]), _MM_HINT_T0);
                _mm_prefetch(reinterpret_cast<const char*>(&state_[q]), _MM_HINT_T0);
                _mm_prefetch(reinterpret_cast<const char*>(&state_[q]) + 72, _MM_HINT_T0);
            }
        }
        alignas(16) int32_t Q[4], I[4], J[4];
        int real_m = 0, wall_m = 0;
        for (int l = 0; l < 4; ++l) {
            Q[l] = take();
            const PairKey k = key_[Q[l]];
            const bool wall = k.j >= n;
            // a wall pair takes the scalar path in its turn; its lane computes the disk with
            // itself (not a number, and never read)
            I[l] = k.i << 3;
            J[l] = (wall ? k.i : k.j) << 3;
            wall_m |= int(wall) << l;
            real_m |= (flag_[Q[l]] & kReal) << l;
        }
        const Lanes4 B1 = load_bodies(bx, I), B2 = load_bodies(bx, J);
        const __m256d x1 = B1.x, x2 = B2.x, y1 = B1.y, y2 = B2.y, r1 = B1.r, r2 = B2.r;
        const __m256d dx = _mm256_sub_pd(x2, x1), dy = _mm256_sub_pd(y2, y1);
        const __m256d D = _mm256_add_pd(r1, r2);
        const __m256d d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        // a pair that becomes a contact in this step takes the scalar path too
        const int forms_m = ~real_m & 15;
        // the four contact states (each 10 doubles: fsx fsy nox noy | q10w q10z q20w q20z | kn ks)
        const double* c0 = &state_[Q[0]].fsx;
        const double* c1 = &state_[Q[1]].fsx;
        const double* c2 = &state_[Q[2]].fsx;
        const double* c3 = &state_[Q[3]].fsx;
        __m256d fsx0, fsy0, nox, noy, kn, ks, q10z, q20z, unused;
        load_pairs4(c0, c1, c2, c3, fsx0, fsy0);
        load_pairs4(c0 + 2, c1 + 2, c2 + 2, c3 + 2, nox, noy);
        load_pairs4(c0 + 4, c1 + 4, c2 + 4, c3 + 4, unused, q10z);
        load_pairs4(c0 + 6, c1 + 6, c2 + 6, c3 + 6, unused, q20z);
        load_pairs4(c0 + 8, c1 + 8, c2 + 8, c3 + 8, kn, ks);
        const __m256d L = _mm256_sqrt_pd(d2);
        const __m256d nx = _mm256_div_pd(dx, L), ny = _mm256_div_pd(dy, L);
        const __m256d pen = _mm256_sub_pd(D, L);
        const __m256d fn = _mm256_mul_pd(kn, _mm256_sub_pd(pen, zero));
        const __m256d o11 = B1.o0, o12 = B2.o0;
        const __m256d bending = _mm256_sub_pd(_mm256_sub_pd(o11, q10z), _mm256_sub_pd(o12, q20z));
        // [6.1] a contact ends (-fn > 0), or theta_r must be wrapped to [-pi, pi]: scalar
        const __m256d odd = _mm256_or_pd(_mm256_cmp_pd(_mm256_xor_pd(fn, signbit), zero, _CMP_GT_OQ),
                                         _mm256_or_pd(_mm256_cmp_pd(bending, pi, _CMP_GT_OQ),
                                                      _mm256_cmp_pd(bending, mpi, _CMP_LT_OQ)));
        const int scalar_m = forms_m | wall_m | (_mm256_movemask_pd(odd) & real_m);
        // geometry [3.2], [3.3]
        const __m256d s1 = _mm256_sub_pd(r1, _mm256_mul_pd(half, pen));
        const __m256d cpx = _mm256_add_pd(x1, _mm256_mul_pd(s1, nx)), cpy = _mm256_add_pd(y1, _mm256_mul_pd(s1, ny));
        const __m256d o = _mm256_sub_pd(_mm256_mul_pd(nox, ny), _mm256_mul_pd(noy, nx));
        // incident velocity with the ratcheting correction, and the shear increment
        const __m256d vx1 = B1.vx, vx2 = B2.vx, vy1 = B1.vy, vy2 = B2.vy, w1 = B1.w, w2 = B2.w;
        const __m256d alpha = _mm256_div_pd(D, _mm256_sub_pd(D, pen));
        const __m256d ux = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(vx2, vx1), alpha),
                                                       _mm256_mul_pd(w2, _mm256_mul_pd(r2, ny))),
                                         _mm256_mul_pd(w1, _mm256_mul_pd(r1, ny)));
        const __m256d uy = _mm256_sub_pd(_mm256_sub_pd(_mm256_mul_pd(_mm256_sub_pd(vy2, vy1), alpha),
                                                       _mm256_mul_pd(w2, _mm256_mul_pd(r2, nx))),
                                         _mm256_mul_pd(w1, _mm256_mul_pd(r1, nx)));
        const __m256d sn = _mm256_add_pd(_mm256_mul_pd(ux, nx), _mm256_mul_pd(uy, ny));
        const __m256d dusx = _mm256_mul_pd(_mm256_sub_pd(ux, _mm256_mul_pd(sn, nx)), dt);
        const __m256d dusy = _mm256_mul_pd(_mm256_sub_pd(uy, _mm256_mul_pd(sn, ny)), dt);
        // the shear spring [6.1 steps 4-6]: carried into the new tangent plane, incremented, capped
        const __m256d fsx1 = _mm256_sub_pd(fsx0, _mm256_mul_pd(fsy0, o));
        const __m256d fsy1 = _mm256_add_pd(fsy0, _mm256_mul_pd(fsx0, o));
        const __m256d fsx2 = _mm256_sub_pd(fsx1, _mm256_mul_pd(ks, dusx));
        const __m256d fsy2 = _mm256_sub_pd(fsy1, _mm256_mul_pd(ks, dusy));
        const __m256d norm = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(fsx2, fsx2), _mm256_mul_pd(fsy2, fsy2)));
        // std::max(0.0, v) is (0 < v) ? v : 0.0; maxpd(v, 0) is (v > 0) ? v : 0: the same value
        const __m256d fmax = _mm256_max_pd(_mm256_add_pd(zero, _mm256_mul_pd(fn, tan_phi)), zero);
        const __m256d slide = _mm256_cmp_pd(norm, fmax, _CMP_GT_OQ);
        const __m256d rho = _mm256_div_pd(fmax, norm);
        const __m256d fsx = _mm256_blendv_pd(fsx2, _mm256_mul_pd(rho, fsx2), slide);
        const __m256d fsy = _mm256_blendv_pd(fsy2, _mm256_mul_pd(rho, fsy2), slide);
        // force on body 1, the torques of its two arms, the rolling moment
        const __m256d fx = _mm256_sub_pd(_mm256_xor_pd(_mm256_mul_pd(fn, nx), signbit), fsx);
        const __m256d fy = _mm256_sub_pd(_mm256_xor_pd(_mm256_mul_pd(fn, ny), signbit), fsy);
        const __m256d a1x = _mm256_sub_pd(cpx, x1), a1y = _mm256_sub_pd(cpy, y1);
        const __m256d a2x = _mm256_sub_pd(cpx, x2), a2y = _mm256_sub_pd(cpy, y2);
        const __m256d t1 = _mm256_sub_pd(_mm256_mul_pd(a1x, fy), _mm256_mul_pd(a1y, fx));
        const __m256d t2 = _mm256_xor_pd(_mm256_sub_pd(_mm256_mul_pd(a2x, fy), _mm256_mul_pd(a2y, fx)), signbit);
        // rolling_stiffness: std::min(r1, r2) is (r2 < r1) ? r2 : r1, as minpd(r2, r1)
        const __m256d arm = _mm256_mul_pd(_mm256_mul_pd(b_model, two), _mm256_min_pd(r2, r1));
        const __m256d kr = _mm256_mul_pd(_mm256_mul_pd(kn_model, arm), arm);
        const __m256d mz = _mm256_add_pd(zero, _mm256_mul_pd(kr, bending));
        _mm256_store_pd(FX, fx); _mm256_store_pd(FY, fy);
        _mm256_store_pd(T1, t1); _mm256_store_pd(T2, t2); _mm256_store_pd(MZ, mz);
        // (fsx, fsy, nox, noy) of each lane, the first 4 doubles of its ContactState, written
        // below for the lanes the vector pass keeps
        alignas(32) double ROW[4][4];
        store_pairs4(fsx, fsy, ROW[0], ROW[1], ROW[2], ROW[3]);
        store_pairs4(nx, ny, ROW[0] + 2, ROW[1] + 2, ROW[2] + 2, ROW[3] + 2);
        for (int l = 0; l < 4; ++l) {
            const std::size_t q = std::size_t(Q[l]);
            const uint8_t route = Routed ? uint8_t(flag_[q] & (kGatherI | kGatherJ)) : uint8_t(0);
            if (scalar_m >> l & 1) {
                scalar(Q[l]);
                continue;
            }
            next.push_back(Q[l]);
            std::memcpy(&state_[q].fsx, ROW[l], sizeof ROW[l]);
            if (route) force_[q] = ContactForce{FX[l], FY[l], T1[l], T2[l], MZ[l], true};
            if (!(route & kGatherI)) {
                Load& Li = load_[I[l] >> 3];
                Li.fx += FX[l]; Li.fy += FY[l]; Li.t += T1[l];
                Li.t += -MZ[l];
            }
            if (!(route & kGatherJ)) {
                Load& Lj = load_[J[l] >> 3];
                Lj.fx += -FX[l]; Lj.fy += -FY[l]; Lj.t += T2[l];
                Lj.t += MZ[l];
            }
        }
    }
    while (a + b < na + nf) scalar(take());
    live.swap(next);
    // the idle list for the next step: the candidates that stay idle (a forming one became a
    // contact, or not) and the contacts that ended, in ascending index
    if (!forming.empty() || !ended.empty()) {
        std::vector<int32_t>& idle_next = lanes_[t].idle_next;
        idle_next.clear();
        std::size_t e = 0;
        const std::size_t ne = ended.size();
        for (const int32_t q : idle) {
            if (flag_[q] & kReal) continue;
            while (e < ne && ended[e] < q) idle_next.push_back(ended[e++]);
            idle_next.push_back(q);
        }
        while (e < ne) idle_next.push_back(ended[e++]);
        idle.swap(idle_next);
    }
}

void Engine::make_live() {
    // each thread's real contacts, ascending; a candidate that is not one carries no force
    // (the gather reads force_.active of every candidate of a gathered body)
    const int T = threads_;
    lanes_.resize(T);
    for (int t = 0; t < T; ++t) {
        const std::size_t p0 = T == 1 ? 0 : seg_[t], p1 = T == 1 ? key_.size() : seg_[t + 1];
        std::vector<int32_t>& live = lanes_[t].live;
        std::vector<int32_t>& idle = lanes_[t].idle;
        live.clear();
        idle.clear();
        for (std::size_t p = p0; p < p1; ++p) {
            if (flag_[p] & kReal) {
                live.push_back(int32_t(p));
            } else {
                idle.push_back(int32_t(p));
                force_[p].active = false;
            }
        }
    }
    live_for_ = T;
}
#endif

void Engine::gather(int g0, int g1) {
    // the bodies routed to the gather: every pair's stored force, in ascending pair index
    const int n = n_disks();
    for (int g = g0; g < g1; ++g) {
        double fx = 0.0, fy = 0.0, t = 0.0;
        for (int32_t k = gather_start_[g]; k < gather_start_[g + 1]; ++k) {
            const int64_t e = gather_list_[k];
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
        const int body = gather_id_[g];
        if (body >= n) {
            Wall& W = walls_[body - n];
            W.fx = fx; W.fy = fy; W.t = t;
        } else {
            Load& L = load_[body];
            L.fx = fx; L.fy = fy; L.t = t;
        }
    }
}

double Engine::integrate(int lo, int hi) {
#if ROLLPACK_X86
    if (vector_pass()) return integrate_avx2(lo, hi);
#endif
    // leapfrog with Cundall's local damping [9]. In angle rotation two disks at a time, lane
    // by lane with the very expressions of the one-disk form below: two independent chains of
    // divisions in one stream of instructions, which one disk at a time leaves waiting.
    const double dt = dyn_.dt, delta = dyn_.damping, g = -dyn_.gravity, gx = dyn_.gravity_x;
    const bool dg = dyn_.damp_gravity;
    const bool have_ref = xref_.size() == body_.size();
    double d2max = 0.0;
    int k = lo;
    if (rotation_ == Rotation::Angle) {
        for (; k + 1 < hi; k += 2) {
            if ((blocked_[k] | blocked_[k + 1]) != 0) {
                d2max = std::max(d2max, integrate_one(k, dt, delta, gx, g, dg, have_ref));
                d2max = std::max(d2max, integrate_one(k + 1, dt, delta, gx, g, dg, have_ref));
                continue;
            }
            double vx[2], vy[2], w[2];
            for (int l = 0; l < 2; ++l) {
                const Body& b = body_[k + l];
                const Load& L = load_[k + l];
                vx[l] = velocity_update(b.vx, L.fx, m_[k + l], gx, dt, delta, dg);
                vy[l] = velocity_update(b.vy, L.fy, m_[k + l], g, dt, delta, dg);
                w[l] = b.w + dt * damped(L.t / inertia_[k + l], b.w, dt, delta);
            }
            for (int l = 0; l < 2; ++l) {
                Body& b = body_[k + l];
                b.vx = vx[l]; b.vy = vy[l]; b.w = w[l];
                b.x = b.x + b.vx * dt;
                b.y = b.y + b.vy * dt;
                b.o0 = b.o0 + b.w * dt;
                if (have_ref) {
                    const double dx = b.x - xref_[k + l], dy = b.y - yref_[k + l];
                    d2max = std::max(d2max, dx * dx + dy * dy);
                }
            }
        }
    }
    for (; k < hi; ++k) d2max = std::max(d2max, integrate_one(k, dt, delta, gx, g, dg, have_ref));
    return d2max;
}

#if ROLLPACK_X86
// one Cundall-damped acceleration component, four lanes: a*(1 - delta*sgn(a*(v + (dt/2)*a))),
// sgn as kernels.hpp forms it ((t > 0) - (t < 0): exactly 1, -1 or +0)
__attribute__((target("avx2"), always_inline)) static inline __m256d damped4(__m256d a, __m256d v, __m256d half_dt,
                                                                           __m256d delta) {
    const __m256d t = _mm256_mul_pd(a, _mm256_add_pd(v, _mm256_mul_pd(half_dt, a)));
    const __m256d zero = _mm256_setzero_pd();
    const __m256d sg = _mm256_sub_pd(_mm256_and_pd(_mm256_cmp_pd(t, zero, _CMP_GT_OQ), _mm256_set1_pd(1.0)),
                                     _mm256_and_pd(_mm256_cmp_pd(t, zero, _CMP_LT_OQ), _mm256_set1_pd(1.0)));
    return _mm256_mul_pd(a, _mm256_sub_pd(_mm256_set1_pd(1.0), _mm256_mul_pd(delta, sg)));
}

// velocity_update of kernels.hpp, four lanes
__attribute__((target("avx2"), always_inline)) static inline __m256d velocity4(__m256d v, __m256d f, __m256d m, __m256d g,
                                                                             __m256d dt, __m256d half_dt, __m256d delta,
                                                                             bool damp_gravity) {
    __m256d a = damp_gravity ? _mm256_add_pd(_mm256_div_pd(f, m), g) : _mm256_div_pd(f, m);
    a = damped4(a, v, half_dt, delta);
    if (!damp_gravity) a = _mm256_add_pd(a, g);
    return _mm256_add_pd(v, _mm256_mul_pd(dt, a));
}

// The integrator in angle rotation, four disks at a time in the lanes of AVX2 registers, with
// the one-disk expressions (integrate_one): the same bits. Four disks any of which is blocked
// take the one-disk form.
__attribute__((target("avx2"))) double Engine::integrate_avx2(int lo, int hi) {
    const double dts = dyn_.dt, deltas = dyn_.damping;
    const bool dg = dyn_.damp_gravity;
    const bool have_ref = xref_.size() == body_.size();
    const __m256d dt = _mm256_set1_pd(dts), half_dt = _mm256_set1_pd(0.5 * dts), delta = _mm256_set1_pd(deltas);
    const __m256d g = _mm256_set1_pd(-dyn_.gravity), gx = _mm256_set1_pd(dyn_.gravity_x);
    __m256d d2max4 = _mm256_setzero_pd();
    double d2max = 0.0;
    int k = lo;
    for (; k + 3 < hi; k += 4) {
        uint32_t bl;
        std::memcpy(&bl, &blocked_[k], 4);
        if (bl != 0) {
            for (int l = 0; l < 4; ++l)
                d2max = std::max(d2max, integrate_one(k + l, dts, deltas, dyn_.gravity_x, -dyn_.gravity, dg, have_ref));
            continue;
        }
        double* bp = &body_[k].x;
        __m256d x, y, vx, vy, w, r, o0, o1;
        load_pairs4(bp, bp + 8, bp + 16, bp + 24, x, y);
        load_pairs4(bp + 2, bp + 10, bp + 18, bp + 26, vx, vy);
        load_pairs4(bp + 4, bp + 12, bp + 20, bp + 28, w, r);
        load_pairs4(bp + 6, bp + 14, bp + 22, bp + 30, o0, o1);
        const double* Lp = &load_[k].fx;  // a Load is 3 doubles: fx fy t
        const __m256d fx = _mm256_setr_pd(Lp[0], Lp[3], Lp[6], Lp[9]);
        const __m256d fy = _mm256_setr_pd(Lp[1], Lp[4], Lp[7], Lp[10]);
        const __m256d tz = _mm256_setr_pd(Lp[2], Lp[5], Lp[8], Lp[11]);
        const __m256d m = _mm256_loadu_pd(&m_[k]), I = _mm256_loadu_pd(&inertia_[k]);
        vx = velocity4(vx, fx, m, gx, dt, half_dt, delta, dg);
        vy = velocity4(vy, fy, m, g, dt, half_dt, delta, dg);
        w = _mm256_add_pd(w, _mm256_mul_pd(dt, damped4(_mm256_div_pd(tz, I), w, half_dt, delta)));
        x = _mm256_add_pd(x, _mm256_mul_pd(vx, dt));
        y = _mm256_add_pd(y, _mm256_mul_pd(vy, dt));
        o0 = _mm256_add_pd(o0, _mm256_mul_pd(w, dt));
        store_pairs4(x, y, bp, bp + 8, bp + 16, bp + 24);
        store_pairs4(vx, vy, bp + 2, bp + 10, bp + 18, bp + 26);
        store_pairs4(w, r, bp + 4, bp + 12, bp + 20, bp + 28);
        store_pairs4(o0, o1, bp + 6, bp + 14, bp + 22, bp + 30);
        if (have_ref) {
            const __m256d dx = _mm256_sub_pd(x, _mm256_loadu_pd(&xref_[k])), dy = _mm256_sub_pd(y, _mm256_loadu_pd(&yref_[k]));
            d2max4 = _mm256_max_pd(d2max4, _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)));
        }
    }
    for (; k < hi; ++k) d2max = std::max(d2max, integrate_one(k, dts, deltas, dyn_.gravity_x, -dyn_.gravity, dg, have_ref));
    // the largest of a set is the same in any order
    alignas(32) double m4[4];
    _mm256_store_pd(m4, d2max4);
    for (double v : m4) d2max = std::max(d2max, v);
    return d2max;
}
#endif

inline double Engine::integrate_one(int k, double dt, double delta, double gx, double g, bool dg, bool have_ref) {
    Body& b = body_[k];
    const Load& L = load_[k];
    const uint8_t bl = blocked_[k];
    if (!(bl & 1)) b.vx = velocity_update(b.vx, L.fx, m_[k], gx, dt, delta, dg);
    if (!(bl & 2)) b.vy = velocity_update(b.vy, L.fy, m_[k], g, dt, delta, dg);
    if (!(bl & 4)) {
        const double alpha = damped(L.t / inertia_[k], b.w, dt, delta);
        b.w = b.w + dt * alpha;
    }
    b.x = b.x + b.vx * dt;
    b.y = b.y + b.vy * dt;
    if (rotation_ == Rotation::Angle) {
        b.o0 = b.o0 + b.w * dt;
    } else {
        double qw = b.o0, qz = b.o1;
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
        b.o0 = qw;
        b.o1 = qz;
    }
    if (!have_ref) return 0.0;
    const double dx = b.x - xref_[k], dy = b.y - yref_[k];
    return dx * dx + dy * dy;
}

void Engine::step(bool record) {
    if (must_rebuild()) rebuild();
    const int n = n_disks();
    const std::size_t np = key_.size();
    double d2max = max_disp2_;
    // the vector pass, or the scalar pass (which makes and ends contacts without the vector
    // pass's lists, so they are listed again after it)
    const bool vector = !record && vector_pass();
    if (threads_ == 1) {
        std::fill(load_.begin(), load_.end(), Load{});
        for (Wall& W : walls_) W.fx = W.fy = W.t = 0.0;
        if (vector) {
            if (live_for_ != 1) make_live();
            pairs_avx2<false>(0);
        } else if (record) {
            pairs<true, false>(0, np);
        } else {
            pairs<false, false>(0, np);
        }
        d2max = std::max(d2max, integrate(0, n));
    } else {
        if (routed_for_ != threads_) route();
        const int T = threads_;
        if (vector && live_for_ != T) make_live();
        // one parallel region per step: the pair pass over the thread's own candidates, one
        // barrier, then the gather of the bodies routed to it and the integration of its disks
#pragma omp parallel num_threads(T) reduction(max : d2max)
        {
            int t = 0;
#ifdef _OPENMP
            t = omp_get_thread_num();
#endif
            std::fill(load_.begin() + lo_[t], load_.begin() + lo_[t + 1], Load{});
            if (record) pairs<true, true>(seg_[t], seg_[t + 1]);
            else if (vector) pairs_avx2<true>(t);
            else pairs<false, true>(seg_[t], seg_[t + 1]);
#pragma omp barrier
            gather(gdisk_[t], gdisk_[t + 1]);
            if (t == 0) gather(gdisk_[T], int(gather_start_.size()) - 1);
            d2max = std::max(d2max, integrate(lo_[t], lo_[t + 1]));
        }
    }
    if (!vector) live_for_ = 0;
    max_disp2_ = d2max;
    for (Wall& W : walls_) W.pos = W.pos + (W.axis == 0 ? W.vx : W.vy) * dyn_.dt;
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
    for (std::size_t p = 0; p < key_.size(); ++p) {
        if (!(flag_[p] & kReal) || !force_[p].active) continue;
        const ContactState& c = state_[p];
        const ContactGeometry& g = geom_[p];
        e += normal_energy(c.kn, g.pen) + tangential_energy(c.ks, {c.fsx, c.fsy}) + rolling_energy(pair_kr(p), g.bending);
    }
    return e;
}

}  // namespace rollpack
