//! handme: an embodied benchmark in which a simulated KUKA LBR iiwa 14 fetches objects
//! asked for by their use ("hand me something to cut").
//!
//! The library is layered; each module is one stage with a facade (see `ARCHITECTURE.md`):
//! `scene` → `assets` → `sim` → `render` → `lang`/`model` → `grasp` → `bench`, with `seed`
//! (seed mixing) below them all; `data` finds the folder of the bundled files (models,
//! objects, scenes, robots).

pub mod assets;
pub mod bench;
pub mod data;
pub mod grasp;
pub mod lang;
pub mod model;
pub mod render;
pub mod scene;
pub mod seed;
pub mod sim;
