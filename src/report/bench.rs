//! `wisp bench`: throughput on the same rays in one run, so that ratios are meaningful on a
//! noisy shared machine (absolute rates drift by tens of percent between runs).
//!
//! Prints one `key=value` line per figure: raw Embree closest-hit and occlusion rates (single,
//! 16-wide packets, stream), the renderer's gather shadow-ray rate on exactly the rays the raw
//! rates were measured on, their ratio, VPLs shot per second, kd-tree time per VPL, memory per
//! VPL and per pixel; with `scaling`, tables of render time against VPL count and resolution
//! beside the prediction `pixels x VPLs x (1 - culled) / measured gather rate`.

use crate::accel::{build_embree, Accel, Hit, Ray};
use crate::film::{Accumulator, PixelSample};
use crate::options::{GatherMode, LightSelection, Method, VplOptions};
use crate::render::{render, RenderConfig};
use crate::sampling::{Purpose, Rng};
use crate::scene::{Lights, Scene, SurfacePoint};
use crate::stats::{peak_memory, Counters};
use crate::transport::classes::first_vertex;
use crate::transport::density::estimate_areas;
use crate::transport::estimator::gather::{build_shadow_rays, gather, Scratch, BATCH};
use crate::transport::estimator::wis_step::SingleStep;
use crate::transport::estimator::Weighting;
use crate::transport::light_tree::LightTree;
use crate::transport::plan::plan;
use crate::transport::receiver::Receiver;
use crate::transport::shoot::{shoot, ShootSettings};
use crate::transport::{Context, Worker};
use anyhow::Result;
use rayon::prelude::*;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub light_paths: u32,
    pub threads: usize,
    /// Receivers on a `grid x grid` raster of camera rays (the rays of the gather benchmark).
    pub grid: u32,
    /// Repetitions of each timing; the fastest is reported.
    pub repeats: u32,
    /// Also print the scaling tables (slow: tens of seconds).
    pub scaling: bool,
    /// Print only the light tree's table.
    pub tree_only: bool,
}

/// The figures, in print order.
pub type Figures = Vec<(String, String)>;

fn best_of<F: FnMut()>(repeats: u32, mut f: F) -> f64 {
    (0..repeats.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The largest `--grid`: 1024 x 1024 receivers, 256 times the default grid of 64 x 64 (and 16
/// times the camera rays of a 256 x 256 image), each gathering every VPL.
pub const MAX_GRID: u32 = 1024;

/// Runs the benchmark on `scene`.
pub fn run(scene: &Scene, config: &BenchConfig) -> Result<Figures> {
    if !(1..=MAX_GRID).contains(&config.grid) {
        anyhow::bail!(
            "--grid {}: the receivers' raster must be 1 to {MAX_GRID} on a side ({} receivers, \
             each gathering every VPL)",
            config.grid,
            MAX_GRID * MAX_GRID
        );
    }
    if config.threads > crate::render::config::bounds::THREADS {
        anyhow::bail!(
            "--threads {} is above its bound of {}: {}",
            config.threads,
            crate::render::config::bounds::THREADS,
            "threads beyond the machine's cores only take turns on them (0: all cores)"
        );
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()?;
    pool.install(|| run_in_pool(scene, config))
}

fn run_in_pool(scene: &Scene, config: &BenchConfig) -> Result<Figures> {
    let mut out: Figures = Vec::new();
    let mut put = |k: &str, v: String| out.push((k.to_string(), v));
    let threads = rayon::current_num_threads();
    put("scene", scene.name.clone());
    put("threads", threads.to_string());
    put("triangles", scene.triangle_count().to_string());

    let soup = scene.soup();
    let t = Instant::now();
    let embree = build_embree(&soup, threads)?;
    put(
        "embree_build_seconds",
        format!("{:.4}", t.elapsed().as_secs_f64()),
    );
    let lights = Lights::new(scene, LightSelection::Auto);
    let ctx = Context {
        scene,
        accel: &embree,
        lights: &lights,
    };
    if config.tree_only {
        tree_tables(&ctx, scene, config, &mut put)?;
        return Ok(out);
    }

    // One pass of VPLs, as wis-step shoots them.
    let options = VplOptions::default();
    let p = plan(scene, Method::WisStep, &options, LightSelection::Auto);
    let settings = ShootSettings {
        light_paths: config.light_paths,
        fields: p.vpl_fields,
        model: options.gather_model,
        visibility_rays: 0,
        targets: true,
    };
    let mut counters = Counters::default();
    let mut vpls = shoot(&ctx, &settings, 1, 0, &mut counters);
    let shoot_s = best_of(config.repeats, || {
        let mut c = Counters::default();
        shoot(&ctx, &settings, 1, 0, &mut c);
    });
    let n = vpls.len().max(1);
    put("light_paths", config.light_paths.to_string());
    put("vpls", vpls.len().to_string());
    put(
        "vpls_shot_per_s",
        format!("{:.0}", vpls.len() as f64 / shoot_s),
    );
    let kd_s = best_of(config.repeats, || {
        let mut copy = vpls.clone();
        estimate_areas(None, &mut copy, options.knn, 0, 0);
    });
    put(
        "kdtree_knn_seconds_per_vpl",
        format!("{:.3e}", kd_s / n as f64),
    );
    let weighting = SingleStep::new(&options);
    weighting.prepare(&ctx, &mut vpls, 1, 0, &mut counters);
    put("vpl_bytes", p.vpl_bytes.to_string());

    // Receivers: first non-Dirac camera hits on a grid.
    let camera = &scene.camera;
    let mut receivers = Vec::new();
    let mut worker = Worker::new(Rng::new(1, 0, 0, Purpose::Test));
    for j in 0..config.grid {
        for i in 0..config.grid {
            let raster = glam::Vec2::new(
                (i as f32 + 0.5) / config.grid as f32 * camera.width as f32,
                (j as f32 + 0.5) / config.grid as f32 * camera.height as f32,
            );
            let ray = Ray::new(camera.position, camera.direction(raster), f32::INFINITY);
            if let Some((x, wo, _)) = first_vertex(&ctx, ray, &mut worker).vertex {
                receivers.push((x, wo));
            }
        }
    }
    let receiver = |(x, wo): &(SurfacePoint, glam::Vec3)| {
        Receiver::new(x.p, x.n, x.ns, *wo, scene.base_lobe(x.material))
    };
    // The gather's own rays, grouped by receiver and batch as the gather casts them.
    let groups: Vec<Vec<Ray>> = receivers
        .iter()
        .flat_map(|r| {
            (0..vpls.len()).step_by(BATCH).map(|start| {
                let mut scratch = Scratch::default();
                let range = start..(start + BATCH).min(vpls.len());
                build_shadow_rays(&vpls, range, &receiver(r), &mut scratch);
                scratch.rays
            })
        })
        .collect();
    let rays: usize = groups.iter().map(Vec::len).sum();
    let candidates = receivers.len() * vpls.len();
    put("gather_receivers", receivers.len().to_string());
    put("shadow_rays", rays.to_string());
    put(
        "culled_share",
        format!("{:.3}", 1.0 - rays as f64 / candidates.max(1) as f64),
    );

    let rate = |seconds: f64| rays as f64 / seconds;
    // The four timings are interleaved, repeat by repeat, so that a burst of load on a shared
    // machine hits them alike; the fastest repeat of each counts.
    let time = |f: &dyn Fn()| {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    };
    let run_single = || {
        groups.par_iter().for_each(|g| {
            for r in g {
                std::hint::black_box(embree.occluded(r));
            }
        })
    };
    let run_packet = || {
        groups.par_iter().for_each(|g| {
            let mut copy = g.clone();
            for chunk in copy.chunks_mut(16) {
                embree.occluded16(chunk);
            }
            std::hint::black_box(&copy);
        })
    };
    let run_stream = || {
        groups.par_iter().for_each(|g| {
            let mut copy = g.clone();
            embree.occluded_stream(&mut copy);
            std::hint::black_box(&copy);
        })
    };
    let run_gather = || {
        receivers.par_iter().for_each_init(
            || (Scratch::default(), Counters::default()),
            |(scratch, c), r| {
                let x = receiver(r);
                std::hint::black_box(gather(
                    &ctx,
                    &vpls,
                    0..vpls.len(),
                    &x,
                    &weighting,
                    scratch,
                    c,
                ));
            },
        )
    };
    let (mut single, mut packet, mut stream, mut gather_s) =
        (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..config.repeats.max(1) {
        single = single.min(time(&run_single));
        packet = packet.min(time(&run_packet));
        stream = stream.min(time(&run_stream));
        gather_s = gather_s.min(time(&run_gather));
    }
    let raw_best = rate(single).max(rate(packet)).max(rate(stream));
    put("raw_occluded1_rays_per_s", format!("{:.0}", rate(single)));
    put("raw_occluded16_rays_per_s", format!("{:.0}", rate(packet)));
    put(
        "raw_occluded_stream_rays_per_s",
        format!("{:.0}", rate(stream)),
    );
    put("raw_occluded_rays_per_s", format!("{raw_best:.0}"));
    put("gather_shadow_rays_per_s", format!("{:.0}", rate(gather_s)));
    put(
        "gather_to_raw_ratio",
        format!("{:.3}", rate(gather_s) / raw_best),
    );

    // Closest hit: camera rays of the full raster, single and 4x4 packets.
    let (w, h) = (camera.width, camera.height);
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(4))
        .flat_map(|ty| (0..w.div_ceil(4)).map(move |tx| (tx * 4, ty * 4)))
        .collect();
    let tile_rays = |&(x0, y0): &(u32, u32)| -> Vec<Ray> {
        let mut v = Vec::with_capacity(16);
        for y in y0..(y0 + 4).min(h) {
            for x in x0..(x0 + 4).min(w) {
                v.push(camera.ray(x, y, glam::Vec2::splat(0.5)));
            }
        }
        v
    };
    let camera_rays: Vec<Vec<Ray>> = tiles.iter().map(tile_rays).collect();
    let camera_count: usize = camera_rays.iter().map(Vec::len).sum();
    let isect1 = best_of(config.repeats, || {
        camera_rays.par_iter().for_each(|t| {
            for r in t {
                std::hint::black_box(embree.intersect(r));
            }
        })
    });
    let isect16 = best_of(config.repeats, || {
        camera_rays.par_iter().for_each(|t| {
            let mut hits: [Option<Hit>; 16] = [None; 16];
            embree.intersect16(t, &mut hits);
            std::hint::black_box(&hits);
        })
    });
    put(
        "raw_intersect1_rays_per_s",
        format!("{:.0}", camera_count as f64 / isect1),
    );
    put(
        "raw_intersect16_rays_per_s",
        format!("{:.0}", camera_count as f64 / isect16),
    );

    #[cfg(feature = "obvhs")]
    {
        let t = Instant::now();
        let o = crate::accel::obvhs::ObvhsAccel::new(&soup)?;
        put(
            "obvhs_build_seconds",
            format!("{:.4}", t.elapsed().as_secs_f64()),
        );
        let occ = best_of(config.repeats, || {
            groups.par_iter().for_each(|g| {
                for r in g {
                    std::hint::black_box(o.occluded(r));
                }
            })
        });
        let isect = best_of(config.repeats, || {
            camera_rays.par_iter().for_each(|t| {
                for r in t {
                    std::hint::black_box(o.intersect(r));
                }
            })
        });
        put("obvhs_occluded_rays_per_s", format!("{:.0}", rate(occ)));
        put(
            "obvhs_intersect_rays_per_s",
            format!("{:.0}", camera_count as f64 / isect),
        );
        let ctx_o = Context {
            scene,
            accel: &o,
            lights: &lights,
        };
        let gather_o = best_of(config.repeats, || {
            receivers.par_iter().for_each_init(
                || (Scratch::default(), Counters::default()),
                |(scratch, c), r| {
                    std::hint::black_box(gather(
                        &ctx_o,
                        &vpls,
                        0..vpls.len(),
                        &receiver(r),
                        &weighting,
                        scratch,
                        c,
                    ));
                },
            )
        });
        put(
            "obvhs_gather_shadow_rays_per_s",
            format!("{:.0}", rate(gather_o)),
        );
        // Total render time with each backend: one wis-step pass at 128x128.
        let mut small = scene.clone();
        small.camera = small
            .camera
            .with_resolution(128, 128)
            .map_err(anyhow::Error::msg)?;
        for backend in [
            crate::accel::BackendKind::Embree,
            crate::accel::BackendKind::Obvhs,
        ] {
            let render_config = RenderConfig {
                method: Method::WisStep,
                passes: 1,
                light_paths: config.light_paths,
                threads: config.threads,
                backend,
                ..RenderConfig::default()
            };
            let t = Instant::now();
            render(&small, &render_config)?;
            let name = format!("{backend:?}").to_lowercase();
            put(
                &format!("render_seconds_{name}_128x128"),
                format!("{:.3}", t.elapsed().as_secs_f64()),
            );
        }
    }

    // Memory: the film's sums per pixel (two halves of plain RGB, numerator RGB and denominator
    // in f64) plus one pass buffer of samples.
    let per_pixel = Accumulator::bytes_per_pixel() + std::mem::size_of::<PixelSample>();
    put("film_bytes_per_pixel", per_pixel.to_string());
    if let Some(peak) = peak_memory() {
        put("peak_memory_bytes", peak.to_string());
    }

    if config.scaling {
        let seconds_per_ray = gather_s / rays.max(1) as f64;
        let culled = 1.0 - rays as f64 / candidates.max(1) as f64;
        scaling_tables(scene, config, seconds_per_ray, culled, &mut put)?;
        tree_tables(&ctx, scene, config, &mut put)?;
    }
    Ok(out)
}

/// VPL counts of the light-tree table (issue 13's decades).
const TREE_VPLS: [u64; 4] = [1_000, 10_000, 100_000, 1_000_000];

/// Resolution of the light-tree table's passes: large enough that gathering, not shooting,
/// dominates a pass of a thousand VPLs.
const TREE_BENCH_SIZE: u32 = 256;

/// Time per pass with `--gather tree` at a fixed `K` against the VPL count, beside the full
/// sum's at the counts it can afford; the tree's build against the shooting of the same set;
/// the memory per VPL with the tree.
fn tree_tables(
    ctx: &Context,
    scene: &Scene,
    config: &BenchConfig,
    put: &mut impl FnMut(&str, String),
) -> Result<()> {
    let mut s = scene.clone();
    s.camera = s
        .camera
        .with_resolution(TREE_BENCH_SIZE, TREE_BENCH_SIZE)
        .map_err(anyhow::Error::msg)?;
    let vpls_per_path = {
        let out = render(&s, &tree_config(config, 1024, GatherMode::Tree))?;
        out.stats.vpls_per_pass / 1024.0
    };
    let k = VplOptions::default().tree_samples;
    put("tree_samples", k.to_string());
    put(
        "tree_bench_resolution",
        format!("{TREE_BENCH_SIZE}x{TREE_BENCH_SIZE}"),
    );
    let light_paths = |vpls: u64| ((vpls as f64 / vpls_per_path).ceil() as u32).max(1);
    // The tree's passes round-robin over the counts, `repeats` times, the fastest of each
    // counting: a drift of the shared machine then touches every count alike, not the last
    // one measured.
    let mut best = vec![(f64::INFINITY, Phases::default(), 0.0); TREE_VPLS.len()];
    for _ in 0..config.repeats.max(1) {
        for (slot, &vpls) in best.iter_mut().zip(&TREE_VPLS) {
            let out = render(
                &s,
                &tree_config(config, light_paths(vpls), GatherMode::Tree),
            )?;
            let seconds = out.stats.phases["render"];
            if seconds < slot.0 {
                *slot = (
                    seconds,
                    Phases::of(&out.stats.phases),
                    out.stats.vpls_per_pass,
                );
            }
        }
    }
    let base = best[0].0;
    for (&vpls, (seconds, phases, got)) in TREE_VPLS.iter().zip(&best) {
        put(
            &format!("tree_pass_seconds_vpls_{vpls}"),
            format!("{seconds:.3}"),
        );
        put(&format!("tree_pass_vpls_{vpls}"), format!("{got:.0}"));
        put(
            &format!("tree_pass_growth_vpls_{vpls}"),
            format!("{:.2}", seconds / base),
        );
        put(
            &format!("tree_pass_phases_vpls_{vpls}"),
            format!(
                "shooting {:.3} s, tree {:.3} s, gather {:.3} s",
                phases.shooting, phases.tree, phases.gather
            ),
        );
    }
    // The full sum's 10k pass takes tens of seconds: only with the scaling tables.
    let full = if config.scaling { 2 } else { 1 };
    for vpls in &TREE_VPLS[..full] {
        let out = render(
            &s,
            &tree_config(config, light_paths(*vpls), GatherMode::All),
        )?;
        let seconds = out.stats.phases["render"];
        put(
            &format!("full_pass_seconds_vpls_{vpls}"),
            format!("{seconds:.3}"),
        );
    }

    // Build against shooting, and bytes per VPL, at the largest count.
    let options = VplOptions::default();
    let p = plan(scene, Method::Vpl, &options, LightSelection::Auto);
    let light_paths = (*TREE_VPLS.last().unwrap() as f64 / vpls_per_path).ceil() as u32;
    let settings = ShootSettings {
        light_paths,
        fields: p.vpl_fields,
        model: options.gather_model,
        visibility_rays: 0,
        // As a `--gather tree` pass shoots them.
        targets: false,
    };
    let mut counters = Counters::default();
    let t = Instant::now();
    let mut vpls = shoot(ctx, &settings, 1, 0, &mut counters);
    let shoot_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let tree = LightTree::build(&mut vpls);
    let build_s = t.elapsed().as_secs_f64();
    put("tree_vpls", vpls.len().to_string());
    put("tree_shoot_seconds", format!("{shoot_s:.3}"));
    put("tree_build_seconds", format!("{build_s:.3}"));
    put("tree_build_over_shoot", format!("{:.2}", build_s / shoot_s));
    let tree_bytes = tree.bytes_per_vpl();
    put("tree_node_bytes_per_vpl", format!("{tree_bytes:.1}"));
    put(
        "vpl_bytes_with_tree",
        format!("{:.1}", vpls.bytes_per_vpl() as f64 + tree_bytes),
    );
    Ok(())
}

/// The phases of one pass that the VPL count drives.
#[derive(Clone, Copy, Debug, Default)]
struct Phases {
    shooting: f64,
    tree: f64,
    gather: f64,
}

impl Phases {
    fn of(phases: &std::collections::BTreeMap<String, f64>) -> Phases {
        let at = |k: &str| phases.get(k).copied().unwrap_or(0.0);
        Phases {
            shooting: at("shooting"),
            tree: at("tree"),
            gather: at("gather"),
        }
    }
}

fn tree_config(config: &BenchConfig, light_paths: u32, gather: GatherMode) -> RenderConfig {
    RenderConfig {
        vpl: VplOptions {
            gather,
            ..VplOptions::default()
        },
        ..gather_config(config, light_paths)
    }
}

/// Render time against light paths (at 32x32) and against resolution (at 256 light paths).
fn scaling_tables(
    scene: &Scene,
    config: &BenchConfig,
    seconds_per_ray: f64,
    culled: f64,
    put: &mut impl FnMut(&str, String),
) -> Result<()> {
    let vpls_per_path = {
        // Measured from one pass at the benchmark's light-path count.
        let mut s = scene.clone();
        s.camera = s.camera.with_resolution(1, 1).map_err(anyhow::Error::msg)?;
        let out = render(&s, &gather_config(config, 1024))?;
        out.stats.vpls_per_pass / 1024.0
    };
    let time_of = |size: u32, light_paths: u32| -> Result<(f64, f64)> {
        let mut s = scene.clone();
        s.camera = s
            .camera
            .with_resolution(size, size)
            .map_err(anyhow::Error::msg)?;
        let out = render(&s, &gather_config(config, light_paths))?;
        let measured = out.stats.phases["gather"];
        let vpls = out.stats.vpls_per_pass;
        let predicted = (size * size) as f64 * vpls * (1.0 - culled) * seconds_per_ray;
        Ok((measured, predicted))
    };
    for lp in [256u32, 1024, 4096, 16384, 65536] {
        let (m, p) = time_of(32, lp)?;
        put(
            &format!("scaling_light_paths_{lp}_at_32x32"),
            format!(
                "measured {m:.3} s, predicted {p:.3} s, ratio {:.2}, vpls {:.0}",
                m / p,
                lp as f64 * vpls_per_path
            ),
        );
    }
    for size in [128u32, 256, 512, 1024] {
        let (m, p) = time_of(size, 256)?;
        put(
            &format!("scaling_resolution_{size}_at_256_light_paths"),
            format!("measured {m:.3} s, predicted {p:.3} s, ratio {:.2}", m / p),
        );
    }
    Ok(())
}

/// One pass of the full sum (`--gather all`: the scaling tables measure it, not the tree).
fn gather_config(config: &BenchConfig, light_paths: u32) -> RenderConfig {
    RenderConfig {
        vpl: VplOptions {
            gather: GatherMode::All,
            ..VplOptions::default()
        },
        method: Method::Vpl,
        passes: 1,
        light_paths,
        seed: 1,
        threads: config.threads,
        ..RenderConfig::default()
    }
}
