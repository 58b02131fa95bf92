//! The one integration-test binary: each stage has a module here.

mod bench;
mod bench_external;
mod bench_gate;
mod bench_report;
mod cli;
mod common;
mod grasp;
mod mesh;
mod model;
mod object_coverage;
mod objects;
mod render;
mod render_scene;
mod robot;
mod robot_profile;
mod scene;
mod shape_family;
mod sim;
mod sim_assets;
mod split;
