//! Procedural object classes: one TOML file per class (`objects/<id>.toml`, format in
//! `objects/README.md`) is validated into an [`ObjectClass`], gathered into an
//! [`ObjectLibrary`], and built into [`ObjectInstance`]s: visual triangle meshes, a compound of
//! convex collision pieces and mass properties, with seeded variation (scale, colour and, for
//! a shape family, the shape itself).

mod check;
mod class;
mod collision;
mod error;
mod family;
mod geometry;
mod instance;
mod library;
mod merge;
mod polygon;
mod raw;
mod span;
mod validate;
mod variation;

pub use check::ClassReport;
pub use class::{
    KNOWN_SHAPES, MassSpec, ObjectClass, Part, PartMaterial, PartPose, Pattern, Shape, ShapeKind,
    Variation,
};
pub use collision::{ConvexPiece, MassProps, compound_mass_properties};
pub use error::{FileIssue, ObjectError};
pub use family::ShapeFamily;
pub use instance::{ObjectInstance, TRIANGLE_BUDGET};
pub use library::{ObjectLibrary, ScanUse};
pub use merge::{PieceMerge, merge_convex_pieces};
pub use variation::{
    INDEPENDENT_CORRELATION, RatioSpread, ShapeVariation, VARIES_FACTOR, shape_variation,
};
