//! One A1 in a rapier3d world: a reduced-coordinate multibody (free trunk + 12 revolute
//! joints), foot-ground contact with friction, and joint torques computed here from the
//! motor-level PD law at every physics step.
//!
//! Why these choices (measured on 2-core machines): rapier's impulse joints drift
//! apart under load and its joint motors jitter, while a multibody with hand-computed PD
//! torques stands the A1 and agrees with MuJoCo to millimetres. Traps handled here: user
//! forces persist across steps (reset after each), multibodies add angular damping 0.1 to
//! every degree of freedom (set to the URDF's `<dynamics>` damping, zero by default), the
//! default gravity is along -y (set to -z).

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use robot_model::{RobotModel, Shape};

use crate::actuator::ActuatorConfig;
use crate::motor::{MotorCommand, MotorLimits};

/// The robot's parts collide with the world, never with each other: the URDF's primitives
/// overlap at the joints (thigh and calf boxes at the knee), and contact between them would
/// pry the joints open.
const ROBOT_GROUPS: InteractionGroups = InteractionGroups::new(
    Group::GROUP_2,
    Group::GROUP_1.union(Group::GROUP_3),
    InteractionTestMode::And,
);
/// Walls and obstacles: what the robot bumps into and the lidar sees.
const WORLD_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
/// The floor: the robot stands on it; the lidar does not see it.
const GROUND_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_3, Group::GROUP_2, InteractionTestMode::And);

/// Whether two colliders really touch: rapier keeps speculative contacts a centimetre or
/// more apart as "active", which would count a calf hovering over the floor as a fall.
fn touching(pair: &ContactPair) -> bool {
    pair.manifolds()
        .iter()
        .any(|m| m.points.iter().any(|p| p.dist <= TOUCH_DISTANCE_M))
}

/// Closer than this counts as touching.
const TOUCH_DISTANCE_M: f32 = 0.002;

/// Physics settings. The defaults are what the tests and benchmarks use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsConfig {
    /// Physics (and motor PD) step.
    pub dt_s: f64,
    pub solver_iterations: usize,
    pub ground_friction: f64,
    pub gravity_m_s2: f64,
    /// Viscous coefficient of a motor in damping mode.
    pub damping_mode_kd: f64,
    /// The joint motors. The default is the ideal motor, which the tests and tools were
    /// written against; the `sim` process's config chooses for the stack.
    pub actuator: ActuatorConfig,
    /// State-to-command delay of [`SimRobot::step_low_cmd`]: the command it is handed now is
    /// applied this long later, as if the state it was computed from had been sampled this
    /// long before it reached the motors. Fractions of a step average the two commands'
    /// torques over the step. Zero: applied in the step it is handed over (the stack's own
    /// processes add their path's delay on top of this).
    pub latency_ms: f64,
    /// A payload strapped to the trunk, as a 10 cm cube of this mass (0: none).
    pub payload_kg: f64,
    /// Where the payload's centre sits in the trunk's frame (x forward, y left, z up).
    pub payload_offset_m: [f64; 3],
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.002,
            solver_iterations: 2,
            ground_friction: 0.8,
            gravity_m_s2: 9.81,
            damping_mode_kd: 2.0,
            actuator: ActuatorConfig::IDEAL,
            latency_ms: 0.0,
            payload_kg: 0.0,
            payload_offset_m: [0.0; 3],
        }
    }
}

/// Side of the cube a payload is modelled as.
const PAYLOAD_SIDE_M: f64 = 0.1;

fn v3(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn quat(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32)
}

fn pose(iso: &robot_model::Iso) -> Pose {
    Pose::from_parts(v3(&iso.translation.vector), quat(&iso.rotation))
}

fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// The rotation that takes the x axis onto `axis` (a revolute joint turns about its frame's x).
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// The trunk's state as the simulation knows it (ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseState {
    pub position_m: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    pub linear_velocity_world_m_s: Vector3<f64>,
    pub angular_velocity_world_rad_s: Vector3<f64>,
}

/// A simulated quadruped on flat ground.
pub struct SimRobot {
    world: PhysicsWorld,
    model: RobotModel,
    config: PhysicsConfig,
    bodies: Vec<RigidBodyHandle>,
    /// Multibody link id of each joint's child, hardware order.
    links: Vec<usize>,
    multibody: MultibodyIndex,
    foot_colliders: [ColliderHandle; 4],
    ground: ColliderHandle,
    ground_body: RigidBodyHandle,
    limits: Vec<MotorLimits>,
    last_torques: [f64; 12],
    /// Force on the trunk's centre of mass, world frame, applied at every step until changed.
    external_force_n: Vector3<f64>,
    pending_impulse: Vector3<f64>,
    pending_point_forces: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Everything applied to the trunk during the last step (for ground truth).
    last_external_force: Vector3<f64>,
    prev_base_velocity: Vector3<f64>,
    accel_world: Vector3<f64>,
    steps: u64,
    /// Commands handed to [`SimRobot::step_low_cmd`] that the latency still holds back,
    /// oldest first.
    delayed: std::collections::VecDeque<[MotorCommand; 12]>,
    /// The commands of the last step: what the motors keep doing until the first delayed
    /// command arrives.
    last_commands: [MotorCommand; 12],
}

impl SimRobot {
    /// The robot standing at its default pose with its feet on the ground at the origin.
    pub fn new(model: &RobotModel, config: PhysicsConfig) -> Self {
        let q = model.default_pose;
        let foot_z = (0..4)
            .map(|leg| {
                model
                    .foot_position(leg, [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]])
                    .z
                    - model.feet[leg].radius_m
            })
            .fold(f64::INFINITY, f64::min);
        let mut robot = Self::build(model, config, Vector3::new(0.0, 0.0, -foot_z + 0.001));
        robot.set_joint_positions(&q);
        robot
    }

    fn build(model: &RobotModel, config: PhysicsConfig, base: Vector3<f64>) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -config.gravity_m_s2 as f32);
        world.integration_parameters.dt = config.dt_s as f32;
        world.integration_parameters.num_solver_iterations = config.solver_iterations.max(1);

        let ground_body = world.insert_body(RigidBodyBuilder::fixed());
        let ground = world.insert_collider(
            ColliderBuilder::cuboid(200.0, 200.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(config.ground_friction as f32)
                .collision_groups(GROUND_GROUPS),
            Some(ground_body),
        );

        let base_iso = robot_model::Iso::translation(base.x, base.y, base.z);
        let poses = model.body_poses(&[0.0; 12]);
        let mut bodies = Vec::new();
        let mut foot_colliders = [ground; 4];
        for (i, (b, p)) in model.bodies.iter().zip(&poses).enumerate() {
            let inertia = &b.inertial.inertia;
            let m = nalgebra::Matrix3::<f32>::from_fn(|r, c| inertia[(r, c)] as f32);
            let mprops = MassProperties::with_inertia_matrix(
                v3(&b.inertial.com),
                b.inertial.mass_kg as f32,
                rapier3d::math::Matrix::from_cols_array(&[
                    m[(0, 0)],
                    m[(1, 0)],
                    m[(2, 0)],
                    m[(0, 1)],
                    m[(1, 1)],
                    m[(2, 1)],
                    m[(0, 2)],
                    m[(1, 2)],
                    m[(2, 2)],
                ]),
            );
            let mprops = if i == 0 && config.payload_kg > 0.0 {
                let [x, y, z] = config.payload_offset_m;
                let inertia = config.payload_kg * 2.0 * PAYLOAD_SIDE_M * PAYLOAD_SIDE_M / 12.0;
                mprops
                    + MassProperties::new(
                        Vector::new(x as f32, y as f32, z as f32),
                        config.payload_kg as f32,
                        Vector::splat(inertia as f32),
                    )
            } else {
                mprops
            };
            let handle = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose(&(base_iso * p)))
                    .additional_mass_properties(mprops)
                    .angular_damping(0.0)
                    .linear_damping(0.0)
                    .can_sleep(false),
            );
            for c in &b.collisions {
                let builder = match c.shape {
                    Shape::Box { half_extents: h } => {
                        ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                    }
                    // rapier's cylinders stand along y; URDF's along z: turn x by 90 degrees.
                    Shape::Cylinder {
                        radius,
                        half_length,
                    } => {
                        ColliderBuilder::cylinder(half_length as f32, radius as f32).position(pose(
                            &(c.origin
                                * robot_model::Iso::rotation(
                                    Vector3::x() * std::f64::consts::FRAC_PI_2,
                                )),
                        ))
                    }
                    Shape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
                    Shape::Capsule {
                        radius,
                        half_length,
                    } => ColliderBuilder::capsule_z(half_length as f32, radius as f32),
                };
                let builder = match c.shape {
                    Shape::Cylinder { .. } => builder,
                    _ => builder.position(pose(&c.origin)),
                };
                let h = world.insert_collider(
                    builder
                        .density(0.0)
                        .friction(config.ground_friction as f32)
                        .collision_groups(ROBOT_GROUPS),
                    Some(handle),
                );
                if let Some(leg) = model.feet.iter().position(|f| {
                    f.body == i
                        && matches!(c.shape, Shape::Sphere { .. })
                        && (c.origin.translation.vector - f.offset).norm() < 1e-6
                }) {
                    foot_colliders[leg] = h;
                }
            }
            bodies.push(handle);
        }

        let mut links = Vec::new();
        for j in &model.joints {
            let r_axis = x_to(&j.axis);
            let frame1 =
                j.origin * robot_model::Iso::from_parts(nalgebra::Translation3::identity(), r_axis);
            let frame2 = robot_model::Iso::from_parts(nalgebra::Translation3::identity(), r_axis);
            let mut joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(pose(&frame1))
                .local_frame2(pose(&frame2));
            if j.lower_rad.is_finite() && j.upper_rad.is_finite() {
                joint = joint.limits(JointAxis::AngX, [j.lower_rad as f32, j.upper_rad as f32]);
            }
            world
                .insert_multibody_joint(bodies[j.parent], bodies[j.child], joint)
                .expect("a tree of revolute joints is a valid multibody");
            links.push(0);
        }
        let root = *world
            .multibody_joints
            .rigid_body_link(bodies[0])
            .expect("the trunk is the multibody root");
        for (k, j) in model.joints.iter().enumerate() {
            links[k] = world
                .multibody_joints
                .rigid_body_link(bodies[j.child])
                .expect("every leg body is a link")
                .id;
        }
        let multibody = root.multibody;
        {
            let mb = world
                .multibody_joints
                .get_multibody_mut(multibody)
                .expect("multibody");
            // Joint friction and rotor inertia act inside the solver (implicitly), where a
            // large viscous coefficient stays stable at the physics rate.
            let a = &config.actuator;
            let dof = |k: usize| 6 + links[k] - 1;
            let damping = mb.damping_mut();
            damping.fill(0.0);
            for (k, j) in model.joints.iter().enumerate() {
                damping[dof(k)] = a.viscous_friction(k, j.damping_nm_s_per_rad) as f32;
            }
            let armature = mb.armature_mut();
            armature.fill(0.0);
            for k in 0..model.joints.len() {
                armature[dof(k)] = a.armature() as f32;
            }
            let frictions = mb.frictions_mut();
            frictions.fill(0.0);
            for (k, j) in model.joints.iter().enumerate() {
                frictions[dof(k)] = a.coulomb_friction(j.friction_nm) as f32;
            }
        }
        let limits = model
            .joints
            .iter()
            .map(|j| MotorLimits {
                effort_nm: j.effort_nm,
                velocity_rad_s: j.velocity_rad_s,
                damping_mode_kd: config.damping_mode_kd,
            })
            .collect();
        SimRobot {
            world,
            model: model.clone(),
            config,
            bodies,
            links,
            multibody,
            foot_colliders,
            ground,
            ground_body,
            limits,
            last_torques: [0.0; 12],
            external_force_n: Vector3::zeros(),
            pending_impulse: Vector3::zeros(),
            pending_point_forces: Vec::new(),
            last_external_force: Vector3::zeros(),
            prev_base_velocity: Vector3::zeros(),
            accel_world: Vector3::zeros(),
            steps: 0,
            delayed: std::collections::VecDeque::new(),
            last_commands: [MotorCommand::DAMPING; 12],
        }
    }

    fn mb(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("multibody")
    }

    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    pub fn config(&self) -> &PhysicsConfig {
        &self.config
    }

    /// Simulated time since construction.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.config.dt_s
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sets the joint angles (hardware order) at zero joint velocity, keeping the trunk pose.
    pub fn set_joint_positions(&mut self, q: &[f64; 12]) {
        let current = self.joint_positions();
        let links = self.links.clone();
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody");
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (k, link) in links.iter().enumerate() {
            disp[6 + link - 1] = (q[k] - current[k]) as f32;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        // `true`: the root's pose comes from the trunk body (the multibody's own copy starts
        // at the origin).
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Places the trunk at `position` with `yaw`, level, at rest.
    pub fn set_base_pose(&mut self, position: Vector3<f64>, yaw_rad: f64) {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad);
        let rb = &mut self.world.bodies[self.bodies[0]];
        rb.set_position(Pose::from_parts(v3(&position), quat(&rot)), true);
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody");
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.prev_base_velocity = Vector3::zeros();
    }

    pub fn joint_positions(&self) -> [f64; 12] {
        let mb = self.mb();
        core::array::from_fn(|k| {
            mb.link(self.links[k])
                .map(|l| l.joint().coords()[3] as f64)
                .unwrap_or(0.0)
        })
    }

    pub fn joint_velocities(&self) -> [f64; 12] {
        let mb = self.mb();
        core::array::from_fn(|k| {
            mb.link(self.links[k])
                .map(|l| mb.joint_velocity(l)[0] as f64)
                .unwrap_or(0.0)
        })
    }

    /// Pose of body `i` (model order) in the world, for checks against the kinematics.
    pub fn body_pose(&self, i: usize) -> robot_model::Iso {
        let p = self.world.bodies[self.bodies[i]].position();
        let r = p.rotation;
        robot_model::Iso::from_parts(
            nalgebra::Translation3::from(to_na(p.translation)),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r.w as f64, r.x as f64, r.y as f64, r.z as f64,
            )),
        )
    }

    /// Torques applied during the last step.
    pub fn joint_torques(&self) -> [f64; 12] {
        self.last_torques
    }

    pub fn base(&self) -> BaseState {
        let rb = &self.world.bodies[self.bodies[0]];
        let p = rb.position();
        let r = p.rotation;
        BaseState {
            position_m: to_na(p.translation),
            orientation: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r.w as f64, r.x as f64, r.y as f64, r.z as f64,
            )),
            linear_velocity_world_m_s: to_na(rb.linvel()),
            angular_velocity_world_rad_s: to_na(rb.angvel()),
        }
    }

    /// What an IMU on the trunk reads: specific force (acceleration minus gravity) in the
    /// body frame, from the trunk's velocity change over the last step.
    pub fn specific_force_body(&self) -> Vector3<f64> {
        let g = Vector3::new(0.0, 0.0, -self.config.gravity_m_s2);
        self.base().orientation.inverse() * (self.accel_world - g)
    }

    /// Normal contact force on each foot (FR, FL, RR, RL) over the last step.
    pub fn foot_forces_n(&self) -> [f64; 4] {
        let dt = self.config.dt_s;
        core::array::from_fn(|leg| {
            self.world
                .narrow_phase
                .contact_pair(self.ground, self.foot_colliders[leg])
                .map(|p| p.total_impulse_magnitude() as f64 / dt)
                .unwrap_or(0.0)
        })
    }

    /// Names of the bodies whose non-foot parts touch the ground (for diagnostics).
    pub fn ground_contacts(&self) -> Vec<String> {
        let mut out = Vec::new();
        for p in self.world.narrow_phase.contact_pairs_with(self.ground) {
            let other = if p.collider1 == self.ground {
                p.collider2
            } else {
                p.collider1
            };
            if !touching(p) || self.foot_colliders.contains(&other) {
                continue;
            }
            if let Some(c) = self.world.colliders.get(other) {
                if let Some(i) = c
                    .parent()
                    .and_then(|parent| self.bodies.iter().position(|b| *b == parent))
                {
                    out.push(format!(
                        "{} (lowest point {:.4} m)",
                        self.model.bodies[i].name,
                        c.compute_aabb().mins.z
                    ));
                }
            }
        }
        out
    }

    /// Whether any part of the robot other than a foot touches the ground (a fall).
    pub fn non_foot_contact(&self) -> bool {
        self.world
            .narrow_phase
            .contact_pairs_with(self.ground)
            .any(|p| {
                let other = if p.collider1 == self.ground {
                    p.collider2
                } else {
                    p.collider1
                };
                touching(p) && !self.foot_colliders.contains(&other)
            })
    }

    /// Adds a fixed box (wall segment, obstacle) standing on the floor: centre (x, y), half
    /// extents, height, yaw.
    pub fn add_static_box(
        &mut self,
        x: f64,
        y: f64,
        half_x: f64,
        half_y: f64,
        height: f64,
        yaw: f64,
    ) {
        let c = ColliderBuilder::cuboid(half_x as f32, half_y as f32, (height / 2.0) as f32)
            .position(Pose::from_parts(
                Vector::new(x as f32, y as f32, (height / 2.0) as f32),
                Rotation::from_rotation_z(yaw as f32),
            ))
            .friction(self.config.ground_friction as f32)
            .collision_groups(WORLD_GROUPS);
        self.world.insert_collider(c, Some(self.ground_body));
    }

    /// Adds a fixed upright cylinder (a post, a standing person) on the floor.
    pub fn add_static_cylinder(&mut self, x: f64, y: f64, radius: f64, height: f64) {
        let c = ColliderBuilder::cylinder((height / 2.0) as f32, radius as f32)
            .position(Pose::from_parts(
                Vector::new(x as f32, y as f32, (height / 2.0) as f32),
                Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
            ))
            .friction(self.config.ground_friction as f32)
            .collision_groups(WORLD_GROUPS);
        self.world.insert_collider(c, Some(self.ground_body));
    }

    /// Distance along a ray to the first wall or obstacle (not the floor, not the robot).
    /// The scene is indexed during steps: call after at least one step.
    pub fn cast_ray(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<f64> {
        // Query as the robot would collide: walls and obstacles, not the floor, not itself.
        let filter = QueryFilter::default().groups(InteractionGroups::new(
            Group::GROUP_2,
            Group::GROUP_1,
            InteractionTestMode::And,
        ));
        let ray = Ray::new(v3(origin), v3(&dir.normalize()));
        self.world
            .query_pipeline_with_filter(filter)
            .cast_ray(&ray, max_m as f32, true)
            .map(|(_, t)| t as f64)
    }

    /// Whether any part of the robot touches a wall or an obstacle.
    pub fn touches_world(&self) -> bool {
        let robot: std::collections::HashSet<RigidBodyHandle> =
            self.bodies.iter().copied().collect();
        self.world.narrow_phase.contact_pairs().any(|p| {
            if !touching(p) || p.collider1 == self.ground || p.collider2 == self.ground {
                return false;
            }
            let body = |c: ColliderHandle| self.world.colliders.get(c).and_then(|c| c.parent());
            let (b1, b2) = (body(p.collider1), body(p.collider2));
            (b1.is_some_and(|b| robot.contains(&b)) && b2 == Some(self.ground_body))
                || (b2.is_some_and(|b| robot.contains(&b)) && b1 == Some(self.ground_body))
        })
    }

    /// A force on the trunk's centre of mass, world frame, held until changed.
    pub fn set_external_force(&mut self, force_world_n: Vector3<f64>) {
        self.external_force_n = force_world_n;
    }

    /// The external force applied to the trunk during the last step: pushes, impulses,
    /// the leash (world frame).
    pub fn external_force(&self) -> Vector3<f64> {
        self.last_external_force
    }

    /// Adds `impulse` (N s, world frame) to the trunk during the next step. A multibody's
    /// velocities are generalised coordinates, which a rigid-body impulse would not reach, so
    /// the impulse goes in as a force of impulse / dt for exactly one step.
    pub fn apply_impulse(&mut self, impulse_world: Vector3<f64>) {
        self.pending_impulse += impulse_world;
    }

    /// Overwrites the trunk's linear velocity (the paper's training pushes). The trunk is
    /// the multibody's free root, whose first three generalised velocities are its linear
    /// velocity; a rigid-body `set_linvel` would be overwritten by the multibody.
    pub fn set_base_linear_velocity(&mut self, v_world: Vector3<f64>) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody");
        let mut v = mb.generalized_velocity_mut();
        v[0] = v_world.x as f32;
        v[1] = v_world.y as f32;
        v[2] = v_world.z as f32;
    }

    /// Adds a force at a point on the trunk (body frame), world-frame force, for the next
    /// step only (the leash, a hand).
    pub fn add_force_at_trunk_point(
        &mut self,
        force_world_n: Vector3<f64>,
        point_body: Vector3<f64>,
    ) {
        self.pending_point_forces.push((force_world_n, point_body));
    }

    /// Total linear momentum of the robot.
    pub fn linear_momentum(&self) -> Vector3<f64> {
        self.bodies
            .iter()
            .map(|h| {
                let rb = &self.world.bodies[*h];
                to_na(rb.linvel()) * rb.mass() as f64
            })
            .sum()
    }

    /// Holds the model's default pose under the paper's PD (Kp 20, Kd 0.5) for `seconds`:
    /// how the in-process tools let the robot settle before a controller takes over.
    pub fn settle_in_default_pose(&mut self, seconds: f64) {
        let q0 = self.model.default_pose;
        let hold: [MotorCommand; 12] =
            core::array::from_fn(|i| MotorCommand::hold(q0[i], 20.0, 0.5));
        for _ in 0..(seconds / self.config.dt_s).round() as usize {
            self.step(&hold);
        }
    }

    /// One physics step under a LowCmd; a command with a non-finite value damps instead, as
    /// the robot's own safety layer would.
    ///
    /// With [`PhysicsConfig::latency_ms`] the command waits in a queue: the step applies the
    /// one handed over `latency / dt` steps ago (the last step's commands until then).
    pub fn step_low_cmd(&mut self, cmd: &ipc_types::LowCmd) {
        let cmds = MotorCommand::from_low_cmd(cmd).unwrap_or([MotorCommand::DAMPING; 12]);
        self.step_delayed(&cmds);
    }

    /// One physics step under the commands handed over [`PhysicsConfig::latency_ms`] ago
    /// (`cmds` joins the queue); with no latency, under `cmds`.
    pub fn step_delayed(&mut self, cmds: &[MotorCommand; 12]) {
        let cmds = *cmds;
        let delay_steps = (self.config.latency_ms / 1000.0 / self.config.dt_s).max(0.0);
        if delay_steps <= 0.0 {
            self.step(&cmds);
            return;
        }
        let whole = delay_steps.floor() as usize;
        let fraction = delay_steps - whole as f64;
        self.delayed.push_back(cmds);
        while self.delayed.len() > whole + 2 {
            self.delayed.pop_front();
        }
        // The command handed over k steps ago, or what the motors had before any arrived.
        let ago = |k: usize| {
            let n = self.delayed.len();
            if k < n {
                self.delayed[n - 1 - k]
            } else {
                self.last_commands
            }
        };
        let (current, older) = (ago(whole), ago(whole + 1));
        if fraction > 1e-9 {
            self.step_blended(&current, Some((&older, fraction)));
        } else {
            self.step(&current);
        }
    }

    /// One physics step with the motor law evaluated for `commands` (hardware order).
    pub fn step(&mut self, commands: &[MotorCommand; 12]) {
        self.step_blended(commands, None);
    }

    /// One step under `commands`, or for a share `fraction` of the step under `older` (the
    /// torque is the two laws' average over the step, weighted by time).
    fn step_blended(
        &mut self,
        commands: &[MotorCommand; 12],
        older: Option<(&[MotorCommand; 12], f64)>,
    ) {
        let q = self.joint_positions();
        let dq = self.joint_velocities();
        for k in 0..12 {
            let a = &self.config.actuator;
            let now = a.torque(&commands[k], q[k], dq[k], &self.limits[k]);
            self.last_torques[k] = match older {
                Some((old, f)) => {
                    (1.0 - f) * now + f * a.torque(&old[k], q[k], dq[k], &self.limits[k])
                }
                None => now,
            };
        }
        // What the motors do next while the delayed commands are still on the way.
        if self.delayed.is_empty() {
            self.last_commands = *commands;
        }
        for (k, j) in self.model.joints.iter().enumerate() {
            let child = self.bodies[j.child];
            let axis_world = {
                let rot = self.world.bodies[child].position().rotation;
                rot * v3(&j.axis.into_inner())
            };
            let tau = axis_world * self.last_torques[k] as f32;
            self.world.bodies[child].add_torque(tau, true);
            self.world.bodies[self.bodies[j.parent]].add_torque(-tau, true);
        }
        let force = self.external_force_n + self.pending_impulse / self.config.dt_s;
        self.pending_impulse = Vector3::zeros();
        let mut total = force;
        let trunk = &mut self.world.bodies[self.bodies[0]];
        if force != Vector3::zeros() {
            trunk.add_force(v3(&force), true);
        }
        let pose = *trunk.position();
        for (f, p_body) in self.pending_point_forces.drain(..) {
            let p_world = pose.transform_point(v3(&p_body));
            trunk.add_force_at_point(v3(&f), p_world, true);
            total += f;
        }
        self.last_external_force = total;
        self.world.step();
        for h in &self.bodies {
            let rb = &mut self.world.bodies[*h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        let v = self.base().linear_velocity_world_m_s;
        self.accel_world = (v - self.prev_base_velocity) / self.config.dt_s;
        self.prev_base_velocity = v;
        self.steps += 1;
    }
}
