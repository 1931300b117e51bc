// rollpack native engine: 2-D disks between axis-aligned walls with the study's contact law.
//
// One step is the arithmetic of YADE 2023.02a's step for rollpack's setup, as set out in
// docs/yade-disk-step.md: reset forces; visit every candidate pair in (min id, max id)
// order (geometry, stiffness at creation, law); integrate (leapfrog with Cundall's local
// damping, gravity damped or spared); move kinematic walls; run the wall servos. Forces are
// summed per body in the same (min id, max id) order YADE uses with loopOnSortedInteractions,
// whatever the thread count, so results do not depend on threads and can match YADE bit for bit.
// On one thread the pair visit and the sums are one pass (each force goes to its bodies as
// soon as it is known), and each pair's force and geometry are kept only in the last step of
// a run() call, the only step a snapshot or checkpoint can follow.
//
// Bodies: disks have ids 0..n_disks-1 (added once), walls follow in the order they are added.
// Units: SI. Angles of disks are held as unit quaternions (w, z) about the z axis.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "kernels.hpp"

namespace rollpack {

//! The contact model: linear springs, Coulomb friction, elastic rolling resistance; walls use
//! the same springs, no friction, no moment.
struct ContactModel {
    double kn = 4.0e7;  //!< normal spring [N/m]
    double ks = 1.0e7;  //!< tangential spring [N/m]
    double mu = 0.36;   //!< Coulomb friction between disks [-]
    double b = 0.0;     //!< rolling coefficient: kr = kn*(b*d_min)^2 [-]
};

//! The dynamics: time step, gravity along -y, local damping and whether it acts on gravity.
struct Dynamics {
    double dt = 5e-7;           //!< [s]
    double gravity = 9.81;      //!< [m/s^2], along -y
    double damping = 0.2;       //!< local damping coefficient [-]
    bool damp_gravity = false;  //!< true: damping acts on the whole force; false: spares gravity
};

//! The hot state of a disk, one cache line: what a pair reads of each of its two disks.
struct Body {
    double x = 0, y = 0;     //!< centre [m]
    double vx = 0, vy = 0;   //!< velocity at the half step [m/s]
    double w = 0;            //!< angular velocity at the half step [rad/s]
    double qw = 1, qz = 0;   //!< orientation: unit quaternion about z (quaternion rotation)
    double r = 0;            //!< radius [m]
    double theta = 0;        //!< orientation: accumulated angle [rad] (angle rotation)
};

//! How orientations and relative rotations are computed. Quaternion: YADE's arithmetic, one
//! rotation quaternion per step per disk and theta_r from the angle-axis form of the relative
//! rotation (bit for bit YADE). Angle: the same leapfrog on the angle itself, theta += omega*dt,
//! and theta_r = (theta1 - theta1_0) - (theta2 - theta2_0), wrapped to [-pi, pi] as YADE wraps
//! it: the same discretisation with other roundoff, and no sin, cos, atan2 or sqrt in it.
enum class Rotation { Quaternion, Angle };

//! One candidate pair and, when real, its contact history. For a disk-disk pair i < j are the
//! two disks (YADE's body 1, body 2); for a wall pair i is the disk and j the wall's id, and
//! YADE's body 1 is the wall (the normal points from the wall to the disk).
struct ContactHistory {
    int32_t i = 0, j = 0;
    int64_t iter_made_real = -1;
    double kn = 0, ks = 0, tan_phi = 0, kr = 0;     //!< fixed at creation [N/m, N/m, -, N*m/rad]
    double fsx = 0, fsy = 0;                        //!< shear spring force [N]
    double nox = 0, noy = 0;                        //!< normal at the previous step
    //! orientations at creation (rolling reference): quaternions (w, z), or in angle
    //! rotation the two angles in q10z and q20z
    double q10w = 1, q10z = 0, q20w = 1, q20z = 0;
    bool real = false;                              //!< the pair has touched and not separated since
};

//! What a pair contributes to its two bodies in the last step of the last run() (read by the
//! snapshots, and by the force sums on more than one thread).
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
    void set_blocked(int id, bool x, bool y, bool rot);
    //! on: every degree of freedom blocked and the velocities zero, so the disk never moves;
    //! off: free again (at rest)
    void block_disk(int id, bool on);
    void set_wall_velocity(int wall_id, double vx, double vy);
    void set_wall_position(int wall_id, double position);
    void remove_wall(int wall_id);
    void set_damp_gravity(bool on) { dyn_.damp_gravity = on; }
    void set_gravity(double g) { dyn_.gravity = g; }
    //! starts (or replaces) the servo of `wall_id`; outward = +1 or -1 (see Servo)
    void start_servo(int wall_id, double force, double speed, int period, int outward = 1);
    //! true if the wall had a servo; its velocity is left as the servo last set it
    bool stop_servo(int wall_id);
    void set_threads(int n);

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
    std::size_t n_candidates() const { return hist_.size(); }
    double elastic_energy() const;

    // everything, for snapshots and checkpoints (public on purpose: the bindings copy it)
    std::vector<Body> body_;
    std::vector<double> m_, inertia_, fx_, fy_, t_;
    std::vector<uint8_t> blocked_;  //!< bit 1: x, 2: y, 4: rotation
    std::vector<Wall> walls_;
    // candidate pairs, sorted by (i, j); the three arrays run in parallel
    std::vector<ContactHistory> hist_;
    std::vector<ContactForce> force_;
    std::vector<ContactGeometry> geom_;
    int64_t iter_ = 0;
    double time_ = 0.0;
    std::vector<Servo> servos_;  //!< in the order started, at most one per wall

    //! After the state above was written from a checkpoint: drop derived data, rebuild on next step.
    void invalidate() { need_rebuild_ = true; }

private:
    // record: keep each pair's force and geometry for snapshots; run() asks it of its last step only
    void step(bool record);
    template <bool Record> void pairs_and_sums_sequential();
    void rebuild();
    bool must_rebuild() const;
    inline void compute_disk_pair(ContactHistory& h, ContactForce& f, ContactGeometry& g) const;
    inline void compute_wall_pair(ContactHistory& h, ContactForce& f, ContactGeometry& g) const;
    void accumulate();
    void integrate();

    ContactModel model_;
    Dynamics dyn_;
    double skin_;
    Rotation rotation_;
    double tan_phi_;  //!< tan(atan(mu)), as YADE forms it from the friction angle
    int threads_ = 1;
    bool need_rebuild_ = true;
    int64_t rebuilds_ = 0;
    std::vector<double> xref_, yref_, wref_;
    double max_disp2_ = 0.0;  //!< largest squared displacement of a disk since the list was built
    //! per body (disks then walls): its pairs in ascending pair index, as (index << 2) | (is body 2 << 1) | is wall pair
    std::vector<int32_t> inc_start_;
    std::vector<int64_t> inc_;
};

}  // namespace rollpack
