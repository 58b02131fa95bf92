//! Offscreen rendering with wgpu: adapter selection, one multisampled pass that writes colour,
//! instance ids and depth, shadow mapping, readback with row padding, object crops and batched
//! rendering of many small views for datasets.
//!
//! # Conventions
//! - **Camera frame** (OpenCV): x right, y down, z forward; intrinsics `fx, fy, cx, cy` in
//!   pixels with pixel centres at integer coordinates (pixel `(0, 0)` covers `[-0.5, 0.5]²`).
//!   `world_from_camera` maps camera coordinates to world coordinates (world z up).
//! - **Instance ids** ([`Frame::ids`]): [`ID_BACKGROUND`] = 0 (nothing drawn), [`ID_TABLE`] = 1,
//!   [`ID_ROBOT`] = 2 (every robot link and the gripper), [`ID_FLOOR`] = 3, ids 4..=15 are
//!   reserved, and objects use [`FIRST_OBJECT_ID`] = 16 upward. Several draw items may share one
//!   id (an object made of several meshes). Ids must be below 2^24 (they travel through a
//!   32-bit float attachment under multisampling, see below).
//! - **Depth** ([`Frame::depth_m`]): camera z (distance along the optical axis, not the ray
//!   length) in metres, **0.0 where nothing was drawn** (background, beyond the far plane).
//!   The 16-bit depth PNG stores millimetres with 0 = no depth.
//! - **Sampling**: the pass is 4x multisampled. Colour is resolved by the hardware (box filter
//!   over the samples). Ids and depth are resolved by a small fullscreen pass (`textureLoad`
//!   on the multisampled textures): a pixel's id is the id covering most of its 4 samples
//!   (ties go to the nearer surface), so ids never blend at edges and a pixel belongs to an
//!   object when about its centre does; its depth is the mean depth-buffer value over the
//!   samples of that id, made metric (on a plane: the exact depth at the pixel centre).
//!   With [`RenderConfig::msaa_samples`] = 1 the main pass writes the final `R32Uint` ids and
//!   metric depth (camera z of the interpolated surface point) itself and no resolve runs; a
//!   pixel then belongs to the surface covering its centre.
//!
//! # Passes (one submission per frame)
//! 1. Shadow: depth-only pass from the key light (orthographic, fitted to the scene bounds)
//!    into a shadow atlas (one tile per view in batch rendering).
//! 2. Main (4x MSAA): colour (`Rgba8UnormSrgb`, resolved), id (`R32Float`, exact integers),
//!    depth (`Depth32Float`). Lambert + Blinn-Phong key light with 2x2 PCF shadows (the
//!    shadow-map position is projected per vertex), hemisphere ambient, base colour times an
//!    optional sRGB texture (mipmapped). Meshes without a texture draw with a pipeline that
//!    skips the texture sample (a CPU adapter would otherwise run it masked). With one
//!    sample: colour, id (`R32Uint`) and metric depth (`R32Float`) are final here.
//! 3. Resolve (4x only): ids (sample majority) into `R32Uint`, depth into `R32Float` metres.
//! 4. Copies into mappable buffers with 256-byte row padding ([`ReadbackLayout`]).

mod batch;
mod camera;
mod crops;
mod device;
mod error;
mod font;
mod frame;
mod gallery;
pub mod perf;
mod primitives;
mod readback;
mod renderer;
mod scene;
mod world;

pub use batch::{BatchConfig, BatchOutput, BatchView, ViewSampling};
pub use camera::{Camera, Intrinsics, camera_json};
pub use crops::{Crop, CropConfig, CropMode, crops_from_frame};
pub use device::{AdapterChoice, adapter_summary, list_adapters};
pub use error::RenderError;
pub use frame::{Frame, id_colour};
pub use gallery::{GalleryEntry, contact_sheet, family_entries, gallery_entries};
pub use primitives::{box_mesh, capsule_mesh, cylinder_mesh, sphere_mesh};
pub use readback::ReadbackLayout;
pub use renderer::{DEFAULT_LOD_ERROR_MM, RenderConfig, RenderTimings, Renderer};
pub use scene::{DrawItem, Lighting, MeshId, RenderScene};
pub use world::{
    SceneMeshes, SceneObject, SceneSetup, camera_from_scene, keep_robot_meshes, pose_json,
};

/// Instance id of pixels where nothing was drawn.
pub const ID_BACKGROUND: u32 = 0;
/// Instance id reserved for the table.
pub const ID_TABLE: u32 = 1;
/// Instance id reserved for the robot (all links and the gripper).
pub const ID_ROBOT: u32 = 2;
/// Instance id reserved for the floor.
pub const ID_FLOOR: u32 = 3;
/// The first instance id for objects; objects use ids from here upward.
pub const FIRST_OBJECT_ID: u32 = 16;
/// Ids must be below this (exact in a 32-bit float).
pub const MAX_INSTANCE_ID: u32 = 1 << 24;
