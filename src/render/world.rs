//! A scene's draw list: the robot's link visuals posed by the physics world, the table, the
//! floor and the settled objects, with instance ids, and the scene's camera in the
//! renderer's convention.
//!
//! Ids: the table (top and legs) is [`ID_TABLE`], every robot visual [`ID_ROBOT`], the
//! floor [`ID_FLOOR`], and object `k` of the world's placement order (the order of
//! [`World::from_scene`]'s [`PlacedObject`]s) is `FIRST_OBJECT_ID + k`.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};

use super::camera::Camera;
use super::error::RenderError;
use super::primitives::{box_mesh, capsule_mesh, cylinder_mesh, sphere_mesh};
use super::renderer::Renderer;
use super::scene::{DrawItem, Lighting, MeshId, RenderScene};
use super::{FIRST_OBJECT_ID, ID_FLOOR, ID_ROBOT, ID_TABLE};
use crate::assets::{self, Geometry, ObjectLibrary, RobotModel};
use crate::scene::{self, Scene};
use crate::sim::{PlacedObject, World, WorldConfig};

/// Segments around of robot cylinders, spheres and capsules.
const LINK_SEGMENTS: u32 = 32;
/// Colour of robot visuals that give none (linear RGBA).
const DEFAULT_ROBOT_RGBA: [f32; 4] = [0.55, 0.55, 0.57, 1.0];
/// Floor colour (linear RGBA) and half size (m).
const FLOOR_RGBA: [f32; 4] = [0.22, 0.22, 0.23, 1.0];
const FLOOR_HALF_M: f32 = 4.0;
/// Table leg side (m) and inset from the top's edges (m).
const LEG_SIDE_M: f64 = 0.05;
const LEG_INSET_M: f64 = 0.04;

/// The renderer's camera for a scene camera. Both use the OpenCV frame (x right, y down,
/// z forward; `world_from_camera` maps camera to world) and the same [`crate::scene::Intrinsics`] (pixel
/// centres at integer coordinates; [`scene::Camera::intrinsics`] converts the scene file's).
pub fn camera_from_scene(camera: &scene::Camera) -> Camera {
    Camera {
        intrinsics: camera.intrinsics(),
        world_from_camera: camera.world_from_camera(),
    }
}

/// One object of a rendered scene.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    /// Instance id in [`super::Frame::ids`].
    pub instance_id: u32,
    /// Object class id.
    pub class_id: String,
    /// The object's name in the world (`<class>_<k>`).
    pub name: String,
    /// Index of the object in the [`World`].
    pub world_index: usize,
}

/// One robot visual: the link it belongs to, its pose in the link, its uploaded mesh.
#[derive(Clone, Debug)]
struct RobotVisual {
    link: String,
    link_from_shape: Isometry3<f64>,
    mesh: MeshId,
}

/// The meshes of one scene uploaded to a [`Renderer`]; [`Self::render_scene`] poses them
/// from a [`World`] for each frame.
#[derive(Clone, Debug)]
pub struct SceneMeshes {
    robot: Vec<RobotVisual>,
    fixed: Vec<DrawItem>,
    objects: Vec<(SceneObject, Vec<MeshId>)>,
    /// Robot links the world does not know (their visuals are not drawn).
    pub missing_links: Vec<String>,
    /// The lights.
    pub lighting: Lighting,
}

fn setup_err(file: impl std::fmt::Display, e: impl std::fmt::Display) -> RenderError {
    RenderError::Setup {
        file: file.to_string(),
        message: e.to_string(),
    }
}

impl SceneMeshes {
    /// Uploads the scene's table and floor, the robot's visuals (primitives as meshes, mesh
    /// files through [`assets::load_mesh_file`] with their scale baked in, URDF colours on
    /// meshes without their own texture) and every placed object's visual meshes.
    pub fn upload(
        renderer: &mut Renderer,
        scene: &Scene,
        robot: &RobotModel,
        placed: &[PlacedObject],
        world: &World,
    ) -> Result<Self, RenderError> {
        let fixed = upload_fixed(renderer, scene)?;
        let (robot_visuals, missing_links) = upload_robot(renderer, robot, world)?;
        let objects = upload_objects(renderer, placed)?;
        Ok(Self {
            robot: robot_visuals,
            fixed,
            objects,
            missing_links,
            lighting: Lighting::default(),
        })
    }

    /// The objects, in id order.
    pub fn objects(&self) -> impl Iterator<Item = &SceneObject> {
        self.objects.iter().map(|(o, _)| o)
    }

    /// The draw list of the world's current state: robot links at the world's link poses,
    /// objects at their poses (objects the world no longer has are skipped).
    pub fn render_scene(&self, world: &World) -> RenderScene {
        let mut items = self.fixed.clone();
        let mut link_pose: BTreeMap<&str, Option<Isometry3<f64>>> = BTreeMap::new();
        for v in &self.robot {
            let pose = *link_pose
                .entry(v.link.as_str())
                .or_insert_with(|| world.link_pose(&v.link));
            if let Some(world_from_link) = pose {
                items.push(DrawItem::new(
                    v.mesh,
                    world_from_link * v.link_from_shape,
                    ID_ROBOT,
                ));
            }
        }
        for (o, meshes) in &self.objects {
            if let Some(pose) = world.object_pose(o.world_index) {
                for &m in meshes {
                    items.push(DrawItem::new(m, pose, o.instance_id));
                }
            }
        }
        RenderScene {
            items,
            lighting: self.lighting,
        }
    }
}

/// Uploads the floor and the table (top slab and four legs) and returns their draw items.
fn upload_fixed(renderer: &mut Renderer, scene: &Scene) -> Result<Vec<DrawItem>, RenderError> {
    let mut fixed = Vec::new();
    // Floor: a thin slab whose top is z = 0.
    let floor = renderer.upload_mesh(&box_mesh(
        [2.0 * FLOOR_HALF_M, 2.0 * FLOOR_HALF_M, 0.02],
        FLOOR_RGBA,
    ))?;
    fixed.push(DrawItem::new(
        floor,
        Isometry3::translation(0.0, 0.0, -0.01),
        ID_FLOOR,
    ));
    // Table: the top slab and four legs down to the floor.
    let t = &scene.table;
    let c = t.color.linear_f32();
    let rgba = [c[0], c[1], c[2], 1.0];
    let top = renderer.upload_mesh(&box_mesh(
        [
            t.size_xy_m[0] as f32,
            t.size_xy_m[1] as f32,
            t.thickness_m as f32,
        ],
        rgba,
    ))?;
    let [cx, cy] = t.center_xy_m;
    fixed.push(DrawItem::new(
        top,
        Isometry3::translation(cx, cy, t.top_height_m - 0.5 * t.thickness_m),
        ID_TABLE,
    ));
    let leg_h = t.top_height_m - t.thickness_m;
    if leg_h > 1e-3 {
        let leg = renderer.upload_mesh(&box_mesh(
            [LEG_SIDE_M as f32, LEG_SIDE_M as f32, leg_h as f32],
            rgba.map(|v| v * 0.8),
        ))?;
        let dx = 0.5 * t.size_xy_m[0] - LEG_INSET_M - 0.5 * LEG_SIDE_M;
        let dy = 0.5 * t.size_xy_m[1] - LEG_INSET_M - 0.5 * LEG_SIDE_M;
        if dx > 0.0 && dy > 0.0 {
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                fixed.push(DrawItem::new(
                    leg,
                    Isometry3::translation(cx + sx * dx, cy + sy * dy, 0.5 * leg_h),
                    ID_TABLE,
                ));
            }
        }
    }
    Ok(fixed)
}

/// Uploads the visuals of the robot's links that the world has (mesh files once per file,
/// scale and colour for the renderer's life); returns them and the links the world lacks.
fn upload_robot(
    renderer: &mut Renderer,
    robot: &RobotModel,
    world: &World,
) -> Result<(Vec<RobotVisual>, Vec<String>), RenderError> {
    let mut robot_visuals = Vec::new();
    let mut missing_links = Vec::new();
    for link in &robot.links {
        if link.visuals.is_empty() {
            continue;
        }
        if world.link_pose(&link.name).is_none() {
            missing_links.push(link.name.clone());
            continue;
        }
        for shape in &link.visuals {
            let meshes = upload_shape(renderer, shape)?;
            for mesh in meshes {
                robot_visuals.push(RobotVisual {
                    link: link.name.clone(),
                    link_from_shape: shape.link_from_shape,
                    mesh,
                });
            }
        }
    }
    Ok((robot_visuals, missing_links))
}

/// Uploads the mesh files of every visual of `robot` that the renderer does not hold yet.
/// A benchmark run calls this before its per-episode mark ([`Renderer::mesh_count`]), so the
/// robot's meshes survive [`Renderer::truncate_meshes`] and are loaded and uploaded once per
/// renderer, not once per episode.
pub fn keep_robot_meshes(renderer: &mut Renderer, robot: &RobotModel) -> Result<(), RenderError> {
    for shape in robot.links.iter().flat_map(|l| &l.visuals) {
        if matches!(shape.geometry, Geometry::Mesh { .. }) {
            upload_shape(renderer, shape)?;
        }
    }
    Ok(())
}

/// Uploads one visual shape of a robot link: a primitive as a mesh, a mesh file with its
/// scale baked in (the URDF colour on meshes without their own texture), reusing the
/// renderer's meshes of a file, scale and colour already uploaded.
fn upload_shape(
    renderer: &mut Renderer,
    shape: &assets::Shape,
) -> Result<Vec<MeshId>, RenderError> {
    let rgba = shape.color_rgba.unwrap_or(DEFAULT_ROBOT_RGBA);
    Ok(match &shape.geometry {
        Geometry::Box { size_m } => {
            let s: Vector3<f32> = size_m.cast();
            vec![renderer.upload_mesh(&box_mesh([s.x, s.y, s.z], rgba))?]
        }
        Geometry::Cylinder { radius_m, length_m } => vec![renderer.upload_mesh(&cylinder_mesh(
            *radius_m as f32,
            *length_m as f32,
            LINK_SEGMENTS,
            rgba,
        ))?],
        Geometry::Capsule { radius_m, length_m } => vec![renderer.upload_mesh(&capsule_mesh(
            *radius_m as f32,
            *length_m as f32,
            LINK_SEGMENTS,
            rgba,
        ))?],
        Geometry::Sphere { radius_m } => {
            vec![renderer.upload_mesh(&sphere_mesh(*radius_m as f32, LINK_SEGMENTS, rgba))?]
        }
        Geometry::Mesh { path, scale } => {
            let key = (
                path.clone(),
                [scale.x, scale.y, scale.z].map(f64::to_bits),
                shape.color_rgba.map(|c| c.map(f32::to_bits)),
            );
            if let Some(ids) = renderer.file_meshes(&key) {
                ids
            } else {
                let loaded =
                    assets::load_mesh_file(path).map_err(|e| setup_err(path.display(), e))?;
                let s: Vector3<f32> = scale.cast();
                let mut ids = Vec::new();
                for mut m in loaded {
                    m.transform(&Matrix4::new_nonuniform_scaling(&s));
                    // STL has no material; OBJ meshes keep theirs unless the
                    // URDF gives a colour and the mesh has no texture.
                    if m.material.texture.is_none() && shape.color_rgba.is_some() {
                        m.material.base_color_linear = rgba;
                    }
                    if m.indices.is_empty() {
                        continue;
                    }
                    ids.push(renderer.upload_mesh(&m)?);
                }
                renderer.keep_file_meshes(key, ids.clone());
                ids
            }
        }
    })
}

/// Uploads every placed object's visual meshes; ids follow placement order.
fn upload_objects(
    renderer: &mut Renderer,
    placed: &[PlacedObject],
) -> Result<Vec<(SceneObject, Vec<MeshId>)>, RenderError> {
    let mut objects = Vec::with_capacity(placed.len());
    for (k, p) in placed.iter().enumerate() {
        let mut ids = Vec::with_capacity(p.instance.visual.len());
        for m in &p.instance.visual {
            ids.push(renderer.upload_mesh(m)?);
        }
        objects.push((
            SceneObject {
                instance_id: FIRST_OBJECT_ID + k as u32,
                class_id: p.class_id.clone(),
                name: p.name.clone(),
                world_index: p.index,
            },
            ids,
        ));
    }
    Ok(objects)
}

/// A scene made ready to render: its settled world, its placed objects and their meshes on
/// one renderer.
pub struct SceneSetup {
    /// The physics world after settling.
    pub world: World,
    /// The placed objects (placement order = id order).
    pub placed: Vec<PlacedObject>,
    /// The uploaded meshes.
    pub meshes: SceneMeshes,
}

impl SceneSetup {
    /// Builds and settles the scene's world for `seed` ([`World::from_scene`] with the
    /// default [`WorldConfig`]), loads the robot (with [`crate::assets::scene_package_path`]) and uploads
    /// everything to `renderer`.
    pub fn new(
        renderer: &mut Renderer,
        scene: &Scene,
        lib: &ObjectLibrary,
        seed: u64,
    ) -> Result<Self, RenderError> {
        let (world, placed) = World::from_scene(scene, lib, seed, WorldConfig::default())
            .map_err(|e| setup_err(scene.source.display(), e))?;
        let robot = assets::load_robot(&scene.robot_urdf, &assets::scene_package_path(scene))
            .map_err(|e| setup_err(scene.robot_urdf.display(), e))?;
        let meshes = SceneMeshes::upload(renderer, scene, &robot, &placed, &world)?;
        Ok(Self {
            world,
            placed,
            meshes,
        })
    }

    /// The draw list of the world's current state.
    pub fn render_scene(&self) -> RenderScene {
        self.meshes.render_scene(&self.world)
    }
}

/// Pose as JSON: `position_m`, `quaternion_xyzw`, and the row-major 4x4 `matrix`.
pub fn pose_json(pose: &Isometry3<f64>) -> serde_json::Value {
    let t: Translation3<f64> = pose.translation;
    let q: UnitQuaternion<f64> = pose.rotation;
    let m = pose.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| m[(r, c)]).collect())
        .collect();
    serde_json::json!({
        "position_m": [t.x, t.y, t.z],
        "quaternion_xyzw": [q.i, q.j, q.k, q.w],
        "matrix": rows,
    })
}
