//! Collision model for planning (parry3d): the robot's URDF collision primitives posed by
//! forward kinematics, against the table box and the objects' convex pieces at their
//! settled poses, with self-collision between links more than two joints apart.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;

use crate::assets::{Geometry, JointKind, Link, RobotModel};

use super::error::GraspError;
use super::kinematics::Arm;

/// What an obstacle is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ObstacleId {
    /// The table top.
    Table,
    /// Object `i` of the world.
    Object(usize),
}

/// A robot link with collision geometry, and how to pose it.
#[derive(Clone, Debug)]
struct RobotLink {
    name: String,
    /// Index in `Chain::link_names` of the chain link it hangs from.
    chain_index: usize,
    /// `chain_link_from_link` (identity for chain links; the finger joint at the planning
    /// opening for fingers).
    chain_link_from_link: Isometry3<f64>,
    /// Movable joints from the root to this link (for adjacency).
    depth: usize,
    /// Whether this link hangs off the chain by its own movable joint (a finger).
    branch: bool,
    shapes: Vec<(Isometry3<f64>, SharedShape)>,
    /// Each shape's pose in its chain link's frame (`chain_link_from_link * link_from_shape`),
    /// precomputed in parry's type.
    chain_from_shapes: Vec<Pose>,
    /// Part of the gripper (at or beyond the flange): may touch the target at the grasp.
    gripper: bool,
}

/// One obstacle shape.
#[derive(Clone)]
struct Obstacle {
    id: ObstacleId,
    pose: Pose,
    shape: SharedShape,
    aabb: Aabb,
}

/// The first collision found by [`CollisionModel::check`].
#[derive(Clone, Debug, PartialEq)]
pub struct Hit {
    /// The robot link.
    pub link: String,
    /// The obstacle, or `None` for a self-collision.
    pub obstacle: Option<ObstacleId>,
    /// The other robot link of a self-collision.
    pub other_link: Option<String>,
}

/// Robot geometry plus static obstacles.
#[derive(Clone)]
pub struct CollisionModel {
    links: Vec<RobotLink>,
    obstacles: Vec<Obstacle>,
    /// Broad phase: per obstacle id, the union of its shapes' bounds and the range of its
    /// shapes in `obstacles` (shapes of one id are kept together).
    groups: Vec<(ObstacleId, Aabb, std::ops::Range<usize>)>,
    /// Index pairs into `links` checked for self-collision.
    self_pairs: Vec<(usize, usize)>,
    /// Clearance demanded from obstacles (m).
    pub margin_m: f64,
    /// Width between the finger pads assumed while planning (m).
    finger_opening_m: f64,
    world_from_base: Isometry3<f64>,
}

pub(crate) fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn shape_of(g: &Geometry) -> Option<(Isometry3<f64>, SharedShape)> {
    // parry's cylinders and capsules run along y; URDF's along z.
    let z_from_y = Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    match g {
        Geometry::Box { size_m } => Some((
            Isometry3::identity(),
            SharedShape::cuboid(
                (size_m.x / 2.0) as f32,
                (size_m.y / 2.0) as f32,
                (size_m.z / 2.0) as f32,
            ),
        )),
        Geometry::Cylinder { radius_m, length_m } => Some((
            z_from_y,
            SharedShape::cylinder((length_m / 2.0) as f32, *radius_m as f32),
        )),
        Geometry::Capsule { radius_m, length_m } => Some((
            Isometry3::identity(),
            SharedShape::capsule_z((length_m / 2.0) as f32, *radius_m as f32),
        )),
        Geometry::Sphere { radius_m } => {
            Some((Isometry3::identity(), SharedShape::ball(*radius_m as f32)))
        }
        Geometry::Mesh { .. } => None,
    }
}

fn aabb_overlap(a: &Aabb, b: &Aabb, margin: f32) -> bool {
    a.mins.x <= b.maxs.x + margin
        && b.mins.x <= a.maxs.x + margin
        && a.mins.y <= b.maxs.y + margin
        && b.mins.y <= a.maxs.y + margin
        && a.mins.z <= b.maxs.z + margin
        && b.mins.z <= a.maxs.z + margin
}

fn closer_than(p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape, margin: f32) -> bool {
    if margin <= 0.0 {
        return parry3d::query::intersection_test(p1, s1.as_ref(), p2, s2.as_ref())
            .map(|r| r.intersecting)
            .unwrap_or(false);
    }
    parry3d::query::distance(p1, s1.as_ref(), p2, s2.as_ref())
        .map(|d| d.distance < margin)
        .unwrap_or(false)
}

/// A link's collision primitives in its own frame (meshes skipped).
fn link_shapes(link: &Link) -> Vec<(Isometry3<f64>, SharedShape)> {
    link.collisions
        .iter()
        .filter_map(|s| shape_of(&s.geometry).map(|(a, sh)| (s.link_from_shape * a, sh)))
        .collect()
}

/// Self-collision pairs: links more than two movable joints apart along the tree (two links
/// on branches, such as the fingers, count as two apart).
fn self_collision_pairs(links: &[RobotLink]) -> Vec<(usize, usize)> {
    let mut self_pairs = Vec::new();
    for a in 0..links.len() {
        for b in a + 1..links.len() {
            let (la, lb) = (&links[a], &links[b]);
            let hops = if la.branch && lb.branch {
                2
            } else {
                la.depth.abs_diff(lb.depth)
            };
            if hops > 2 {
                self_pairs.push((a, b));
            }
        }
    }
    self_pairs
}

impl CollisionModel {
    /// The robot's collision primitives (mesh collisions are skipped: the bundled robot has
    /// none) for `arm`, fingers held at `finger_opening_m` between the pads, no obstacles
    /// yet.
    pub fn new(
        model: &RobotModel,
        arm: &Arm,
        finger_opening_m: f64,
        margin_m: f64,
    ) -> Result<CollisionModel, GraspError> {
        let chain = arm.chain();
        let names: Vec<String> = chain.link_names().iter().map(|s| s.to_string()).collect();
        let joints = chain.all_joint_names();
        let flange_index = names
            .iter()
            .position(|n| n == arm.flange_link())
            .unwrap_or(names.len().saturating_sub(1));
        let mut depth_of = Vec::new();
        let mut d = 0;
        for j in &joints {
            if model.joint(j).is_some_and(|j| j.kind != JointKind::Fixed) {
                d += 1;
            }
            depth_of.push(d);
        }
        let mut links = Vec::new();
        for (i, n) in names.iter().enumerate() {
            let Some(link) = model.link(n) else { continue };
            let shapes = link_shapes(link);
            if !shapes.is_empty() {
                links.push(RobotLink {
                    name: n.clone(),
                    chain_index: i,
                    chain_link_from_link: Isometry3::identity(),
                    depth: depth_of[i],
                    branch: false,
                    shapes,
                    chain_from_shapes: Vec::new(),
                    gripper: i >= flange_index,
                });
            }
            // Links hanging off this chain link but not on the chain (fingers, gripper
            // parts), one or more joints deep.
            let mut stack: Vec<(String, Isometry3<f64>, usize, bool)> =
                vec![(n.clone(), Isometry3::identity(), depth_of[i], false)];
            while let Some((parent, from, depth, branch)) = stack.pop() {
                for j in model.child_joints(&parent) {
                    if names.contains(&j.child) {
                        continue;
                    }
                    let (q, movable) = match j.kind {
                        JointKind::Prismatic => {
                            let (lo, hi) =
                                j.limit.map(|l| (l.lower, l.upper)).unwrap_or((0.0, 0.0));
                            ((finger_opening_m / 2.0).clamp(lo, hi), true)
                        }
                        JointKind::Revolute | JointKind::Continuous => (0.0, true),
                        JointKind::Fixed => (0.0, false),
                    };
                    let pose = from * j.parent_from_child(q);
                    let depth = depth + usize::from(movable);
                    let branch = branch || movable;
                    if let Some(child) = model.link(&j.child) {
                        let shapes = link_shapes(child);
                        if !shapes.is_empty() {
                            links.push(RobotLink {
                                name: j.child.clone(),
                                chain_index: i,
                                chain_link_from_link: pose,
                                depth,
                                branch,
                                shapes,
                                chain_from_shapes: Vec::new(),
                                gripper: i >= flange_index,
                            });
                        }
                    }
                    stack.push((j.child.clone(), pose, depth, branch));
                }
            }
        }
        for l in &mut links {
            l.chain_from_shapes = l
                .shapes
                .iter()
                .map(|(link_from_shape, _)| to_pose(&(l.chain_link_from_link * link_from_shape)))
                .collect();
        }
        let self_pairs = self_collision_pairs(&links);
        Ok(CollisionModel {
            links,
            obstacles: Vec::new(),
            groups: Vec::new(),
            self_pairs,
            margin_m,
            finger_opening_m,
            world_from_base: arm.world_from_base(),
        })
    }

    /// The finger opening assumed for planning (m).
    pub fn finger_opening_m(&self) -> f64 {
        self.finger_opening_m
    }

    /// The same model (obstacles and margin) with the fingers held at `finger_opening_m`.
    pub fn with_finger_opening(
        &self,
        model: &RobotModel,
        arm: &Arm,
        finger_opening_m: f64,
    ) -> Result<CollisionModel, GraspError> {
        let robot = CollisionModel::new(model, arm, finger_opening_m, self.margin_m)?;
        Ok(CollisionModel {
            obstacles: self.obstacles.clone(),
            groups: self.groups.clone(),
            ..robot
        })
    }

    /// Adds the table: a box of `size_xy_m` centred at `center_xy_m` whose top is at
    /// `top_height_m`, `thickness_m` thick.
    pub fn add_table(
        &mut self,
        center_xy_m: [f64; 2],
        size_xy_m: [f64; 2],
        top_height_m: f64,
        thickness_m: f64,
    ) {
        let iso = Isometry3::translation(
            center_xy_m[0],
            center_xy_m[1],
            top_height_m - thickness_m / 2.0,
        );
        let shape = SharedShape::cuboid(
            (size_xy_m[0] / 2.0) as f32,
            (size_xy_m[1] / 2.0) as f32,
            (thickness_m / 2.0) as f32,
        );
        self.push(ObstacleId::Table, &iso, shape);
    }

    /// Adds object `index`'s convex pieces (object-frame points) at `world_from_object`.
    /// Pieces that span no volume are skipped.
    pub fn add_object(
        &mut self,
        index: usize,
        pieces: &[Vec<[f32; 3]>],
        world_from_object: &Isometry3<f64>,
    ) {
        for p in pieces {
            let pts: Vec<Vector> = p.iter().map(|v| Vector::new(v[0], v[1], v[2])).collect();
            if let Some(shape) = SharedShape::convex_hull(&pts) {
                self.push(ObstacleId::Object(index), world_from_object, shape);
            }
        }
    }

    fn push(&mut self, id: ObstacleId, iso: &Isometry3<f64>, shape: SharedShape) {
        let pose = to_pose(iso);
        let aabb = shape.compute_aabb(&pose);
        // Keep the shapes of one id together (after the last shape of that id).
        let at = self
            .obstacles
            .iter()
            .rposition(|o| o.id == id)
            .map_or(self.obstacles.len(), |i| i + 1);
        self.obstacles.insert(
            at,
            Obstacle {
                id,
                pose,
                shape,
                aabb,
            },
        );
        self.regroup();
    }

    /// Rebuilds the broad-phase groups from `obstacles`.
    fn regroup(&mut self) {
        self.groups.clear();
        for (i, o) in self.obstacles.iter().enumerate() {
            match self.groups.last_mut() {
                Some((id, aabb, range)) if *id == o.id => {
                    *aabb = aabb.merged(&o.aabb);
                    range.end = i + 1;
                }
                _ => self.groups.push((o.id, o.aabb, i..i + 1)),
            }
        }
    }

    /// Removes every obstacle of `id`.
    pub fn remove(&mut self, id: ObstacleId) {
        self.obstacles.retain(|o| o.id != id);
        self.regroup();
    }

    /// World poses (and bounds) of every collision shape of the robot at `q`, per link.
    fn robot_shapes(&self, arm: &Arm, q: &[f64]) -> Result<Vec<Vec<(Pose, Aabb)>>, GraspError> {
        let base_from_links = arm.chain().base_from_links(q)?;
        // Each chain link's world pose once, in parry's type (several links hang off one).
        let mut world_from_chain: Vec<Option<Pose>> = vec![None; base_from_links.len()];
        let mut out = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let Some(b) = base_from_links.get(l.chain_index) else {
                out.push(Vec::new());
                continue;
            };
            let w = *world_from_chain[l.chain_index]
                .get_or_insert_with(|| to_pose(&(self.world_from_base * b)));
            out.push(
                l.chain_from_shapes
                    .iter()
                    .zip(&l.shapes)
                    .map(|(chain_from_shape, (_, shape))| {
                        let pose = w * *chain_from_shape;
                        let aabb = shape.compute_aabb(&pose);
                        (pose, aabb)
                    })
                    .collect(),
            );
        }
        Ok(out)
    }

    /// The first collision of the robot at `q` with an obstacle not in `ignore` (within
    /// [`CollisionModel::margin_m`]) or with itself; `None` when free. Links at most one
    /// joint from the root never count against the table they stand on. With
    /// `gripper_may_touch`, gripper links may touch that obstacle (the target at the grasp).
    pub fn check(
        &self,
        arm: &Arm,
        q: &[f64],
        ignore: &[ObstacleId],
        gripper_may_touch: Option<ObstacleId>,
    ) -> Result<Option<Hit>, GraspError> {
        let shapes = self.robot_shapes(arm, q)?;
        let margin = self.margin_m as f32;
        // Broad phase: each link's bounds (the union of its shapes').
        let link_aabbs: Vec<Option<Aabb>> = shapes
            .iter()
            .map(|posed| posed.iter().map(|(_, a)| *a).reduce(|a, b| a.merged(&b)))
            .collect();
        for (li, posed) in shapes.iter().enumerate() {
            let link = &self.links[li];
            let Some(link_aabb) = &link_aabbs[li] else {
                continue;
            };
            for (id, group_aabb, range) in &self.groups {
                if ignore.contains(id)
                    || (*id == ObstacleId::Table && link.depth <= 1)
                    || (link.gripper && gripper_may_touch == Some(*id))
                    || !aabb_overlap(link_aabb, group_aabb, margin)
                {
                    continue;
                }
                for o in &self.obstacles[range.clone()] {
                    for (k, (pose, aabb)) in posed.iter().enumerate() {
                        let shape = &link.shapes[k].1;
                        if aabb_overlap(aabb, &o.aabb, margin)
                            && closer_than(pose, shape, &o.pose, &o.shape, margin)
                        {
                            return Ok(Some(Hit {
                                link: link.name.clone(),
                                obstacle: Some(o.id),
                                other_link: None,
                            }));
                        }
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            let (Some(la), Some(lb)) = (&link_aabbs[a], &link_aabbs[b]) else {
                continue;
            };
            if !aabb_overlap(la, lb, 0.0) {
                continue;
            }
            for (ka, (pa, aa)) in shapes[a].iter().enumerate() {
                for (kb, (pb, ab)) in shapes[b].iter().enumerate() {
                    let sa = &self.links[a].shapes[ka].1;
                    let sb = &self.links[b].shapes[kb].1;
                    if aabb_overlap(aa, ab, 0.0) && closer_than(pa, sa, pb, sb, 0.0) {
                        return Ok(Some(Hit {
                            link: self.links[a].name.clone(),
                            obstacle: None,
                            other_link: Some(self.links[b].name.clone()),
                        }));
                    }
                }
            }
        }
        Ok(None)
    }

    /// Whether `q` is free of collisions (see [`CollisionModel::check`]); errors count as
    /// collisions.
    pub fn is_free(&self, arm: &Arm, q: &[f64], ignore: &[ObstacleId]) -> bool {
        matches!(self.check(arm, q, ignore, None), Ok(None))
    }
}
