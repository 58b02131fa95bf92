//! Errors of the render stage.

/// Everything that can go wrong while rendering.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// No usable graphics adapter (one that renders into every attachment format), or none
    /// whose name contains the requested substring.
    #[error(
        "no usable graphics adapter{}: found [{}]; for headless rendering without a GPU install \
         Mesa's lavapipe (Debian/Ubuntu: `apt-get install -y mesa-vulkan-drivers libvulkan1`), \
         or set HANDME_ADAPTER to a substring of one of the adapters found",
        wanted.as_ref().map(|w| format!(" matching {w:?}")).unwrap_or_default(),
        found.join("; ")
    )]
    NoAdapter {
        /// The requested name substring (option or `HANDME_ADAPTER`), if any.
        wanted: Option<String>,
        /// Summaries of the adapters that were found.
        found: Vec<String>,
    },
    /// The adapter refused to create a device.
    #[error("adapter {adapter:?} could not create a device: {message}")]
    RequestDevice {
        /// Adapter name.
        adapter: String,
        /// wgpu's message.
        message: String,
    },
    /// A mesh cannot be uploaded.
    #[error("mesh {name:?}: {reason}")]
    InvalidMesh {
        /// The mesh's material name (meshes have no other name).
        name: String,
        /// What is wrong, with the bad value.
        reason: String,
    },
    /// A draw item names a mesh this renderer does not hold.
    #[error("draw item {index}: mesh id {mesh} is unknown (the renderer holds {count} meshes)")]
    UnknownMesh {
        /// Index of the draw item.
        index: usize,
        /// The bad mesh id.
        mesh: u32,
        /// How many meshes were uploaded.
        count: usize,
    },
    /// A bad argument (size, id, camera) with what was expected.
    #[error("invalid {field}: {value} (expected {expected})")]
    InvalidInput {
        /// The field or argument.
        field: String,
        /// The bad value.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// The graphics device reported an error (a validation error, out of memory).
    #[error("the graphics device reported an error while {during}: {message}")]
    Device {
        /// What handme was doing.
        during: String,
        /// wgpu's messages.
        message: String,
    },
    /// The device did not finish within the poll timeout, or mapping failed.
    #[error("GPU readback failed: {message}")]
    Readback {
        /// What failed.
        message: String,
    },
    /// Writing an output image failed.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The output file.
        path: String,
        /// The underlying error.
        message: String,
    },
    /// The scene could not be set up for rendering (robot, object library, physics world).
    #[error("{file}: {message}")]
    Setup {
        /// The file at fault (scene, URDF, mesh or object class).
        file: String,
        /// What went wrong.
        message: String,
    },
}
