//! Render speed on the reference scene (640x480 colour + ids + depth, and crops; with the
//! real YCB scans at their level of detail and as loaded when `../shared` has them), through
//! `handme::render::perf`. Run with `cargo bench --bench render`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use handme::render::perf::PerfScene;
use handme::render::{CropConfig, RenderConfig};

// The allocator of the `handme` binary (see src/main.rs), so the bench times what it runs.
#[global_allocator]
static GLOBAL: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/reference.toml");
    let mut p = match PerfScene::load(&path, RenderConfig::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("skipping the render bench: {e}");
            return;
        }
    };
    let mut g = c.benchmark_group("render");
    g.sample_size(20);
    g.measurement_time(std::time::Duration::from_secs(4));
    g.bench_function("frame_640x480_rgb_depth_seg", |b| {
        b.iter(|| p.renderer.render(&p.scene, &p.camera).map(|f| f.width))
    });
    let crops = CropConfig::default();
    g.bench_function("frame_with_crops", |b| {
        b.iter(|| {
            p.renderer
                .render_with_crops(&p.scene, &p.camera, &crops)
                .map(|(_, c)| c.len())
        })
    });
    // The stages of `render_with_crops` alone, to see where its time goes.
    g.bench_function("unoccluded_pixel_counts", |b| {
        b.iter(|| {
            p.renderer
                .unoccluded_pixel_counts(&p.scene, &p.camera)
                .map(|m| m.len())
        })
    });
    if let Ok(frame) = p.renderer.render(&p.scene, &p.camera)
        && let Ok(unoccluded) = p.renderer.unoccluded_pixel_counts(&p.scene, &p.camera)
    {
        g.bench_function("crops_from_frame", |b| {
            b.iter(|| {
                handme::render::crops_from_frame(&frame, &unoccluded, &crops).map(|c| c.len())
            })
        });
    }
    // The bundled real YCB scans, at the default level of detail and as loaded.
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("objects");
    let mut lib = match handme::assets::ObjectLibrary::bundled() {
        Ok(lib) => lib,
        Err(e) => {
            eprintln!("skipping the scan frames: {e}");
            g.finish();
            return;
        }
    };
    if !assets.join("ycb").is_dir() || lib.use_scans_of(&assets, None).is_err() {
        eprintln!("skipping the scan frames: no scans in {}", assets.display());
        g.finish();
        return;
    }
    for (name, lod_error_m) in [
        ("frame_scans", RenderConfig::default().lod_error_m),
        ("frame_scans_exact", 0.0),
    ] {
        let config = RenderConfig::default().with_lod_error_m(lod_error_m);
        match PerfScene::load_with_library(&path, config, &lib) {
            Ok(mut p) => {
                g.bench_function(name, |b| {
                    b.iter(|| p.renderer.render(&p.scene, &p.camera).map(|f| f.width))
                });
            }
            Err(e) => eprintln!("skipping {name}: {e}"),
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
