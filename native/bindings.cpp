// Python bindings of the native engine (module rollpack_native).
//
// Snapshots and checkpoints cross the boundary as dicts of numpy arrays: bodies(), contacts(),
// walls() for reading; get_state()/set_state() for the complete state, history included, that a
// checkpoint needs to resume bit for bit. The kernels are exposed one by one for unit tests.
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
py::array_t<T> column(const std::vector<Contact>& cs, const std::vector<std::size_t>& idx, F get) {
    py::array_t<T> a(idx.size());
    T* p = a.mutable_data();
    for (std::size_t k = 0; k < idx.size(); ++k) p[k] = get(cs[idx[k]]);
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
    for (std::size_t k = 0; k < e.contacts_.size(); ++k)
        if (e.contacts_[k].real) idx.push_back(k);
    const auto& cs = e.contacts_;
    const int n = e.n_disks();
    py::dict d;
    // YADE's orientation: body 1 is the lower disk, or the wall of a wall contact
    d["id1"] = column<int64_t>(cs, idx, [n](const Contact& c) { return int64_t(c.j >= n ? c.j : c.i); });
    d["id2"] = column<int64_t>(cs, idx, [n](const Contact& c) { return int64_t(c.j >= n ? c.i : c.j); });
    d["is_wall"] = column<bool>(cs, idx, [n](const Contact& c) { return c.j >= n; });
    d["cx"] = column<double>(cs, idx, [](const Contact& c) { return c.cx; });
    d["cy"] = column<double>(cs, idx, [](const Contact& c) { return c.cy; });
    d["nx"] = column<double>(cs, idx, [](const Contact& c) { return c.nx; });
    d["ny"] = column<double>(cs, idx, [](const Contact& c) { return c.ny; });
    d["overlap"] = column<double>(cs, idx, [](const Contact& c) { return c.pen; });
    d["normal_force_x"] = column<double>(cs, idx, [](const Contact& c) { return c.fn * c.nx; });
    d["normal_force_y"] = column<double>(cs, idx, [](const Contact& c) { return c.fn * c.ny; });
    d["shear_force_x"] = column<double>(cs, idx, [](const Contact& c) { return c.fsx; });
    d["shear_force_y"] = column<double>(cs, idx, [](const Contact& c) { return c.fsy; });
    d["theta_r"] = column<double>(cs, idx, [](const Contact& c) { return c.bending; });
    d["moment"] = column<double>(cs, idx, [](const Contact& c) { return c.mz; });
    d["kr"] = column<double>(cs, idx, [](const Contact& c) { return c.kr; });
    d["kn"] = column<double>(cs, idx, [](const Contact& c) { return c.kn; });
    d["ks"] = column<double>(cs, idx, [](const Contact& c) { return c.ks; });
    d["active"] = column<bool>(cs, idx, [](const Contact& c) { return c.active; });
    if (all_state) {
        d["i"] = column<int64_t>(cs, idx, [](const Contact& c) { return int64_t(c.i); });
        d["j"] = column<int64_t>(cs, idx, [](const Contact& c) { return int64_t(c.j); });
        d["iter_made_real"] = column<int64_t>(cs, idx, [](const Contact& c) { return c.iter_made_real; });
        d["tan_phi"] = column<double>(cs, idx, [](const Contact& c) { return c.tan_phi; });
        d["nox"] = column<double>(cs, idx, [](const Contact& c) { return c.nox; });
        d["noy"] = column<double>(cs, idx, [](const Contact& c) { return c.noy; });
        d["q10w"] = column<double>(cs, idx, [](const Contact& c) { return c.q10w; });
        d["q10z"] = column<double>(cs, idx, [](const Contact& c) { return c.q10z; });
        d["q20w"] = column<double>(cs, idx, [](const Contact& c) { return c.q20w; });
        d["q20z"] = column<double>(cs, idx, [](const Contact& c) { return c.q20z; });
        d["fn"] = column<double>(cs, idx, [](const Contact& c) { return c.fn; });
        d["fx"] = column<double>(cs, idx, [](const Contact& c) { return c.fx; });
        d["fy"] = column<double>(cs, idx, [](const Contact& c) { return c.fy; });
        d["t1"] = column<double>(cs, idx, [](const Contact& c) { return c.t1; });
        d["t2"] = column<double>(cs, idx, [](const Contact& c) { return c.t2; });
    }
    return d;
}

py::dict bodies_of(const Engine& e) {
    py::dict d;
    d["x"] = arr(e.x_); d["y"] = arr(e.y_); d["vx"] = arr(e.vx_); d["vy"] = arr(e.vy_);
    d["qw"] = arr(e.qw_); d["qz"] = arr(e.qz_); d["omega"] = arr(e.w_);
    d["radius"] = arr(e.r_); d["mass"] = arr(e.m_); d["inertia"] = arr(e.inertia_);
    d["fx"] = arr(e.fx_); d["fy"] = arr(e.fy_); d["torque"] = arr(e.t_);
    d["blocked"] = arr(e.blocked_);
    return d;
}

py::dict walls_of(const Engine& e) {
    std::vector<int64_t> axis;
    std::vector<double> pos, vx, vy, fx, fy, t;
    for (const Wall& w : e.walls_) {
        axis.push_back(w.axis); pos.push_back(w.pos); vx.push_back(w.vx); vy.push_back(w.vy);
        fx.push_back(w.fx); fy.push_back(w.fy); t.push_back(w.t);
    }
    py::dict d;
    d["axis"] = arr(axis); d["position"] = arr(pos); d["vx"] = arr(vx); d["vy"] = arr(vy);
    d["fx"] = arr(fx); d["fy"] = arr(fy); d["torque"] = arr(t);
    return d;
}

py::dict state_of(const Engine& e) {
    py::dict d;
    d["bodies"] = bodies_of(e);
    d["walls"] = walls_of(e);
    d["contacts"] = contacts_of(e, true);
    py::dict s;
    s["iter"] = e.iter_; s["time"] = e.time_;
    s["servo_on"] = e.servo_on_; s["servo_wall"] = e.servo_wall_; s["servo_period"] = e.servo_period_;
    s["servo_iter0"] = e.servo_iter0_; s["servo_force"] = e.servo_force_; s["servo_speed"] = e.servo_speed_;
    s["damp_gravity"] = e.dynamics().damp_gravity;
    d["scalars"] = s;
    return d;
}

void set_state(Engine& e, py::dict d) {
    py::dict b = d["bodies"];
    e.x_ = vecd(b, "x"); e.y_ = vecd(b, "y"); e.vx_ = vecd(b, "vx"); e.vy_ = vecd(b, "vy");
    e.qw_ = vecd(b, "qw"); e.qz_ = vecd(b, "qz"); e.w_ = vecd(b, "omega");
    e.r_ = vecd(b, "radius"); e.m_ = vecd(b, "mass"); e.inertia_ = vecd(b, "inertia");
    e.fx_ = vecd(b, "fx"); e.fy_ = vecd(b, "fy"); e.t_ = vecd(b, "torque");
    e.blocked_ = vec<uint8_t>(b["blocked"]);
    const std::size_t n = e.x_.size();
    for (auto* v : {&e.y_, &e.vx_, &e.vy_, &e.qw_, &e.qz_, &e.w_, &e.r_, &e.m_, &e.inertia_, &e.fx_, &e.fy_, &e.t_})
        if (v->size() != n) throw std::invalid_argument("checkpoint: body arrays differ in length");
    if (e.blocked_.size() != n) throw std::invalid_argument("checkpoint: body arrays differ in length");
    py::dict w = d["walls"];
    auto ax = vec<int64_t>(w["axis"]);
    auto pos = vecd(w, "position"), vx = vecd(w, "vx"), vy = vecd(w, "vy"), fx = vecd(w, "fx"), fy = vecd(w, "fy"),
         t = vecd(w, "torque");
    e.walls_.clear();
    for (std::size_t k = 0; k < ax.size(); ++k) {
        Wall W;
        W.axis = int(ax[k]); W.pos = pos[k]; W.vx = vx[k]; W.vy = vy[k]; W.fx = fx[k]; W.fy = fy[k]; W.t = t[k];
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
    e.contacts_.clear();
    for (std::size_t k = 0; k < ci.size(); ++k) {
        Contact C;
        C.i = int32_t(ci[k]); C.j = int32_t(cj[k]); C.real = true; C.active = act[k]; C.iter_made_real = im[k];
        int q = 0;
        for (double* f : {&C.kn, &C.ks, &C.tan_phi, &C.kr, &C.fsx, &C.fsy, &C.nox, &C.noy, &C.q10w, &C.q10z, &C.q20w,
                          &C.q20z, &C.pen, &C.nx, &C.ny, &C.cx, &C.cy, &C.fn, &C.bending, &C.fx, &C.fy, &C.t1, &C.t2,
                          &C.mz})
            *f = cols[q++][k];
        e.contacts_.push_back(C);
    }
    py::dict s = d["scalars"];
    e.iter_ = s["iter"].cast<int64_t>();
    e.time_ = s["time"].cast<double>();
    e.servo_on_ = s["servo_on"].cast<bool>();
    e.servo_wall_ = s["servo_wall"].cast<int>();
    e.servo_period_ = s["servo_period"].cast<int>();
    e.servo_iter0_ = s["servo_iter0"].cast<int64_t>();
    e.servo_force_ = s["servo_force"].cast<double>();
    e.servo_speed_ = s["servo_speed"].cast<double>();
    e.set_damp_gravity(s["damp_gravity"].cast<bool>());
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
                         bool damp_gravity, double skin) {
                 return new Engine(ContactModel{kn, ks, mu, b}, Dynamics{dt, gravity, damping, damp_gravity}, skin);
             }),
             py::arg("kn"), py::arg("ks"), py::arg("mu"), py::arg("b"), py::arg("dt"), py::arg("gravity"),
             py::arg("damping"), py::arg("damp_gravity"), py::arg("skin"))
        .def("add_disks",
             [](Engine& e, py::handle x, py::handle y, py::handle r, py::handle m, py::handle i) {
                 e.add_disks(vec<double>(x), vec<double>(y), vec<double>(r), vec<double>(m), vec<double>(i));
             })
        .def("add_wall", &Engine::add_wall, py::arg("axis"), py::arg("position"))
        .def("set_disk", &Engine::set_disk)
        .def("set_blocked", &Engine::set_blocked)
        .def("set_wall_velocity", &Engine::set_wall_velocity)
        .def("set_damp_gravity", &Engine::set_damp_gravity)
        .def("start_servo", &Engine::start_servo)
        .def("set_threads", &Engine::set_threads)
        .def("run", &Engine::run, py::call_guard<py::gil_scoped_release>())
        .def_property_readonly("iter", &Engine::iter)
        .def_property_readonly("time", &Engine::time)
        .def_property_readonly("n_disks", &Engine::n_disks)
        .def_property_readonly("n_walls", &Engine::n_walls)
        .def_property_readonly("rebuilds", &Engine::rebuilds)
        .def_property_readonly("n_candidates", &Engine::n_candidates)
        .def_property_readonly("damp_gravity", [](const Engine& e) { return e.dynamics().damp_gravity; })
        .def("elastic_energy", &Engine::elastic_energy)
        .def("bodies", &bodies_of)
        .def("walls", &walls_of)
        .def("contacts", [](const Engine& e) { return contacts_of(e, false); })
        .def("get_state", &state_of)
        .def("set_state", &set_state);

    // the stateless kernels, one by one
    m.def("pair_stiffness", [](double kn, double ks, double r1, double r2) {
        auto k = pair_stiffness(kn, ks, r1, r2);
        return py::make_tuple(k.kn, k.ks);
    });
    m.def("rolling_stiffness", &rolling_stiffness);
    m.def("normal_force", &normal_force);
    m.def("tangential_update", [](double fsx, double fsy, double ks, double dx, double dy, double fn, double tan_phi) {
        Vec2 f = tangential_update({fsx, fsy}, ks, {dx, dy}, fn, tan_phi);
        return py::make_tuple(f.x, f.y);
    });
    m.def("rotate_shear", [](double fsx, double fsy, double o) {
        Vec2 f = rotate_shear({fsx, fsy}, o);
        return py::make_tuple(f.x, f.y);
    });
    m.def("relative_rotation", &relative_rotation);
    m.def("rolling_moment", &rolling_moment);
    m.def("damped", &damped);
    m.def("velocity_update", &velocity_update);
}
