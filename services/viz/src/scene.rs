//! The stack's messages as Foxglove's well-known schemas: pure functions, so that what the
//! view draws is tested without a server.

use foxglove::messages::{
    line_primitive, packed_element_field, ArrowPrimitive, Color, CubePrimitive, FrameTransform,
    FrameTransforms, Grid, LaserScan, LinePrimitive, PackedElementField, Point3, Pose, PoseInFrame,
    PosesInFrame, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp,
    Vector2, Vector3,
};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use robot_model::{Iso, RobotModel, Shape};

/// The frames the view publishes: `map` -> `odom` -> `base` -> each link of the URDF.
pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base";

/// CLOCK_MONOTONIC (every message's stamp) to the Unix epoch: Foxglove shows a monotonic
/// stamp as 1970. Measured once; both clocks run at the same rate on one machine.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    offset_ns: i128,
}

impl WallClock {
    pub fn now() -> Self {
        let mono = ipc_runtime::monotonic_ns() as i128;
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i128)
            .unwrap_or(0);
        Self {
            offset_ns: wall - mono,
        }
    }

    /// A clock whose epoch is `offset_ns` after CLOCK_MONOTONIC's zero (for tests).
    pub fn with_offset(offset_ns: i128) -> Self {
        Self { offset_ns }
    }

    /// The Unix time, in ns, of a monotonic stamp.
    pub fn unix_ns(&self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i128 + self.offset_ns).clamp(0, u64::MAX as i128) as u64
    }
}

pub fn timestamp(unix_ns: u64) -> Timestamp {
    Timestamp::new(
        (unix_ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (unix_ns % 1_000_000_000) as u32,
    )
}

fn v3(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

fn yaw_quat(yaw: f64) -> Option<Quaternion> {
    let (s, c) = (yaw / 2.0).sin_cos();
    Some(Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    })
}

fn planar_pose(x: f64, y: f64, z: f64, yaw: f64) -> Option<Pose> {
    Some(Pose {
        position: v3(x, y, z),
        orientation: yaw_quat(yaw),
    })
}

fn iso_pose(iso: &Iso) -> Option<Pose> {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Some(Pose {
        position: v3(t.x, t.y, t.z),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    })
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// The map as a grid of occupancy in percent (-1 unknown), INT8, the way an occupancy
/// grid is coloured ("map" colour mode in the 3D panel).
pub fn occupancy_grid(map: &OccupancyMap, unix_ns: u64) -> Grid {
    let data: Vec<u8> = map
        .occupancy
        .iter()
        .map(|p| {
            if *p < 0.0 {
                -1i8 as u8
            } else {
                (p.clamp(0.0, 1.0) * 100.0).round() as i8 as u8
            }
        })
        .collect();
    Grid {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: MAP_FRAME.into(),
        pose: planar_pose(map.origin[0], map.origin[1], 0.0, map.origin[2]),
        column_count: map.width as u32,
        cell_size: Some(Vector2 {
            x: map.resolution_m,
            y: map.resolution_m,
        }),
        row_stride: map.width as u32,
        cell_stride: 1,
        fields: vec![PackedElementField {
            name: "occupancy".into(),
            offset: 0,
            r#type: packed_element_field::NumericType::Int8 as i32,
        }],
        data: data.into(),
    }
}

/// A scan in the lidar's place on the body (`laser_pose`: x, y, yaw); a beam with no
/// return keeps its +infinity (Foxglove draws nothing for it).
pub fn laser_scan(scan: &ipc_types::LidarScan, laser_pose: [f64; 3], unix_ns: u64) -> LaserScan {
    let ranges: Vec<f64> = scan.ranges().iter().map(|r| *r as f64).collect();
    let n = ranges.len().max(1) as f64;
    let start = scan.angle_min_rad as f64;
    LaserScan {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: BASE_FRAME.into(),
        pose: planar_pose(laser_pose[0], laser_pose[1], 0.0, laser_pose[2]),
        start_angle: start,
        end_angle: start + (n - 1.0) * scan.angle_increment_rad as f64,
        ranges,
        intensities: Vec::new(),
    }
}

/// Where the trunk is in `odom`: the legged odometry the view keeps itself (the stack
/// publishes a velocity estimate, not a pose): the body velocity integrated along the IMU's
/// heading, the IMU's roll and pitch, the trunk at its standing height.
#[derive(Debug, Clone, Default)]
pub struct Odometry {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    /// Trunk orientation (w, x, y, z) from the IMU, yaw included.
    pub quat_wxyz: [f64; 4],
    last_velocity_ns: Option<u64>,
}

impl Odometry {
    pub fn new() -> Self {
        Self {
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        }
    }

    /// The IMU's orientation; a non-unit or non-finite one is ignored.
    pub fn on_orientation(&mut self, wxyz: [f32; 4]) {
        let q = wxyz.map(f64::from);
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && (norm - 1.0).abs() < 0.05) {
            return;
        }
        let q = q.map(|v| v / norm);
        self.quat_wxyz = q;
        let [w, x, y, z] = q;
        self.yaw_rad = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    }

    /// A body-frame velocity estimate at `stamp_ns` (monotonic); gaps over 0.5 s are not
    /// integrated.
    pub fn on_velocity(&mut self, vx: f64, vy: f64, stamp_ns: u64) {
        if !(vx.is_finite() && vy.is_finite()) {
            return;
        }
        if let Some(last) = self.last_velocity_ns {
            let dt = stamp_ns.saturating_sub(last) as f64 * 1e-9;
            if dt > 0.0 && dt < 0.5 {
                let (s, c) = self.yaw_rad.sin_cos();
                self.x_m += (c * vx - s * vy) * dt;
                self.y_m += (s * vx + c * vy) * dt;
            }
        }
        self.last_velocity_ns = Some(stamp_ns);
    }
}

/// `map` -> `odom` that puts `base` at the localisation's pose: pose * odom^-1, planar.
pub fn map_to_odom(pose: [f64; 3], odom: &Odometry) -> [f64; 3] {
    let yaw = pose[2] - odom.yaw_rad;
    let (s, c) = yaw.sin_cos();
    [
        pose[0] - (c * odom.x_m - s * odom.y_m),
        pose[1] - (s * odom.x_m + c * odom.y_m),
        yaw,
    ]
}

/// The robot's frames: `map` -> `odom`, `odom` -> `base`, and `base` -> every body of the
/// URDF at the joint angles `q` (hardware order).
pub fn frames(
    model: &RobotModel,
    map_odom: [f64; 3],
    odom: &Odometry,
    trunk_height_m: f64,
    q: &[f64; 12],
    unix_ns: u64,
) -> FrameTransforms {
    let t = Some(timestamp(unix_ns));
    let mut transforms = vec![
        FrameTransform {
            timestamp: t,
            parent_frame_id: MAP_FRAME.into(),
            child_frame_id: ODOM_FRAME.into(),
            translation: v3(map_odom[0], map_odom[1], 0.0),
            rotation: yaw_quat(map_odom[2]),
        },
        FrameTransform {
            timestamp: t,
            parent_frame_id: ODOM_FRAME.into(),
            child_frame_id: BASE_FRAME.into(),
            translation: v3(odom.x_m, odom.y_m, trunk_height_m),
            rotation: Some(Quaternion {
                w: odom.quat_wxyz[0],
                x: odom.quat_wxyz[1],
                y: odom.quat_wxyz[2],
                z: odom.quat_wxyz[3],
            }),
        },
    ];
    for (body, pose) in model.bodies.iter().zip(model.body_poses(q)).skip(1) {
        let p = iso_pose(&pose).expect("pose");
        transforms.push(FrameTransform {
            timestamp: t,
            parent_frame_id: BASE_FRAME.into(),
            child_frame_id: body.name.clone(),
            translation: p.position,
            rotation: p.orientation,
        });
    }
    FrameTransforms { transforms }
}

/// The robot drawn in `base`: the trunk's box and each leg as a line from the hip through
/// the knee to the foot, with the foot's sphere.
pub fn robot_body(model: &RobotModel, q: &[f64; 12], unix_ns: u64) -> SceneUpdate {
    let poses = model.body_poses(q);
    let mut cubes = Vec::new();
    for c in &model.bodies[0].collisions {
        if let Shape::Box { half_extents } = c.shape {
            cubes.push(CubePrimitive {
                pose: iso_pose(&c.origin),
                size: v3(
                    2.0 * half_extents.x,
                    2.0 * half_extents.y,
                    2.0 * half_extents.z,
                ),
                color: rgba(0.2, 0.45, 0.85, 0.9),
            });
        }
    }
    let mut lines = Vec::new();
    let mut spheres = Vec::new();
    for leg in 0..4 {
        let mut points: Vec<Point3> = model
            .leg_joints(leg)
            .iter()
            .map(|j| {
                let p = poses[j.child].translation.vector;
                Point3 {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                }
            })
            .collect();
        let foot = model.foot_position(leg, [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]]);
        points.push(Point3 {
            x: foot.x,
            y: foot.y,
            z: foot.z,
        });
        lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: planar_pose(0.0, 0.0, 0.0, 0.0),
            thickness: 0.025,
            scale_invariant: false,
            points,
            color: rgba(0.15, 0.15, 0.2, 1.0),
            colors: Vec::new(),
            indices: Vec::new(),
        });
        let d = 2.0 * model.feet[leg].radius_m;
        spheres.push(SpherePrimitive {
            pose: planar_pose(foot.x, foot.y, foot.z, 0.0),
            size: v3(d, d, d),
            color: rgba(0.1, 0.1, 0.1, 1.0),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(unix_ns)),
            frame_id: BASE_FRAME.into(),
            id: "robot".into(),
            frame_locked: true,
            cubes,
            lines,
            spheres,
            ..Default::default()
        }],
    }
}

/// The decision points (a disc of the point's radius and its name) and, when there is one,
/// the current goal (an arrow along its heading; red for a stop).
pub fn route_marks(
    decisions: &DecisionMap,
    goal: Option<&ipc_types::NavGoal>,
    unix_ns: u64,
) -> SceneUpdate {
    let t = Some(timestamp(unix_ns));
    let mut entities = Vec::new();
    for p in &decisions.points {
        let d = 2.0 * p.radius_m;
        entities.push(SceneEntity {
            timestamp: t,
            frame_id: MAP_FRAME.into(),
            id: format!("decision/{}", p.id),
            spheres: vec![SpherePrimitive {
                pose: planar_pose(p.x_m, p.y_m, 0.0, 0.0),
                size: v3(d, d, 0.02),
                color: rgba(1.0, 0.75, 0.1, 0.35),
            }],
            texts: vec![TextPrimitive {
                pose: planar_pose(p.x_m, p.y_m, 0.4, 0.0),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: rgba(0.35, 0.25, 0.0, 1.0),
                text: p.name.clone(),
            }],
            ..Default::default()
        });
    }
    if let Some(g) = goal {
        let stop = g.kind == 1;
        entities.push(SceneEntity {
            timestamp: t,
            frame_id: MAP_FRAME.into(),
            id: "goal".into(),
            arrows: vec![ArrowPrimitive {
                pose: planar_pose(g.x_m, g.y_m, 0.05, g.yaw_rad as f64),
                shaft_length: 0.5,
                shaft_diameter: 0.06,
                head_length: 0.2,
                head_diameter: 0.15,
                color: if stop {
                    rgba(0.85, 0.1, 0.1, 1.0)
                } else {
                    rgba(0.1, 0.7, 0.2, 1.0)
                },
            }],
            ..Default::default()
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// The person on the leash (simulation only): a body where they stand and the leash from
/// the trunk to their hand.
pub fn person_and_leash(truth: &ipc_types::SimTruth, unix_ns: u64) -> SceneUpdate {
    let t = Some(timestamp(unix_ns));
    if truth.person_present == 0 {
        return SceneUpdate {
            deletions: Vec::new(),
            entities: Vec::new(),
        };
    }
    let [px, py] = truth.person_position_m;
    let [rx, ry, rz] = truth.position_m;
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: t,
            frame_id: MAP_FRAME.into(),
            id: "person".into(),
            cubes: vec![CubePrimitive {
                pose: planar_pose(px, py, 0.85, 0.0),
                size: v3(0.25, 0.45, 1.7),
                color: rgba(0.55, 0.3, 0.7, 0.6),
            }],
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                pose: planar_pose(0.0, 0.0, 0.0, 0.0),
                thickness: 0.015,
                points: vec![
                    Point3 {
                        x: rx,
                        y: ry,
                        z: rz + 0.1,
                    },
                    Point3 {
                        x: px,
                        y: py,
                        z: 0.9,
                    },
                ],
                color: rgba(0.8, 0.2, 0.2, 1.0),
                ..Default::default()
            }],
            ..Default::default()
        }],
    }
}

/// The localisation's pose in `map`.
pub fn pose_in_map(pose: [f64; 3], unix_ns: u64) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: MAP_FRAME.into(),
        pose: planar_pose(pose[0], pose[1], 0.0, pose[2]),
    }
}

/// The 2-sigma ellipse of the pose's x-y covariance, in `map`, as a closed line.
pub fn covariance_ellipse(pose: [f64; 3], covariance: &[f64; 9], unix_ns: u64) -> SceneUpdate {
    let (a, b, c) = (covariance[0], covariance[1], covariance[4]);
    // Eigen-decomposition of [[a, b], [b, c]].
    let mean = 0.5 * (a + c);
    let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = ((mean + d).max(0.0), (mean - d).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - c);
    let (r1, r2) = (2.0 * l1.sqrt(), 2.0 * l2.sqrt());
    let points = (0..=32)
        .map(|i| {
            let t = i as f64 / 32.0 * std::f64::consts::TAU;
            let (ex, ey) = (r1 * t.cos(), r2 * t.sin());
            let (s, co) = angle.sin_cos();
            Point3 {
                x: pose[0] + co * ex - s * ey,
                y: pose[1] + s * ex + co * ey,
                z: 0.02,
            }
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(unix_ns)),
            frame_id: MAP_FRAME.into(),
            id: "pose_covariance".into(),
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                thickness: 0.02,
                points,
                color: rgba(0.1, 0.5, 0.9, 1.0),
                ..Default::default()
            }],
            ..Default::default()
        }],
    }
}

/// A sample of AMCL's particles in `map`, each as a pose (the 3D panel draws arrows).
pub fn particle_cloud(cloud: &ipc_types::ParticleCloud, unix_ns: u64) -> PosesInFrame {
    let n = (cloud.count as usize).min(ipc_types::PARTICLE_CLOUD_MAX);
    PosesInFrame {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: MAP_FRAME.into(),
        poses: (0..n)
            .filter_map(|i| {
                let (x, y, yaw) = (cloud.x_m[i], cloud.y_m[i], cloud.yaw_rad[i]);
                (x.is_finite() && y.is_finite() && yaw.is_finite())
                    .then(|| planar_pose(x as f64, y as f64, 0.03, yaw as f64))
                    .flatten()
            })
            .collect(),
    }
}

/// How a path is drawn: the route thin and blue on the floor, the chosen trajectory thicker
/// and orange just above it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathStyle {
    Route,
    Trajectory,
}

/// A planner path in `map` as a line on the floor; an empty path draws nothing (and so
/// clears the last one).
pub fn path_line(path: &ipc_types::Path2D, style: PathStyle, unix_ns: u64) -> SceneUpdate {
    let (id, z, thickness, color) = match style {
        PathStyle::Route => ("route", 0.015, 0.03, rgba(0.2, 0.45, 1.0, 0.9)),
        PathStyle::Trajectory => ("trajectory", 0.03, 0.05, rgba(1.0, 0.55, 0.0, 1.0)),
    };
    let points: Vec<Point3> = path
        .points()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| Point3 {
            x: x as f64,
            y: y as f64,
            z,
        })
        .collect();
    let lines = if points.len() >= 2 {
        vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: planar_pose(0.0, 0.0, 0.0, 0.0),
            thickness,
            points,
            color,
            ..Default::default()
        }]
    } else {
        Vec::new()
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(unix_ns)),
            frame_id: MAP_FRAME.into(),
            id: id.into(),
            lines,
            ..Default::default()
        }],
    }
}
