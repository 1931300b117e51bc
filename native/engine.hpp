// rollpack native engine: 2-D disks between axis-aligned walls with the study's contact law.
//
// One step is the arithmetic of YADE 2023.02a's step for rollpack's setup, as set out in
// docs/manual/engines/yade-step.md: reset forces; visit every candidate pair in (min id, max id)
// order (geometry, stiffness at creation, law); integrate (leapfrog with Cundall's local
// damping, gravity damped or spared); move kinematic walls; run the wall servos. Forces are
// summed per body in the same (min id, max id) order YADE uses with loopOnSortedInteractions,
// whatever the thread count, so results do not depend on threads and can match YADE bit for bit.
// The pair visit and the sums are one pass (each force goes to its bodies as soon as it is
// known), and each pair's force and geometry are kept only in the last step of a run() call,
// the only step a snapshot or checkpoint can follow. On T threads the step is one parallel
// region: each thread visits the candidates of its own range of disk ids and sums its own
// disks at once; the few disks that a candidate of another range touches (and the walls) are
// summed after one barrier from the stored forces of their pairs, in the same order (route()).
//
// Memory layout: the scalar pass reads, for every candidate, an 8-byte key and a flag byte; the
// 80-byte contact state only for pairs that touch; and the two 64-byte bodies. The vector pass
// (below) reads the states of the contacts only, and the keys of the other candidates.
//
// Where the CPU has AVX2 (chosen at run time, so the build needs no -march), angle rotation's
// steps that keep no geometry visit the real contacts four at a time in the four lanes of
// 256-bit registers, and integrate four disks at a time (pairs_avx2, integrate_avx2). Each
// thread keeps two lists from step to step, its contacts and its other candidates (live and
// idle, both ascending). A scalar scan of the idle list first finds the few candidates that
// become contacts in the step; they are merged into the contacts in ascending pair index, and a
// candidate that is neither adds nothing to any body, so every body's sum keeps its order. Each
// lane does the scalar code's operations in its order, without multiply-adds, and the forces are
// summed lane by lane in ascending pair index, so the result is the scalar pass's to the bit
// (tests/test_native_simd.py); the rare pairs and disks that are not the common case (a contact
// forming or ending, a wall pair, a blocked disk) take the scalar code in their turn. The pass
// asks for the bodies and states of the contacts two groups ahead (a group of four is longer
// than the core's reorder window, which would otherwise wait on each group's own loads), and
// moves records into lanes with 128-bit loads, inserts and unpacks, not lane-crossing permutes.
//
// Bodies: disks have ids 0..n_disks-1 (added once), walls follow in the order they are added.
// Units: SI. Angles of disks are held as unit quaternions (w, z) about the z axis.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "kernels.hpp"

#if defined(__x86_64__) || defined(__i386__)
#define ROLLPACK_X86 1
#else
#define ROLLPACK_X86 0
#endif

namespace rollpack {

//! The contact model: linear springs, Coulomb friction, elastic rolling resistance; walls use
//! the same springs, no friction, no moment.
struct ContactModel {
    double kn = 4.0e7;  //!< normal spring [N/m]
    double ks = 1.0e7;  //!< tangential spring [N/m]
    double mu = 0.36;   //!< Coulomb friction between disks [-]
    double b = 0.0;     //!< rolling coefficient: kr = kn*(b*d_min)^2 [-]
};

//! The dynamics: time step, gravity (along -y, and a component along +x for a tilted box),
//! local damping and whether it acts on gravity.
struct Dynamics {
    double dt = 5e-7;           //!< [s]
    double gravity = 9.81;      //!< [m/s^2], along -y
    double damping = 0.2;       //!< local damping coefficient [-]
    bool damp_gravity = false;  //!< true: damping acts on the whole force; false: spares gravity
    double gravity_x = 0.0;     //!< [m/s^2], along +x: a box tilted by t has g*sin(t) here, g*cos(t) in gravity
};

//! The hot state of a disk, one cache line: what a pair reads of each of its two disks, and
//! what the integrator updates. Only the orientation form the engine steps is here (see Rotation).
struct alignas(64) Body {
    double x = 0, y = 0;     //!< centre [m]
    double vx = 0, vy = 0;   //!< velocity at the half step [m/s]
    double w = 0;            //!< angular velocity at the half step [rad/s]
    double r = 0;            //!< radius [m]
    //! orientation in the form the engine steps: quaternion rotation (o0, o1) = (qw, qz), the
    //! unit quaternion about z; angle rotation o0 = the accumulated angle [rad], o1 unused (0)
    double o0 = 1, o1 = 0;
};

//! The orientation form a disk is not stepped in, as last set (set_disk, a checkpoint): never
//! read by a step, kept so that snapshots and checkpoints carry what they always carried.
struct IdleOrientation {
    double qw = 1, qz = 0;  //!< quaternion (angle rotation: as set, not advanced)
    double theta = 0;       //!< angle [rad] (quaternion rotation: as set, not advanced)
};

//! What the contacts push a disk with in the last step: force [N] and torque [N*m].
struct Load {
    double fx = 0, fy = 0, t = 0;
};

//! How orientations and relative rotations are computed. Quaternion: YADE's arithmetic, one
//! rotation quaternion per step per disk and theta_r from the angle-axis form of the relative
//! rotation (bit for bit YADE). Angle: the same leapfrog on the angle itself, theta += omega*dt,
//! and theta_r = (theta1 - theta1_0) - (theta2 - theta2_0), wrapped to [-pi, pi] as YADE wraps
//! it: the same discretisation with other roundoff, and no sin, cos, atan2 or sqrt in it.
enum class Rotation { Quaternion, Angle };

//! One candidate pair: the hot loop reads this for every candidate, and the contact's state
//! only when the pair is real or touches. For a disk-disk pair i < j are the two disks (YADE's
//! body 1, body 2); for a wall pair i is the disk and j the wall's id, and YADE's body 1 is the
//! wall (the normal points from the wall to the disk).
struct PairKey {
    int32_t i = 0, j = 0;
};

//! Bits of a candidate's flag byte.
enum PairFlag : uint8_t {
    kReal = 1,     //!< the pair has touched and not separated since (it has a contact state)
    kGatherI = 2,  //!< more than one thread: body i sums this pair's force in the gather, not at once
    kGatherJ = 4,  //!< the same for body j (a disk on another thread's range's edge, or a wall)
};

//! The history of a real contact, read and written every step. What is constant per pair
//! type (tan(phi): tan_phi of the model for disk pairs, 0 for walls) or a function of the radii
//! alone (kr = kn*(b*d_min)^2) is not stored: Engine::pair_tan_phi and Engine::pair_kr give it.
struct ContactState {
    double fsx = 0, fsy = 0;                        //!< shear spring force [N]
    double nox = 0, noy = 0;                        //!< normal at the previous step
    //! orientations at creation (rolling reference): quaternions (w, z), or in angle
    //! rotation the two angles in q10z and q20z
    double q10w = 1, q10z = 0, q20w = 1, q20z = 0;
    double kn = 0, ks = 0;                          //!< springs fixed at creation [N/m]
};

//! What a pair contributes to its two bodies in the last step of the last run() (read by the
//! snapshots, and by the gather of bodies summed after the pair pass on more than one thread).
struct ContactForce {
    double fx = 0, fy = 0;  //!< force on body 1 [N]
    double t1 = 0, t2 = 0;  //!< torque terms of the force on body 1 and body 2 [N*m]
    double mz = 0;          //!< rolling moment: -mz on body 1, +mz on body 2 [N*m]
    bool active = false;    //!< carried force in the last step
};

//! The contact's geometry and normal force in the last step of the last run() (for snapshots only).
struct ContactGeometry {
    double pen = 0, nx = 0, ny = 0, cx = 0, cy = 0;  //!< overlap [m], normal, contact point [m]
    double fn = 0, bending = 0;                      //!< normal force [N], theta_r [rad]
};

struct Wall {
    int axis = 1;            //!< 0: normal along x, 1: along y
    double pos = 0;          //!< coordinate on the axis [m]
    double vx = 0, vy = 0;   //!< kinematic velocity [m/s]
    double fx = 0, fy = 0, t = 0;  //!< force and torque from the disks in the last step
    //! false once removed: it keeps its id (the later walls' ids must not shift) but has no
    //! candidate pairs and no contacts
    bool active = true;
};

//! A servo holding the force the disks push one wall with along its outward normal (the
//! side the disks are not on): every `period` steps the wall gets the velocity
//! outward*speed*clip((P - force)/force, -1, 1) along its axis, P = outward * (the wall's
//! force component on its axis). So it recedes when pushed harder than `force`, advances
//! when pushed less.
struct Servo {
    int wall = -1;         //!< body id of the wall
    int outward = 1;       //!< +1: the wall's outward normal is +axis (top, right); -1: -axis
    int period = 10;       //!< steps between velocity updates
    int64_t iter0 = 0;     //!< the step it started at (updates at iter0, iter0 + period, ...)
    double force = 0;      //!< target [N]
    double speed = 0;      //!< largest speed [m/s]
};

class Engine {
public:
    Engine(ContactModel model, Dynamics dyn, double skin, Rotation rotation = Rotation::Quaternion);

    // building
    void add_disks(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& r,
                   const std::vector<double>& mass, const std::vector<double>& inertia);
    int add_wall(int axis, double position);
    void set_disk(int id, double x, double y, double qw, double qz, double vx, double vy, double w);
    //! which degrees of freedom of disk `id` its forces do not move (the others integrate as usual)
    void fix_disk(int id, bool x, bool y, bool rot);
    //! on: every degree of freedom blocked and the velocities zero, so the disk never moves;
    //! off: free again (at rest)
    void set_blocked(int id, bool on);
    void set_wall_velocity(int wall_id, double vx, double vy);
    void set_wall_position(int wall_id, double position);
    void remove_wall(int wall_id);
    void set_damp_gravity(bool on) { dyn_.damp_gravity = on; }
    void set_gravity(double g, double gx = 0.0) { dyn_.gravity = g; dyn_.gravity_x = gx; }
    //! starts (or replaces) the servo of `wall_id`; outward = +1 or -1 (see Servo)
    void start_servo(int wall_id, double force, double speed, int period, int outward = 1);
    //! true if the wall had a servo; its velocity is left as the servo last set it
    bool stop_servo(int wall_id);
    void set_threads(int n);
    //! the pair pass four pairs at a time (AVX2, angle rotation): the same bits as the scalar
    //! pass, so this only chooses the speed. On by default where the CPU has AVX2; switching it
    //! on where it has not throws.
    void set_simd(bool on);
    bool simd() const { return simd_; }
    static bool cpu_has_avx2();

    // running
    void run(int64_t steps);

    // state
    int n_disks() const { return int(body_.size()); }
    int n_walls() const { return int(walls_.size()); }
    int64_t iter() const { return iter_; }
    double time() const { return time_; }
    const ContactModel& model() const { return model_; }
    const Dynamics& dynamics() const { return dyn_; }
    double skin() const { return skin_; }
    Rotation rotation() const { return rotation_; }
    int64_t rebuilds() const { return rebuilds_; }
    std::size_t n_candidates() const { return key_.size(); }
    double elastic_energy() const;
    //! a disk's orientation in both forms: the stepped one from its Body, the other as last set
    double disk_qw(int k) const { return rotation_ == Rotation::Quaternion ? body_[k].o0 : idle_[k].qw; }
    double disk_qz(int k) const { return rotation_ == Rotation::Quaternion ? body_[k].o1 : idle_[k].qz; }
    double disk_theta(int k) const { return rotation_ == Rotation::Angle ? body_[k].o0 : idle_[k].theta; }
    //! candidate p's friction coefficient tan(phi) [-] and rolling stiffness [N*m/rad]
    double pair_tan_phi(std::size_t p) const { return key_[p].j < n_disks() ? tan_phi_ : 0.0; }
    double pair_kr(std::size_t p) const {
        const PairKey k = key_[p];
        return k.j < n_disks() ? rolling_stiffness(model_.kn, model_.b, body_[k.i].r, body_[k.j].r) : 0.0;
    }

    // everything, for snapshots and checkpoints (public on purpose: the bindings copy it)
    std::vector<Body> body_;
    std::vector<IdleOrientation> idle_;
    std::vector<double> m_, inertia_;
    std::vector<Load> load_;
    std::vector<uint8_t> blocked_;  //!< bit 1: x, 2: y, 4: rotation
    std::vector<Wall> walls_;
    // candidate pairs, sorted by (i, j); the arrays run in parallel. state_, made_real_ mean
    // something only for real pairs, force_ and geom_ only for real pairs after a run() (its
    // last step writes them)
    std::vector<PairKey> key_;
    std::vector<uint8_t> flag_;          //!< PairFlag bits
    std::vector<ContactState> state_;
    std::vector<int64_t> made_real_;     //!< the step the contact formed in
    std::vector<ContactForce> force_;
    std::vector<ContactGeometry> geom_;
    int64_t iter_ = 0;
    double time_ = 0.0;
    std::vector<Servo> servos_;  //!< in the order started, at most one per wall

    //! After the state above was written from a checkpoint: drop derived data, rebuild on next step.
    void invalidate() { need_rebuild_ = true; live_for_ = 0; }

private:
    // record: keep each pair's force and geometry for snapshots; run() asks it of its last step only
    void step(bool record);
    template <bool Record, bool Routed> void pairs(std::size_t p0, std::size_t p1);
#if ROLLPACK_X86
    template <bool Routed> void pairs_avx2(int t);  //!< thread t's lists (lanes_[t])
    void make_live();
    double integrate_avx2(int lo, int hi);
    bool vector_pass() const { return simd_ && rotation_ == Rotation::Angle; }
#else
    template <bool Routed> void pairs_avx2(int) {}
    void make_live() {}
    bool vector_pass() const { return false; }
#endif
    template <bool Record, bool Routed>
    inline void one_pair(std::size_t p, ContactForce& f_scratch, ContactGeometry& g_scratch);
    void gather(int g0, int g1);
    void rebuild();
    void find_forming(const std::vector<int32_t>& idle, std::vector<int32_t>& forming) const;
    void route();
    bool must_rebuild() const;
    inline bool compute_disk_pair(std::size_t p, ContactForce& f, ContactGeometry& g);
    inline bool compute_wall_pair(std::size_t p, ContactForce& f, ContactGeometry& g);
    double integrate(int lo, int hi);  //!< returns the largest squared displacement since the rebuild
    inline double integrate_one(int k, double dt, double delta, double gx, double g, bool dg, bool have_ref);

    ContactModel model_;
    Dynamics dyn_;
    double skin_;
    Rotation rotation_;
    double tan_phi_;  //!< tan(atan(mu)), as YADE forms it from the friction angle
    int threads_ = 1;
    bool simd_ = false;  //!< the AVX2 pair pass (vector_pass()); on by default where the CPU has AVX2
    bool need_rebuild_ = true;
    int64_t rebuilds_ = 0;
    std::vector<double> xref_, yref_, wref_;
    double max_disp2_ = 0.0;  //!< largest squared displacement of a disk since the list was built

    // the rebuild's buffers, kept between rebuilds
    std::vector<int32_t> cell_head_, cell_next_;
    std::vector<std::vector<PairKey>> fresh_parts_;
    std::vector<PairKey> fresh_, key_next_;
    std::vector<uint8_t> flag_next_;
    std::vector<ContactState> state_next_;
    std::vector<int64_t> made_next_;

    // more than one thread (route()): thread t owns the disks [lo_[t], lo_[t+1]) and the
    // candidates [seg_[t], seg_[t+1]) (those whose i it owns). A disk is summed in the gather
    // when a candidate of another thread touches it (a disk j of a pair whose i another thread
    // owns), a wall always; each gathered body's candidates in ascending index, as
    // (index << 2) | (is YADE's body 2 << 1) | is a wall pair. Gathered disks are numbered by
    // id, so thread t gathers [gdisk_[t], gdisk_[t+1]); the walls come after them (thread 0).
    int routed_for_ = 0;  //!< the thread count route() last ran for; 0: not routed
    std::vector<int> lo_, gdisk_;
    std::vector<std::size_t> seg_;
    std::vector<int32_t> gather_body_, gather_id_, gather_start_;  //!< body -> gather index (-1: none), and back
    std::vector<int64_t> gather_list_;

    // the vector pass (pairs_avx2): thread t's real contacts (live) and its other candidates
    // (idle), each in ascending candidate index, as the last vector step left them; live_for_ is
    // the thread count they were listed for (0: list again, after a rebuild, a routing or a step
    // of the scalar pass)
    int live_for_ = 0;
    //! one thread's lists, on cache lines of their own: each push_back writes its vector's end,
    //! which another thread's lists must not share a line with
    struct alignas(64) LaneLists {
        std::vector<int32_t> live, next, forming, idle, idle_next, ended;
    };
    std::vector<LaneLists> lanes_;
};

}  // namespace rollpack
