//! The quadruped's description, as every other crate needs it.
//!
//! [`RobotModel::from_urdf_file`] reads a URDF with urdf-rs and reduces it to what a
//! simulator and a controller use: one rigid body per moving link (links joined by fixed
//! joints are merged into their parent, masses, inertias and collision shapes included),
//! the 12 revolute joints in the hardware's order (FR, FL, RR, RL x hip, thigh, calf), with
//! their limits, efforts and `<dynamics>`, and the feet as points on the calves.
//!
//! What is ignored without failing: visual elements and meshes (collision meshes too: only
//! box, cylinder, sphere and capsule collide), `<gazebo>`, `<transmission>`, materials,
//! calibration, safety controllers. What fails, naming the file and the element: XML errors,
//! a missing leg joint (`FR_hip_joint`, ...), a joint type other than revolute, continuous or
//! fixed, non-positive mass or effort, inverted limits.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ipc_types::joints::LEG_NAMES;
use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

pub type Iso = Isometry3<f64>;

/// The default standing pose of the A1 in the paper's training setup (hardware order:
/// FR, FL, RR, RL x hip, thigh, calf), rad. It stands the trunk about 0.30 m high.
pub const A1_DEFAULT_POSE: [f64; 12] = [
    -0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5,
];

/// Why a robot description could not be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RobotModelError {
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a valid URDF: {reason}", file.display())]
    Parse { file: PathBuf, reason: String },
    #[error("{}: {element}: {reason}", file.display())]
    Invalid {
        file: PathBuf,
        element: String,
        reason: String,
    },
}

/// Mass properties of a body, about its centre of mass, in body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    pub mass_kg: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    pub const ZERO: Inertial = Inertial {
        mass_kg: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Both bodies' mass as one (parallel-axis theorem).
    pub fn combine(&self, other: &Inertial) -> Inertial {
        let m = self.mass_kg + other.mass_kg;
        if m <= 0.0 {
            return Inertial::ZERO;
        }
        let com = (self.com * self.mass_kg + other.com * other.mass_kg) / m;
        let shift = |i: &Inertial| {
            let d = i.com - com;
            i.inertia + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * i.mass_kg
        };
        Inertial {
            mass_kg: m,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    /// The same mass seen from a frame `t` (the body's frame in the new frame).
    pub fn transformed(&self, t: &Iso) -> Inertial {
        let r = t.rotation.to_rotation_matrix();
        Inertial {
            mass_kg: self.mass_kg,
            com: (t * nalgebra::Point3::from(self.com)).coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Box {
        half_extents: Vector3<f64>,
    },
    /// Axis along the shape frame's z, as in URDF.
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// Axis along z.
    Capsule {
        radius: f64,
        half_length: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionShape {
    pub shape: Shape,
    /// Pose of the shape in its body's frame.
    pub origin: Iso,
}

/// One rigid body: a moving link with the fixed links merged into it.
#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    pub inertial: Inertial,
    pub collisions: Vec<CollisionShape>,
    /// Frames of merged links (`FR_foot`, `imu_link`, ...) in this body's frame.
    pub frames: Vec<(String, Iso)>,
}

/// A revolute joint between two bodies.
#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub parent: usize,
    pub child: usize,
    /// The child's frame in the parent body's frame at q = 0.
    pub origin: Iso,
    /// Rotation axis in the child's frame.
    pub axis: Unit<Vector3<f64>>,
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub effort_nm: f64,
    pub velocity_rad_s: f64,
    pub damping_nm_s_per_rad: f64,
    pub friction_nm: f64,
}

impl Joint {
    /// The child's frame in the parent's at angle `q`.
    pub fn transform(&self, q: f64) -> Iso {
        self.origin
            * Iso::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            )
    }
}

/// A foot: a point (the centre of its contact sphere) on a calf body.
#[derive(Debug, Clone, Copy)]
pub struct Foot {
    pub body: usize,
    pub offset: Vector3<f64>,
    pub radius_m: f64,
}

/// A quadruped reduced to 13 bodies and 12 joints.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    /// `bodies[0]` is the trunk (the URDF's root with everything fixed to it).
    pub bodies: Vec<Body>,
    /// Hardware order: index = 3 * leg + (0 hip, 1 thigh, 2 calf).
    pub joints: Vec<Joint>,
    pub feet: [Foot; 4],
    pub default_pose: [f64; 12],
    pub source: PathBuf,
}

impl RobotModel {
    pub fn from_urdf_file(path: &Path) -> Result<Self, RobotModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotModelError::Read {
            file: path.into(),
            source,
        })?;
        Self::from_urdf_str(&text, path)
    }

    /// Parses URDF text that came from `file` (named in errors).
    pub fn from_urdf_str(text: &str, file: &Path) -> Result<Self, RobotModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| RobotModelError::Parse {
            file: file.into(),
            reason: e.to_string(),
        })?;
        Builder {
            file,
            robot: &robot,
        }
        .build()
    }

    /// Mass of the whole robot.
    pub fn total_mass_kg(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertial.mass_kg).sum()
    }

    /// The 3 joints of a leg (0 FR, 1 FL, 2 RR, 3 RL).
    pub fn leg_joints(&self, leg: usize) -> &[Joint] {
        &self.joints[3 * leg..3 * leg + 3]
    }

    /// The foot's position in the trunk frame for the leg's joint angles.
    pub fn foot_position(&self, leg: usize, q: [f64; 3]) -> Vector3<f64> {
        let mut t = Iso::identity();
        for (j, qi) in self.leg_joints(leg).iter().zip(q) {
            t *= j.transform(qi);
        }
        (t * nalgebra::Point3::from(self.feet[leg].offset)).coords
    }

    /// d(foot position in the trunk frame) / d(q of the leg): columns hip, thigh, calf.
    pub fn foot_jacobian(&self, leg: usize, q: [f64; 3]) -> Matrix3<f64> {
        let p_foot = self.foot_position(leg, q);
        let mut t = Iso::identity();
        let mut jac = Matrix3::zeros();
        for (i, (j, qi)) in self.leg_joints(leg).iter().zip(q).enumerate() {
            t *= j.transform(qi);
            let axis = t.rotation * j.axis.into_inner();
            let p_joint = t.translation.vector;
            jac.set_column(i, &axis.cross(&(p_foot - p_joint)));
        }
        jac
    }

    /// Poses of every body in the trunk frame for the joint angles `q` (hardware order).
    pub fn body_poses(&self, q: &[f64; 12]) -> Vec<Iso> {
        let mut poses = vec![Iso::identity(); self.bodies.len()];
        // Joints are stored leg by leg from the trunk outward, so a parent is posed first.
        for (j, qi) in self.joints.iter().zip(q) {
            poses[j.child] = poses[j.parent] * j.transform(*qi);
        }
        poses
    }

    /// Joint angles clamped into their limits.
    pub fn clamp_to_limits(&self, q: &[f64; 12]) -> [f64; 12] {
        core::array::from_fn(|i| q[i].clamp(self.joints[i].lower_rad, self.joints[i].upper_rad))
    }
}

struct Builder<'a> {
    file: &'a Path,
    robot: &'a urdf_rs::Robot,
}

fn pose_to_iso(p: &urdf_rs::Pose) -> Iso {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Iso::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl Builder<'_> {
    fn invalid(&self, element: impl Into<String>, reason: impl Into<String>) -> RobotModelError {
        RobotModelError::Invalid {
            file: self.file.into(),
            element: element.into(),
            reason: reason.into(),
        }
    }

    fn build(self) -> Result<RobotModel, RobotModelError> {
        let links: HashMap<&str, &urdf_rs::Link> = self
            .robot
            .links
            .iter()
            .map(|l| (l.name.as_str(), l))
            .collect();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &self.robot.joints {
            if !links.contains_key(j.parent.link.as_str()) {
                return Err(self.invalid(
                    format!("joint `{}`", j.name),
                    format!("parent link `{}` does not exist", j.parent.link),
                ));
            }
            if !links.contains_key(j.child.link.as_str()) {
                return Err(self.invalid(
                    format!("joint `{}`", j.name),
                    format!("child link `{}` does not exist", j.child.link),
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let child_links: std::collections::HashSet<&str> = self
            .robot
            .joints
            .iter()
            .map(|j| j.child.link.as_str())
            .collect();
        let roots: Vec<&str> = self
            .robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !child_links.contains(n))
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return Err(self.invalid("robot", "no root link (the joints form a cycle)")),
            many => {
                return Err(
                    self.invalid("robot", format!("several root links: {}", many.join(", ")))
                )
            }
        };

        let mut bodies: Vec<Body> = Vec::new();
        let mut joints: Vec<Joint> = Vec::new();
        // (link, body it merges into, link frame in that body's frame)
        let mut stack: Vec<(&str, usize, Iso)> = vec![(root, 0, Iso::identity())];
        bodies.push(Body {
            name: root.to_string(),
            inertial: Inertial::ZERO,
            collisions: Vec::new(),
            frames: Vec::new(),
        });
        while let Some((link_name, body, t)) = stack.pop() {
            let link = links[link_name];
            self.merge_link(&mut bodies[body], link, &t)?;
            for j in children.get(link_name).map(Vec::as_slice).unwrap_or(&[]) {
                let origin = t * pose_to_iso(&j.origin);
                match &j.joint_type {
                    urdf_rs::JointType::Fixed => stack.push((j.child.link.as_str(), body, origin)),
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        let child = bodies.len();
                        bodies.push(Body {
                            name: j.child.link.clone(),
                            inertial: Inertial::ZERO,
                            collisions: Vec::new(),
                            frames: Vec::new(),
                        });
                        joints.push(self.joint(j, body, child, origin)?);
                        stack.push((j.child.link.as_str(), child, Iso::identity()));
                    }
                    other => {
                        return Err(self.invalid(
                            format!("joint `{}`", j.name),
                            format!(
                                "type {other:?} is not supported (revolute, continuous, fixed)"
                            ),
                        ))
                    }
                }
            }
        }
        for (i, b) in bodies.iter().enumerate() {
            let m = b.inertial.mass_kg;
            if !(m > 0.0 && m.is_finite()) {
                return Err(self.invalid(
                    format!("link `{}`", b.name),
                    format!("mass must be positive, got {m}"),
                ));
            }
            let d = b.inertial.inertia.diagonal();
            if i > 0 && !(d.iter().all(|v| *v > 0.0 && v.is_finite())) {
                return Err(self.invalid(
                    format!("link `{}` inertia", b.name),
                    "diagonal must be positive",
                ));
            }
        }
        self.order_legs(bodies, joints)
    }

    fn merge_link(
        &self,
        body: &mut Body,
        link: &urdf_rs::Link,
        t: &Iso,
    ) -> Result<(), RobotModelError> {
        let element = || format!("link `{}`", link.name);
        let i = &link.inertial;
        let m = i.mass.value;
        if !(m >= 0.0 && m.is_finite()) {
            return Err(self.invalid(element(), format!("mass {m} is not a non-negative number")));
        }
        let inertia = &i.inertia;
        let local = Matrix3::new(
            inertia.ixx,
            inertia.ixy,
            inertia.ixz,
            inertia.ixy,
            inertia.iyy,
            inertia.iyz,
            inertia.ixz,
            inertia.iyz,
            inertia.izz,
        );
        let frame = t * pose_to_iso(&i.origin);
        let in_frame = Inertial {
            mass_kg: m,
            com: Vector3::zeros(),
            inertia: local,
        };
        body.inertial = body.inertial.combine(&in_frame.transformed(&frame));
        for c in &link.collision {
            let shape = match &c.geometry {
                urdf_rs::Geometry::Box { size } => Shape::Box {
                    half_extents: Vector3::from(size.0) / 2.0,
                },
                urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                    radius: *radius,
                    half_length: length / 2.0,
                },
                urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                    radius: *radius,
                    half_length: length / 2.0,
                },
                // Meshes are visual detail we do not have the files for; primitives collide.
                _ => continue,
            };
            body.collisions.push(CollisionShape {
                shape,
                origin: t * pose_to_iso(&c.origin),
            });
        }
        body.frames.push((link.name.clone(), *t));
        Ok(())
    }

    fn joint(
        &self,
        j: &urdf_rs::Joint,
        parent: usize,
        child: usize,
        origin: Iso,
    ) -> Result<Joint, RobotModelError> {
        let element = format!("joint `{}`", j.name);
        let axis = Vector3::from(j.axis.xyz.0);
        let axis =
            Unit::try_new(axis, 1e-9).ok_or_else(|| self.invalid(&element, "axis is zero"))?;
        let l = &j.limit;
        let continuous = j.joint_type == urdf_rs::JointType::Continuous;
        let (lower, upper) = if continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (l.lower, l.upper)
        };
        if !continuous && lower.partial_cmp(&upper) != Some(std::cmp::Ordering::Less) {
            return Err(self.invalid(
                format!("{element} <limit>"),
                format!("lower {lower} is not below upper {upper}"),
            ));
        }
        if !(l.effort > 0.0 && l.effort.is_finite()) {
            return Err(self.invalid(
                format!("{element} <limit>"),
                format!("effort must be positive, got {}", l.effort),
            ));
        }
        if !(l.velocity > 0.0 && l.velocity.is_finite()) {
            return Err(self.invalid(
                format!("{element} <limit>"),
                format!("velocity must be positive, got {}", l.velocity),
            ));
        }
        let (damping, friction) = j
            .dynamics
            .as_ref()
            .map(|d| (d.damping, d.friction))
            .unwrap_or((0.0, 0.0));
        Ok(Joint {
            name: j.name.clone(),
            parent,
            child,
            origin,
            axis,
            lower_rad: lower,
            upper_rad: upper,
            effort_nm: l.effort,
            velocity_rad_s: l.velocity,
            damping_nm_s_per_rad: damping.max(0.0),
            friction_nm: friction.max(0.0),
        })
    }

    /// Puts the 12 leg joints in the hardware order and checks each leg is a chain from
    /// the trunk; finds the feet.
    fn order_legs(
        &self,
        bodies: Vec<Body>,
        joints: Vec<Joint>,
    ) -> Result<RobotModel, RobotModelError> {
        let mut ordered = Vec::with_capacity(12);
        for leg in LEG_NAMES {
            let mut parent = 0;
            for part in ["hip", "thigh", "calf"] {
                let name = format!("{leg}_{part}_joint");
                let j = joints.iter().find(|j| j.name == name).ok_or_else(|| {
                    self.invalid(
                        format!("joint `{name}`"),
                        "missing (legs are found by the names FR/FL/RR/RL_hip/thigh/calf_joint)",
                    )
                })?;
                if j.parent != parent {
                    return Err(self.invalid(
                        format!("joint `{name}`"),
                        format!(
                            "is not attached to the {} of leg {leg}",
                            if parent == 0 {
                                "trunk".to_string()
                            } else {
                                bodies[parent].name.clone()
                            }
                        ),
                    ));
                }
                parent = j.child;
                ordered.push(j.clone());
            }
        }
        if joints.len() != 12 {
            let extra: Vec<_> = joints
                .iter()
                .filter(|j| !ordered.iter().any(|o| o.name == j.name))
                .map(|j| j.name.as_str())
                .collect();
            return Err(self.invalid(
                "robot",
                format!(
                    "moving joints other than the 12 leg joints: {}",
                    extra.join(", ")
                ),
            ));
        }
        let mut feet = [Foot {
            body: 0,
            offset: Vector3::zeros(),
            radius_m: 0.02,
        }; 4];
        for (leg, foot) in feet.iter_mut().enumerate() {
            let calf = ordered[3 * leg + 2].child;
            let name = format!("{}_foot", LEG_NAMES[leg]);
            let (_, frame) = bodies[calf]
                .frames
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| {
                    self.invalid(
                        format!("link `{name}`"),
                        "missing: each calf needs a foot link fixed to it",
                    )
                })?;
            let offset = frame.translation.vector;
            let radius = bodies[calf]
                .collisions
                .iter()
                .find_map(|c| match c.shape {
                    Shape::Sphere { radius }
                        if (c.origin.translation.vector - offset).norm() < 1e-6 =>
                    {
                        Some(radius)
                    }
                    _ => None,
                })
                .ok_or_else(|| {
                    self.invalid(
                        format!("link `{name}`"),
                        "needs a sphere collision at its origin (the contact point)",
                    )
                })?;
            *foot = Foot {
                body: calf,
                offset,
                radius_m: radius,
            };
        }
        let mut model = RobotModel {
            name: self.robot.name.clone(),
            bodies,
            joints: ordered,
            feet,
            default_pose: [0.0; 12],
            source: self.file.into(),
        };
        model.default_pose = model.clamp_to_limits(&A1_DEFAULT_POSE);
        Ok(model)
    }
}
