// Python bindings of the native engine (module rollpack_native).
//
// Snapshots and checkpoints cross the boundary as dicts of numpy arrays: bodies(), contacts(),
// walls() for reading; get_state()/set_state() for the complete state, history included, that a
// checkpoint needs to resume bit for bit.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "engine.hpp"

namespace py = pybind11;
using namespace rollpack;

#ifndef ROLLPACK_NATIVE_VERSION
#define ROLLPACK_NATIVE_VERSION "0"
#endif

namespace {

template <class T>
py::array_t<T> arr(const std::vector<T>& v) {
    py::array_t<T> a(v.size());
    std::copy(v.begin(), v.end(), a.mutable_data());
    return a;
}

template <class T, class F>
py::array_t<T> column(const std::vector<std::size_t>& idx, F get) {
    py::array_t<T> a(idx.size());
    T* p = a.mutable_data();
    for (std::size_t k = 0; k < idx.size(); ++k) p[k] = get(idx[k]);
    return a;
}

template <class T, class F>
py::array_t<T> per_body(const Engine& e, F get) {
    py::array_t<T> a(e.body_.size());
    T* p = a.mutable_data();
    for (std::size_t k = 0; k < e.body_.size(); ++k) p[k] = get(e.body_[k]);
    return a;
}

template <class T>
std::vector<T> vec(py::handle h) {
    auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(h);
    if (!a) throw std::invalid_argument("expected a 1-D array");
    return std::vector<T>(a.data(), a.data() + a.size());
}

std::vector<double> vecd(py::dict d, const char* k) { return vec<double>(d[k]); }

py::dict contacts_of(const Engine& e, bool all_state) {
    std::vector<std::size_t> idx;
    for (std::size_t k = 0; k < e.key_.size(); ++k)
        if (e.flag_[k] & kReal) idx.push_back(k);
    const auto& K = e.key_;
    const auto& H = e.state_;
    const auto& F = e.force_;
    const auto& G = e.geom_;
    const int n = e.n_disks();
    py::dict d;
    // YADE's orientation: body 1 is the lower disk, or the wall of a wall contact
    d["id1"] = column<int64_t>(idx, [&](std::size_t k) { return int64_t(K[k].j >= n ? K[k].j : K[k].i); });
    d["id2"] = column<int64_t>(idx, [&](std::size_t k) { return int64_t(K[k].j >= n ? K[k].i : K[k].j); });
    d["is_wall"] = column<bool>(idx, [&](std::size_t k) { return K[k].j >= n; });
    d["cx"] = column<double>(idx, [&](std::size_t k) { return G[k].cx; });
    d["cy"] = column<double>(idx, [&](std::size_t k) { return G[k].cy; });
    d["nx"] = column<double>(idx, [&](std::size_t k) { return G[k].nx; });
    d["ny"] = column<double>(idx, [&](std::size_t k) { return G[k].ny; });
    d["overlap"] = column<double>(idx, [&](std::size_t k) { return G[k].pen; });
    d["normal_force_x"] = column<double>(idx, [&](std::size_t k) { return G[k].fn * G[k].nx; });
    d["normal_force_y"] = column<double>(idx, [&](std::size_t k) { return G[k].fn * G[k].ny; });
    d["shear_force_x"] = column<double>(idx, [&](std::size_t k) { return H[k].fsx; });
    d["shear_force_y"] = column<double>(idx, [&](std::size_t k) { return H[k].fsy; });
    d["theta_r"] = column<double>(idx, [&](std::size_t k) { return G[k].bending; });
    d["moment"] = column<double>(idx, [&](std::size_t k) { return F[k].mz; });
    d["kr"] = column<double>(idx, [&](std::size_t k) { return e.pair_kr(k); });
    d["kn"] = column<double>(idx, [&](std::size_t k) { return H[k].kn; });
    d["ks"] = column<double>(idx, [&](std::size_t k) { return H[k].ks; });
    d["active"] = column<bool>(idx, [&](std::size_t k) { return F[k].active; });
    // each contact's elastic energy [J]: normal, tangential and rolling springs
    d["elastic_energy"] = column<double>(idx, [&](std::size_t k) {
        return normal_energy(H[k].kn, G[k].pen) + tangential_energy(H[k].ks, {H[k].fsx, H[k].fsy}) +
               rolling_energy(e.pair_kr(k), G[k].bending);
    });
    if (all_state) {
        d["i"] = column<int64_t>(idx, [&](std::size_t k) { return int64_t(K[k].i); });
        d["j"] = column<int64_t>(idx, [&](std::size_t k) { return int64_t(K[k].j); });
        d["iter_made_real"] = column<int64_t>(idx, [&](std::size_t k) { return e.made_real_[k]; });
        d["tan_phi"] = column<double>(idx, [&](std::size_t k) { return e.pair_tan_phi(k); });
        d["nox"] = column<double>(idx, [&](std::size_t k) { return H[k].nox; });
        d["noy"] = column<double>(idx, [&](std::size_t k) { return H[k].noy; });
        d["q10w"] = column<double>(idx, [&](std::size_t k) { return H[k].q10w; });
        d["q10z"] = column<double>(idx, [&](std::size_t k) { return H[k].q10z; });
        d["q20w"] = column<double>(idx, [&](std::size_t k) { return H[k].q20w; });
        d["q20z"] = column<double>(idx, [&](std::size_t k) { return H[k].q20z; });
        d["fn"] = column<double>(idx, [&](std::size_t k) { return G[k].fn; });
        d["fx"] = column<double>(idx, [&](std::size_t k) { return F[k].fx; });
        d["fy"] = column<double>(idx, [&](std::size_t k) { return F[k].fy; });
        d["t1"] = column<double>(idx, [&](std::size_t k) { return F[k].t1; });
        d["t2"] = column<double>(idx, [&](std::size_t k) { return F[k].t2; });
    }
    return d;
}

template <class T, class F>
py::array_t<T> per_disk(const Engine& e, F get) {
    py::array_t<T> a(e.body_.size());
    T* p = a.mutable_data();
    for (int k = 0; k < e.n_disks(); ++k) p[k] = get(k);
    return a;
}

py::dict bodies_of(const Engine& e) {
    py::dict d;
    d["x"] = per_body<double>(e, [](const Body& b) { return b.x; });
    d["y"] = per_body<double>(e, [](const Body& b) { return b.y; });
    d["vx"] = per_body<double>(e, [](const Body& b) { return b.vx; });
    d["vy"] = per_body<double>(e, [](const Body& b) { return b.vy; });
    const bool angle = e.rotation() == Rotation::Angle;
    d["qw"] = per_disk<double>(e, [&](int k) { return angle ? std::cos(0.5 * e.disk_theta(k)) : e.disk_qw(k); });
    d["qz"] = per_disk<double>(e, [&](int k) { return angle ? std::sin(0.5 * e.disk_theta(k)) : e.disk_qz(k); });
    d["theta"] = per_disk<double>(e, [&](int k) { return e.disk_theta(k); });
    d["omega"] = per_body<double>(e, [](const Body& b) { return b.w; });
    d["radius"] = per_body<double>(e, [](const Body& b) { return b.r; });
    d["mass"] = arr(e.m_); d["inertia"] = arr(e.inertia_);
    d["fx"] = per_disk<double>(e, [&](int k) { return e.load_[k].fx; });
    d["fy"] = per_disk<double>(e, [&](int k) { return e.load_[k].fy; });
    d["torque"] = per_disk<double>(e, [&](int k) { return e.load_[k].t; });
    d["blocked"] = arr(e.blocked_);
    return d;
}

py::dict walls_of(const Engine& e) {
    std::vector<int64_t> axis;
    std::vector<double> pos, vx, vy, fx, fy, t;
    std::vector<bool> active;
    for (const Wall& w : e.walls_) {
        axis.push_back(w.axis); pos.push_back(w.pos); vx.push_back(w.vx); vy.push_back(w.vy);
        fx.push_back(w.fx); fy.push_back(w.fy); t.push_back(w.t); active.push_back(w.active);
    }
    py::dict d;
    d["axis"] = arr(axis); d["position"] = arr(pos); d["vx"] = arr(vx); d["vy"] = arr(vy);
    d["fx"] = arr(fx); d["fy"] = arr(fy); d["torque"] = arr(t);
    py::array_t<bool> a(active.size());
    for (std::size_t k = 0; k < active.size(); ++k) a.mutable_data()[k] = active[k];
    d["active"] = a;
    return d;
}

py::dict state_of(const Engine& e) {
    py::dict d;
    d["bodies"] = bodies_of(e);
    d["walls"] = walls_of(e);
    d["contacts"] = contacts_of(e, true);
    py::dict s;
    s["iter"] = e.iter_; s["time"] = e.time_;
    py::list servos;
    for (const Servo& v : e.servos_) {
        py::dict sv;
        sv["wall"] = v.wall; sv["outward"] = v.outward; sv["period"] = v.period; sv["iter0"] = v.iter0;
        sv["force"] = v.force; sv["speed"] = v.speed;
        servos.append(sv);
    }
    s["servos"] = servos;
    s["damp_gravity"] = e.dynamics().damp_gravity;
    s["gravity"] = e.dynamics().gravity;
    s["gravity_x"] = e.dynamics().gravity_x;
    d["scalars"] = s;
    return d;
}

void set_state(Engine& e, py::dict d) {
    py::dict b = d["bodies"];
    auto x = vecd(b, "x"), y = vecd(b, "y"), vx = vecd(b, "vx"), vy = vecd(b, "vy"), qw = vecd(b, "qw"),
         qz = vecd(b, "qz"), w = vecd(b, "omega"), r = vecd(b, "radius"), th = vecd(b, "theta");
    auto m = vecd(b, "mass"), inertia = vecd(b, "inertia");
    auto fx_b = vecd(b, "fx"), fy_b = vecd(b, "fy"), t_b = vecd(b, "torque");
    auto blocked = vec<uint8_t>(b["blocked"]);
    const std::size_t n = x.size();
    for (auto* v : {&y, &vx, &vy, &qw, &qz, &w, &r, &th, &m, &inertia, &fx_b, &fy_b, &t_b})
        if (v->size() != n) throw std::invalid_argument("checkpoint: body arrays differ in length");
    if (blocked.size() != n) throw std::invalid_argument("checkpoint: body arrays differ in length");
    e.m_ = m; e.inertia_ = inertia; e.blocked_ = blocked;
    const bool quaternion = e.rotation() == Rotation::Quaternion;
    e.body_.assign(n, Body{});
    e.idle_.assign(n, IdleOrientation{});
    e.load_.assign(n, Load{});
    for (std::size_t k = 0; k < n; ++k) {
        Body& B = e.body_[k];
        B.x = x[k]; B.y = y[k]; B.vx = vx[k]; B.vy = vy[k]; B.w = w[k]; B.r = r[k];
        if (quaternion) { B.o0 = qw[k]; B.o1 = qz[k]; e.idle_[k].theta = th[k]; }
        else { B.o0 = th[k]; B.o1 = 0.0; e.idle_[k].qw = qw[k]; e.idle_[k].qz = qz[k]; }
        e.load_[k] = Load{fx_b[k], fy_b[k], t_b[k]};
    }
    py::dict wd = d["walls"];
    auto ax = vec<int64_t>(wd["axis"]);
    auto pos = vecd(wd, "position"), wvx = vecd(wd, "vx"), wvy = vecd(wd, "vy"), fx = vecd(wd, "fx"),
         fy = vecd(wd, "fy"), t = vecd(wd, "torque");
    // checkpoints from before walls could be removed have no "active": every wall is
    std::vector<bool> act_w(ax.size(), true);
    if (wd.contains("active")) {
        auto a = vec<bool>(wd["active"]);
        if (a.size() != ax.size()) throw std::invalid_argument("checkpoint: wall arrays differ in length");
        act_w.assign(a.begin(), a.end());
    }
    e.walls_.clear();
    for (std::size_t k = 0; k < ax.size(); ++k) {
        Wall W;
        W.axis = int(ax[k]); W.pos = pos[k]; W.vx = wvx[k]; W.vy = wvy[k]; W.fx = fx[k]; W.fy = fy[k]; W.t = t[k];
        W.active = act_w[k];
        e.walls_.push_back(W);
    }
    py::dict c = d["contacts"];
    auto ci = vec<int64_t>(c["i"]), cj = vec<int64_t>(c["j"]), im = vec<int64_t>(c["iter_made_real"]);
    auto act = vec<bool>(c["active"]);
    std::vector<std::vector<double>> cols;
    for (const char* k : {"kn", "ks", "tan_phi", "kr", "shear_force_x", "shear_force_y", "nox", "noy", "q10w", "q10z",
                          "q20w", "q20z", "overlap", "nx", "ny", "cx", "cy", "fn", "theta_r", "fx", "fy", "t1", "t2",
                          "moment"})
        cols.push_back(vecd(c, k));
    e.key_.clear(); e.flag_.clear(); e.state_.clear(); e.made_real_.clear();
    e.force_.clear(); e.geom_.clear();
    for (std::size_t k = 0; k < ci.size(); ++k) {
        ContactState H;
        ContactForce F;
        ContactGeometry G;
        double tan_phi = 0, kr = 0;
        F.active = act[k];
        int q = 0;
        for (double* f : {&H.kn, &H.ks, &tan_phi, &kr, &H.fsx, &H.fsy, &H.nox, &H.noy, &H.q10w, &H.q10z, &H.q20w,
                          &H.q20z, &G.pen, &G.nx, &G.ny, &G.cx, &G.cy, &G.fn, &G.bending, &F.fx, &F.fy, &F.t1, &F.t2,
                          &F.mz})
            *f = cols[q++][k];
        e.key_.push_back(PairKey{int32_t(ci[k]), int32_t(cj[k])});
        e.flag_.push_back(kReal);
        e.state_.push_back(H);
        e.made_real_.push_back(im[k]);
        e.force_.push_back(F);
        e.geom_.push_back(G);
        // the engine derives these from the model and the radii: a checkpoint that disagrees
        // was written with another law and cannot resume this one
        const std::size_t p = e.key_.size() - 1;
        if (e.key_[p].i < 0 || e.key_[p].i >= int(n) || e.key_[p].j <= e.key_[p].i ||
            e.key_[p].j >= int(n) + int(e.walls_.size()))
            throw std::invalid_argument("checkpoint: a contact names a body that does not exist");
        if (tan_phi != e.pair_tan_phi(p) || kr != e.pair_kr(p))
            throw std::invalid_argument("checkpoint: a contact's tan_phi or kr is not the model's (another law?)");
    }
    py::dict s = d["scalars"];
    e.iter_ = s["iter"].cast<int64_t>();
    e.time_ = s["time"].cast<double>();
    e.servos_.clear();
    if (s.contains("servos")) {
        for (py::handle h : s["servos"]) {
            py::dict sv = py::reinterpret_borrow<py::dict>(h);
            Servo v;
            v.wall = sv["wall"].cast<int>(); v.outward = sv["outward"].cast<int>(); v.period = sv["period"].cast<int>();
            v.iter0 = sv["iter0"].cast<int64_t>(); v.force = sv["force"].cast<double>(); v.speed = sv["speed"].cast<double>();
            e.servos_.push_back(v);
        }
    } else if (s["servo_on"].cast<bool>()) {  // a checkpoint from when only the top wall had a servo
        Servo v;
        v.wall = s["servo_wall"].cast<int>(); v.outward = 1; v.period = s["servo_period"].cast<int>();
        v.iter0 = s["servo_iter0"].cast<int64_t>(); v.force = s["servo_force"].cast<double>();
        v.speed = s["servo_speed"].cast<double>();
        e.servos_.push_back(v);
    }
    e.set_damp_gravity(s["damp_gravity"].cast<bool>());
    // checkpoints from before tilted gravity have no gravity_x: it was zero
    if (s.contains("gravity"))
        e.set_gravity(s["gravity"].cast<double>(), s.contains("gravity_x") ? s["gravity_x"].cast<double>() : 0.0);
    e.invalidate();
}

}  // namespace

PYBIND11_MODULE(rollpack_native, m) {
    m.doc() = "rollpack's native 2-D disk engine (C++17): the study's contact law, YADE's step arithmetic";
    m.attr("__version__") = ROLLPACK_NATIVE_VERSION;
#ifdef _OPENMP
    m.attr("openmp") = true;
#else
    m.attr("openmp") = false;
#endif

    py::class_<Engine>(m, "Engine")
        .def(py::init([](double kn, double ks, double mu, double b, double dt, double gravity, double damping,
                         bool damp_gravity, double skin, const std::string& rotation) {
                 if (rotation != "quaternion" && rotation != "angle")
                     throw std::invalid_argument("rotation must be 'quaternion' or 'angle'");
                 return new Engine(ContactModel{kn, ks, mu, b}, Dynamics{dt, gravity, damping, damp_gravity}, skin,
                                   rotation == "angle" ? Rotation::Angle : Rotation::Quaternion);
             }),
             py::arg("kn"), py::arg("ks"), py::arg("mu"), py::arg("b"), py::arg("dt"), py::arg("gravity"),
             py::arg("damping"), py::arg("damp_gravity"), py::arg("skin"), py::arg("rotation") = "quaternion")
        .def("add_disks",
             [](Engine& e, py::handle x, py::handle y, py::handle r, py::handle m, py::handle i) {
                 e.add_disks(vec<double>(x), vec<double>(y), vec<double>(r), vec<double>(m), vec<double>(i));
             })
        .def("add_wall", &Engine::add_wall, py::arg("axis"), py::arg("position"))
        .def("set_disk", &Engine::set_disk)
        .def("fix_disk", &Engine::fix_disk)
        .def("set_blocked", &Engine::set_blocked, py::arg("id"), py::arg("on"))
        .def("set_wall_velocity", &Engine::set_wall_velocity)
        .def("set_wall_position", &Engine::set_wall_position, py::arg("wall_id"), py::arg("position"))
        .def("remove_wall", &Engine::remove_wall, py::arg("wall_id"))
        .def("set_damp_gravity", &Engine::set_damp_gravity)
        .def("set_gravity", &Engine::set_gravity, py::arg("gravity"), py::arg("gravity_x") = 0.0)
        .def_property_readonly("gravity", [](const Engine& e) { return e.dynamics().gravity; })
        .def_property_readonly("gravity_x", [](const Engine& e) { return e.dynamics().gravity_x; })
        .def("start_servo", &Engine::start_servo, py::arg("wall_id"), py::arg("force"), py::arg("speed"),
             py::arg("period"), py::arg("outward") = 1)
        .def("stop_servo", &Engine::stop_servo, py::arg("wall_id"))
        .def("set_threads", &Engine::set_threads)
        .def_property("simd", &Engine::simd, &Engine::set_simd,
                      "the pair pass four pairs at a time (AVX2, angle rotation only); the same bits either way")
        .def_property_readonly_static("cpu_has_avx2", [](py::object) { return Engine::cpu_has_avx2(); })
        .def("run", &Engine::run, py::call_guard<py::gil_scoped_release>())
        .def_property_readonly("iter", &Engine::iter)
        .def_property_readonly("time", &Engine::time)
        .def_property_readonly("n_disks", &Engine::n_disks)
        .def_property_readonly("n_walls", &Engine::n_walls)
        .def_property_readonly("rebuilds", &Engine::rebuilds)
        .def_property_readonly("n_candidates", &Engine::n_candidates)
        .def_property_readonly("rotation", [](const Engine& e) {
            return std::string(e.rotation() == Rotation::Angle ? "angle" : "quaternion");
        })
        .def_property_readonly("damp_gravity", [](const Engine& e) { return e.dynamics().damp_gravity; })
        .def("elastic_energy", &Engine::elastic_energy)
        .def("bodies", &bodies_of)
        .def("walls", &walls_of)
        .def("contacts", [](const Engine& e) { return contacts_of(e, false); })
        .def("get_state", &state_of)
        .def("set_state", &set_state);
}
