//! Asset loading: URDF robots and their profiles (`NAME.profile.toml`), meshes (OBJ/MTL/STL),
//! real scans (the [`ScanSource`] seam, with YCB folders as its one source) and procedural
//! object classes.

mod context;
mod kinematics;
mod mesh;
mod mesh_file;
mod obj;
mod objects;
mod package;
mod profile;
mod scan_source;
mod stl;
mod urdf;
mod ycb;

pub use context::{add_library_to_context, add_robot_to_context, arm_chain, scene_package_path};
pub use kinematics::{Chain, JointAxis};
pub use mesh::{Material, Mesh, Texture};
pub use mesh_file::{MeshError, SUPPORTED_MESH_EXTENSIONS, load_mesh_file};
pub use obj::load_obj;
pub use objects::{
    ClassReport, ConvexPiece, FileIssue, KNOWN_SHAPES, MassProps, MassSpec, ObjectClass,
    ObjectError, ObjectInstance, ObjectLibrary, Part, PartMaterial, PartPose, Pattern, PieceMerge,
    ScanUse, Shape as PartShape, ShapeFamily, ShapeKind, TRIANGLE_BUDGET, Variation,
    compound_mass_properties, merge_convex_pieces,
};
pub use objects::{
    INDEPENDENT_CORRELATION, RatioSpread, ShapeVariation, VARIES_FACTOR, shape_variation,
};
pub use package::{PACKAGE_PATH_ENV, PackagePath};
pub use profile::{GripperGeometry, ProfileError, RobotProfile, load_profile, profile_path};
pub use scan_source::{ScanEntry, ScanError, ScanObject, ScanSource};
pub use stl::load_stl;
pub use urdf::{
    Geometry, Inertial, Joint, JointKind, JointLimit, Link, Mimic, RobotModel, Shape, UrdfError,
    load_robot, parse_robot,
};
pub use ycb::{YcbError, discover_ycb, discover_ycb_in, load_ycb, ycb_root};
