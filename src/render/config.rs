//! What the render loop is asked to do: one [`RenderConfig`], built by the CLI (or a library
//! caller) from the command line, the scene's `[render]` defaults and the built-in defaults, and
//! checked in one place ([`RenderConfig::validate`]).

use crate::accel::BackendKind;
use crate::options::{LightSelection, Method, Sampler, Shard, TileOrder, VplOptions};
use crate::scene::RenderDefaults;
use anyhow::Result;

/// Passes when neither the command line nor the scene says, and no time budget is given.
pub const DEFAULT_PASSES: u32 = 16;
/// The pass limit of a render that a time budget ends.
pub const UNLIMITED_PASSES: u32 = u32::MAX / 2;

/// Upper bounds on the counts a user gives (checked by [`RenderConfig::validate`], naming the
/// flag). The render stops, checkpoints and answers a signal between passes, so one pass must
/// end in a time a user waits for: the bounds keep a pass of the default 256 x 256 image at
/// about 2^32 rays or fewer per option, an hour or so at the 10^6 to 10^7 rays per second of a
/// pair of cores (a pass at 4294967295 samples never ended).
pub mod bounds {
    /// Camera samples per pixel and pass: 2^16 (2^32 camera samples a pass at 256 x 256).
    pub const SAMPLES_PER_PASS: u32 = 1 << 16;
    /// Rays per shading point or per VPL of one option (`--compensation-rays`, `--norm-rays`,
    /// `--visibility-rays`, `--boundary-probes`): 2^10, 64 times the largest default (16);
    /// each multiplies the rays of every camera sample or VPL.
    pub const RAYS_PER_POINT: u32 = 1 << 10;
    /// Gathering walks per visible object and pass (`--norm-walks`): 2^16 times its default
    /// of 64 (2^22 walks per object and pass).
    pub const NORM_WALKS: u32 = 1 << 22;
    /// Worker threads: 1024. Threads beyond the cores only take turns on them; a thread's
    /// stack and buffers make far more an allocation failure, not a faster render.
    pub const THREADS: usize = 1024;
    pub(super) const WHY_PASS: &str = "a pass must end in a time a user waits for (--time, \
        checkpoints and Ctrl-C act between passes); use more passes instead";
    pub(super) const WHY_RAYS: &str = "each multiplies the rays of a pass, which must end in a \
        time a user waits for (--time, checkpoints and Ctrl-C act between passes)";
    pub(super) const WHY_THREADS: &str = "threads beyond the machine's cores only take turns \
        on them (0: all cores)";
}
/// Light paths per pass when neither the command line nor the scene says.
pub const DEFAULT_LIGHT_PATHS: u32 = 1024;

/// Everything a render needs besides the scene.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    pub method: Method,
    /// Where the method came from: the command line, the scene's `[render]` table (each
    /// shipped scene names the method that measured best on it), or the built-in default.
    pub method_origin: &'static str,
    /// Number of passes: each `samples` camera samples per pixel and, for the VPL methods, one
    /// fresh set of `light_paths` light paths.
    pub passes: u32,
    /// Wall-clock budget of the passes in seconds: after each pass the render stops if another
    /// like it would end more than half a pass past it ([`super::out_of_time`]).
    pub time: Option<f64>,
    /// Light paths per pass (VPL methods).
    pub light_paths: u32,
    /// Where `light_paths` came from (`--light-paths`, the scene, the default), for messages.
    pub light_paths_origin: &'static str,
    /// Camera samples per pixel and pass; the VPL methods gather each from one interleaved
    /// subset of the pass's VPLs.
    pub samples: u32,
    /// Choose `samples` and `light_paths` per pass from the measured noise and cost
    /// ([`super::allocate`]) instead of using the fixed ones.
    pub auto_allocate: bool,
    pub seed: u64,
    /// Worker threads (0: all cores).
    pub threads: usize,
    pub backend: BackendKind,
    /// Order of the tiles (does not change the image).
    pub tile_order: TileOrder,
    /// Sobol points or the random stream for camera samples.
    pub sampler: Sampler,
    /// How next-event estimation picks its emitter.
    pub light_selection: LightSelection,
    /// Show a progress bar on renders that take longer than a second.
    pub progress: bool,
    pub vpl: VplOptions,
    /// Render only the passes of this shard (`--shard I/N`).
    pub shard: Option<Shard>,
    /// Stop once the half-buffer relMSE estimate falls below this (`--target-error`).
    pub target_error: Option<f64>,
    /// Seconds spent before the render started (load), counted in the records' total time.
    pub setup_seconds: f64,
    /// Refuse a render whose predicted peak memory exceeds this many bytes (`--max-memory`;
    /// `None`: the memory the kernel says is available).
    pub max_memory: Option<u64>,
    /// A render to continue instead of starting anew (`--resume`): its film and state.
    pub resume: Option<std::sync::Arc<super::Resume>>,
    /// The automatic choice that picked the method, if one did.
    pub choice: Option<super::candidates::Choice>,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            method: Method::Pt,
            method_origin: "the caller",
            passes: DEFAULT_PASSES,
            time: None,
            light_paths: DEFAULT_LIGHT_PATHS,
            light_paths_origin: "the caller",
            samples: 1,
            auto_allocate: false,
            seed: 0,
            threads: 0,
            backend: BackendKind::default(),
            tile_order: TileOrder::Scanline,
            sampler: Sampler::Sobol,
            light_selection: LightSelection::Auto,
            progress: false,
            vpl: VplOptions::default(),
            shard: None,
            target_error: None,
            setup_seconds: 0.0,
            resume: None,
            max_memory: None,
            choice: None,
        }
    }
}

impl RenderConfig {
    /// `self` with what `requested` sets, else what the scene's `[render]` table sets, else
    /// the built-in defaults (`pt`, [`DEFAULT_PASSES`], no time limit, [`DEFAULT_LIGHT_PATHS`]).
    ///
    /// Where neither says how many light paths or samples a pass gets, the render allocates
    /// them itself ([`super::allocate`]), except for a shard, whose passes must be those of
    /// every other shard.
    ///
    /// The scene's VPL options (`oversample`, `clamp`, `glimit`, `compensate`,
    /// `compensation_rays`) apply only to the scene's own method.
    ///
    /// A requested time is a budget that no default pass count cuts short: `--time S` alone
    /// renders for about `S` seconds whatever the scene's `passes` says, `--passes N` alone
    /// renders `N` passes whatever the scene's `time` says; `--passes` and `--time` together
    /// stop at whichever comes first.
    pub fn resolve(self, requested: RenderDefaults, scene: &RenderDefaults) -> RenderConfig {
        let until_time = |time: Option<f64>| time.map(|_| UNLIMITED_PASSES);
        let passes = requested
            .passes
            .or(until_time(requested.time))
            .or(scene.passes)
            .or(until_time(scene.time))
            .unwrap_or(DEFAULT_PASSES);
        let fixed = requested.light_paths.or(scene.light_paths).is_some()
            || requested.samples.or(scene.samples).is_some();
        let method = requested.method.or(scene.method).unwrap_or(Method::Pt);
        // The scene's VPL options were measured for its own method: another method named on
        // the command line gets its own defaults (a `wis-hybrid` keeps its bound of 100 where
        // the scene tunes `vpl`'s to 30).
        let tuned = match scene.method {
            Some(m) if m == method => *scene,
            _ => RenderDefaults::default(),
        };
        let mut vpl = self.vpl.clone();
        if let Some(f) = requested.oversample.or(tuned.oversample) {
            vpl.oversample = f;
        }
        if let Some(c) = requested.clamp.or(tuned.clamp) {
            vpl.clamp = Some(c);
        }
        if let Some(g) = requested.glimit.or(tuned.glimit) {
            vpl.glimit = Some(g);
        }
        if let Some(c) = requested.compensate.or(tuned.compensate) {
            vpl.compensate = c;
        }
        if let Some(r) = requested.compensation_rays.or(tuned.compensation_rays) {
            vpl.compensation_rays = r;
        }
        let method_origin = match (requested.method, scene.method) {
            (Some(_), _) => "the command line",
            (None, Some(_)) => {
                "the scene's [render] table, which names the method that measured best on it"
            }
            (None, None) => "the built-in default (pt: the scene names no method)",
        };
        RenderConfig {
            method,
            method_origin,
            passes,
            samples: requested.samples.or(scene.samples).unwrap_or(self.samples),
            auto_allocate: !fixed && self.shard.is_none(),
            vpl,
            // The scene's budget is a default for renders that name none: `--passes N` alone
            // renders N passes, however long the scene's suggested time.
            time: requested
                .time
                .or(scene.time.filter(|_| requested.passes.is_none())),
            light_paths: requested
                .light_paths
                .or(scene.light_paths)
                .unwrap_or(DEFAULT_LIGHT_PATHS),
            light_paths_origin: match (requested.light_paths, scene.light_paths) {
                (Some(_), _) => "--light-paths",
                (None, Some(_)) => "the scene's [render] light_paths",
                (None, None) => "the default",
            },
            ..self
        }
    }

    /// Rejects impossible settings, naming the option: the one place every caller's request is
    /// checked (the render loop calls it before it builds anything).
    pub fn validate(&self) -> Result<()> {
        if self.passes == 0 {
            anyhow::bail!("--passes must be at least 1");
        }
        if let Some(t) = self.time {
            if !(t.is_finite() && t > 0.0) {
                anyhow::bail!("--time must be a positive number of seconds, got {t}");
            }
        }
        if let Some(e) = self.target_error {
            if !(e.is_finite() && e > 0.0) {
                anyhow::bail!("--target-error must be a positive relMSE, got {e}");
            }
        }
        if self.method.uses_vpls() && self.light_paths == 0 {
            anyhow::bail!("--light-paths must be at least 1");
        }
        if self.samples == 0 {
            anyhow::bail!("--samples-per-pass must be at least 1");
        }
        self.check_bounds()?;
        self.vpl.validate()
    }

    /// Refuses counts above their [`bounds`], naming the flag, the bound and why.
    fn check_bounds(&self) -> Result<()> {
        let above = |flag: &str, value: u64, bound: u64, why: &str| -> Result<()> {
            if value > bound {
                anyhow::bail!("{flag} {value} is above its bound of {bound}: {why}");
            }
            Ok(())
        };
        above(
            "--samples-per-pass",
            self.samples.into(),
            bounds::SAMPLES_PER_PASS.into(),
            bounds::WHY_PASS,
        )?;
        for (flag, value) in [
            ("--compensation-rays", self.vpl.compensation_rays),
            ("--norm-rays", self.vpl.norm_rays),
            ("--visibility-rays", self.vpl.visibility_rays),
            ("--boundary-probes", self.vpl.boundary_probes),
        ] {
            above(
                flag,
                value.into(),
                bounds::RAYS_PER_POINT.into(),
                bounds::WHY_RAYS,
            )?;
        }
        above(
            "--norm-walks",
            self.vpl.norm_walks.into(),
            bounds::NORM_WALKS.into(),
            bounds::WHY_RAYS,
        )?;
        above(
            "--threads",
            self.threads as u64,
            bounds::THREADS as u64,
            bounds::WHY_THREADS,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_impossible_setting_is_refused_by_name() {
        let ok = RenderConfig {
            method: Method::Vpl,
            ..RenderConfig::default()
        };
        assert!(ok.validate().is_ok());
        let bad = [
            (
                RenderConfig {
                    passes: 0,
                    ..ok.clone()
                },
                "--passes",
            ),
            (
                RenderConfig {
                    time: Some(0.0),
                    ..ok.clone()
                },
                "--time",
            ),
            (
                RenderConfig {
                    time: Some(f64::NAN),
                    ..ok.clone()
                },
                "--time",
            ),
            (
                RenderConfig {
                    target_error: Some(-1.0),
                    ..ok.clone()
                },
                "--target-error",
            ),
            (
                RenderConfig {
                    light_paths: 0,
                    ..ok.clone()
                },
                "--light-paths",
            ),
            (
                RenderConfig {
                    vpl: VplOptions {
                        knn: 0,
                        ..VplOptions::default()
                    },
                    ..ok.clone()
                },
                "--knn",
            ),
            (
                RenderConfig {
                    vpl: VplOptions {
                        glimit: Some(-1.0),
                        ..VplOptions::default()
                    },
                    ..ok.clone()
                },
                "--glimit",
            ),
            (
                RenderConfig {
                    vpl: VplOptions {
                        compensate: true,
                        glimit: Some(0.0),
                        ..VplOptions::default()
                    },
                    ..ok.clone()
                },
                "--compensate",
            ),
            (
                RenderConfig {
                    vpl: VplOptions {
                        shadow_roulette: Some(0.0),
                        ..VplOptions::default()
                    },
                    ..ok.clone()
                },
                "--shadow-roulette",
            ),
        ];
        for (config, option) in bad {
            let e = config.validate().unwrap_err().to_string();
            assert!(e.contains(option), "{e}");
        }
        // The path tracer shoots no light paths: 0 is no error there.
        let pt = RenderConfig {
            method: Method::Pt,
            light_paths: 0,
            ..RenderConfig::default()
        };
        assert!(pt.validate().is_ok());
    }

    #[test]
    fn the_command_line_overrides_the_scene_which_overrides_the_defaults() {
        let scene = RenderDefaults {
            method: Some(Method::WisStep),
            passes: Some(64),
            light_paths: Some(512),
            time: Some(10.0),
            ..RenderDefaults::default()
        };
        let from_scene = RenderConfig::default().resolve(RenderDefaults::default(), &scene);
        assert_eq!(
            (
                from_scene.method,
                from_scene.passes,
                from_scene.light_paths,
                from_scene.time
            ),
            (Method::WisStep, 64, 512, Some(10.0))
        );
        // The scene fixes the light paths: no automatic allocation.
        assert!(!from_scene.auto_allocate);
        // A time alone is not cut short by the scene's pass count.
        let timed = RenderDefaults {
            time: Some(30.0),
            ..RenderDefaults::default()
        };
        let long = RenderConfig::default().resolve(timed, &scene);
        assert_eq!((long.passes, long.time), (UNLIMITED_PASSES, Some(30.0)));
        let bare_timed = RenderConfig::default().resolve(timed, &RenderDefaults::default());
        assert_eq!(bare_timed.passes, UNLIMITED_PASSES);
        // Passes alone are not cut short by the scene's time (shards of a scene with a
        // suggested time must render every pass one render would).
        let counted = RenderDefaults {
            passes: Some(40),
            ..RenderDefaults::default()
        };
        let counted = RenderConfig::default().resolve(counted, &scene);
        assert_eq!((counted.passes, counted.time), (40, None));
        let requested = RenderDefaults {
            method: Some(Method::Vpl),
            passes: Some(3),
            time: Some(1.0),
            light_paths: Some(7),
            samples: Some(2),
            oversample: Some(4),
            clamp: Some(0.5),
            ..RenderDefaults::default()
        };
        let given = RenderConfig::default().resolve(requested, &scene);
        assert_eq!(
            (given.method, given.passes, given.light_paths, given.time),
            (Method::Vpl, 3, 7, Some(1.0))
        );
        assert_eq!(
            (given.samples, given.vpl.oversample, given.vpl.clamp),
            (2, 4, Some(0.5))
        );
        assert!(!given.auto_allocate);
        let bare =
            RenderConfig::default().resolve(RenderDefaults::default(), &RenderDefaults::default());
        assert_eq!(
            (bare.method, bare.passes, bare.light_paths, bare.time),
            (Method::Pt, DEFAULT_PASSES, DEFAULT_LIGHT_PATHS, None)
        );
        // The scene's VPL options go with its method, and with no other.
        let tuned = RenderDefaults {
            method: Some(Method::Vpl),
            glimit: Some(30.0),
            compensate: Some(true),
            oversample: Some(8),
            ..RenderDefaults::default()
        };
        let own = RenderConfig::default().resolve(RenderDefaults::default(), &tuned);
        assert_eq!(
            (own.vpl.glimit, own.vpl.compensate, own.vpl.oversample),
            (Some(30.0), true, 8)
        );
        let other = RenderDefaults {
            method: Some(Method::WisHybrid),
            ..RenderDefaults::default()
        };
        let other = RenderConfig::default().resolve(other, &tuned);
        assert_eq!(
            (other.vpl.glimit, other.vpl.compensate, other.vpl.oversample),
            (None, false, 1)
        );
        // Nothing fixes the allocation: the render chooses it, unless it is a shard.
        assert!(bare.auto_allocate);
        let shard = RenderConfig {
            shard: Some(crate::options::Shard { index: 0, count: 2 }),
            ..RenderConfig::default()
        };
        assert!(
            !shard
                .resolve(RenderDefaults::default(), &RenderDefaults::default())
                .auto_allocate
        );
    }
}
