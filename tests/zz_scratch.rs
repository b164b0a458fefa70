use std::path::Path;
use wisp::render::{render, Method, Normalize, RenderConfig, VplOptions};
#[test]
fn scratch() {
    let v = |k: &str| std::env::var(k).unwrap();
    let mut scene = wisp::scene::load_scene(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(v("SC")),
    )
    .unwrap();
    let size: u32 = v("SIZE").parse().unwrap();
    scene.camera = scene.camera.with_resolution(size, size).unwrap();
    let probes: u32 = std::env::var("PROBES")
        .map(|p| p.parse().unwrap())
        .unwrap_or(16);
    let config = RenderConfig {
        method: <Method as clap::ValueEnum>::from_str(&v("M"), true).unwrap(),
        passes: v("P").parse().unwrap(),
        light_paths: v("L").parse().unwrap(),
        seed: 5,
        vpl: VplOptions {
            normalize: Normalize::None,
            boundary_probes: probes,
            ..VplOptions::default()
        },
        ..RenderConfig::default()
    };
    let out = render(&scene, &config).unwrap();
    let w: Vec<f64> = out.stats.pass_means.iter().map(|m| m.weighted[0]).collect();
    let n = w.len() as f64;
    let m = w.iter().sum::<f64>() / n;
    let se = ((w.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)) / n).sqrt();
    println!(
        "RESULT mean {:.4} weighted-pass-mean {:.4} se {:.4} D {:?} vpls/pass {} t {:.1}",
        out.stats.image_mean[0],
        m,
        se,
        out.stats.mean_density,
        out.stats.vpls_per_pass,
        out.stats.phases["render"]
    );
}
