//! What to draw: mesh instances with poses and ids, and the lights.

use nalgebra::{Isometry3, Vector3};

/// Handle of a mesh uploaded to one [`Renderer`](super::Renderer).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshId(pub u32);

/// One mesh instance to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawItem {
    /// A mesh uploaded with [`super::Renderer::upload_mesh`].
    pub mesh: MeshId,
    /// Pose of the mesh frame in the world.
    pub world_from_mesh: Isometry3<f64>,
    /// Uniform scale applied in the mesh frame before the pose (1.0 = as uploaded).
    pub scale: f64,
    /// Instance id written to the id image (see the module's id convention).
    pub instance_id: u32,
    /// Replaces the mesh material's linear base colour when set (instance colour variation).
    pub color_override_linear: Option<[f32; 4]>,
}

impl DrawItem {
    /// An item at a pose with scale 1 and the mesh's own colour.
    pub fn new(mesh: MeshId, world_from_mesh: Isometry3<f64>, instance_id: u32) -> Self {
        Self {
            mesh,
            world_from_mesh,
            scale: 1.0,
            instance_id,
            color_override_linear: None,
        }
    }
}

/// Scene lighting: one directional key light (casting shadows) plus hemisphere ambient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction from the scene towards the key light in world coordinates (need not be
    /// unit length; world z is up).
    pub to_key_light_world: Vector3<f64>,
    /// Key light colour (linear RGB) times intensity.
    pub key_color_linear: [f32; 3],
    /// Ambient light from above (linear RGB), for normals pointing along world +z.
    pub sky_color_linear: [f32; 3],
    /// Ambient light from below (linear RGB), for normals pointing along world -z.
    pub ground_color_linear: [f32; 3],
    /// Blinn-Phong specular strength (0 = matte).
    pub specular_strength: f32,
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Whether the key light casts shadows.
    pub shadows: bool,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            to_key_light_world: Vector3::new(0.35, -0.25, 1.0),
            key_color_linear: [0.85, 0.82, 0.78],
            sky_color_linear: [0.32, 0.34, 0.38],
            ground_color_linear: [0.12, 0.11, 0.10],
            specular_strength: 0.25,
            shininess: 32.0,
            shadows: true,
        }
    }
}

impl Lighting {
    /// The default lights with the key light moved to `azimuth_rad` / `elevation_rad` (world
    /// frame, z up) and its colour scaled by `gain`: the seeded light settings of dataset
    /// views.
    pub fn key_at(azimuth_rad: f64, elevation_rad: f64, gain: f32) -> Self {
        let mut lighting = Lighting {
            to_key_light_world: Vector3::new(
                elevation_rad.cos() * azimuth_rad.cos(),
                elevation_rad.cos() * azimuth_rad.sin(),
                elevation_rad.sin(),
            ),
            ..Lighting::default()
        };
        lighting.key_color_linear = lighting.key_color_linear.map(|c| c * gain);
        lighting
    }
}

/// Everything one frame draws.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderScene {
    /// Mesh instances.
    pub items: Vec<DrawItem>,
    /// Lights.
    pub lighting: Lighting,
}
