//! The `wisp` binary: default render, outputs, and bad input (non-zero exit, no output file).

mod common;

use common::wisp;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scene(name: &str) -> String {
    common::scene_dir(name).display().to_string()
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn default_command_renders_the_builtin_box() {
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(dir.path(), &["render", "--passes", "2", "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("wrote cornell-box.exr and cornell-box.png"),
        "{stdout}"
    );
    let img = wisp::film::Image::read_exr(&dir.path().join("cornell-box.exr")).unwrap();
    assert_eq!((img.width, img.height), (256, 256));
    assert!(dir.path().join("cornell-box.png").is_file());
}

#[test]
fn stats_json_has_phases_and_rays() {
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(
        dir.path(),
        &[
            "render",
            &scene("cornell-empty"),
            "--passes",
            "1",
            "--stats",
            "s.json",
            "-o",
            "e.exr",
            "--quiet",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    for phase in ["load", "build", "render", "output"] {
        assert!(
            json["phases"][phase].as_f64().unwrap() >= 0.0,
            "phase {phase}"
        );
    }
    // One camera ray per camera sample: the pilot allocation's samples in the one pass.
    let samples = json["allocations"][0]["allocation"]["samples"]
        .as_u64()
        .unwrap();
    assert_eq!(json["allocations"][0]["from_pass"].as_u64(), Some(0));
    assert_eq!(
        json["rays"]["camera"].as_u64().unwrap(),
        256 * 256 * samples
    );
    assert!(json["rays"]["shadow_direct"].as_u64().unwrap() > 0);
}

/// A VPL-only flag given to a method without VPLs (here the scene's default `pt`) is named in a
/// warning, and the render still runs; given to a VPL method, it draws no warning.
#[test]
fn vpl_flags_on_a_method_without_vpls_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-many-lights");
    let args = [
        "render",
        &scene,
        "--gather",
        "tree",
        "--glimit",
        "3",
        "--passes",
        "1",
        "--resolution",
        "8x8",
        "--quiet",
    ];
    let out = wisp(dir.path(), &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("pt (the scene's [render] table")
            && stderr.contains("ignores --glimit, --gather"),
        "{stderr}"
    );
    let out = wisp(dir.path(), &[&args[..], &["--method", "vpl"]].concat());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("has no VPLs"), "{stderr}");
}

fn assert_fails_cleanly(args: &[&str], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(dir.path(), args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        stderr.contains(needle),
        "{args:?}: expected '{needle}' in: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        files(dir.path()).is_empty(),
        "{args:?} left {:?}",
        files(dir.path())
    );
}

#[test]
fn missing_scene_fails_cleanly() {
    assert_fails_cleanly(&["render", "no/such/scene"], "no/such/scene");
}

#[test]
fn malformed_scene_fails_cleanly() {
    let src = tempfile::tempdir().unwrap();
    for f in ["scene.toml", "cornell-box.obj", "cornell-box.mtl"] {
        std::fs::copy(Path::new(&scene("cornell-box")).join(f), src.path().join(f)).unwrap();
    }
    let mtl = src.path().join("cornell-box.mtl");
    let text = std::fs::read_to_string(&mtl)
        .unwrap()
        .replacen("Kd 0.725", "Kd 1.725", 1);
    std::fs::write(&mtl, text).unwrap();
    assert_fails_cleanly(
        &["render", &src.path().display().to_string()],
        "cornell-box.mtl:1",
    );
}

#[test]
fn unwritable_output_fails_before_rendering() {
    assert_fails_cleanly(&["render", "-o", "missing-dir/out.exr"], "does not exist");
}

#[test]
fn zero_passes_is_refused() {
    assert_fails_cleanly(&["render", "--passes", "0"], "passes");
}

#[test]
fn output_equal_to_reference_is_refused_and_the_reference_survives() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("ref.exr");
    let out = wisp(
        dir.path(),
        &["render", "--passes", "1", "-o", "ref.exr", "--quiet"],
    );
    assert!(out.status.success());
    let before = std::fs::read(&reference).unwrap();
    let out = wisp(
        dir.path(),
        &["render", "--reference", "ref.exr", "-o", "ref.exr"],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("overwrite the reference"));
    assert_eq!(std::fs::read(&reference).unwrap(), before);
}

#[test]
fn bench_prints_the_figures_scripts_read() {
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(
        dir.path(),
        &[
            "bench",
            "--grid",
            "8",
            "--repeats",
            "1",
            "--light-paths",
            "64",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for key in [
        "raw_occluded_rays_per_s",
        "gather_shadow_rays_per_s",
        "gather_to_raw_ratio",
    ] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{key}=")))
            .unwrap_or_else(|| panic!("no {key} in {text}"));
        let value: f64 = line.split('=').nth(1).unwrap().parse().unwrap();
        assert!(value > 0.0, "{line}");
    }
}

#[test]
fn shards_merge_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-empty");
    for i in ["0/2", "1/2"] {
        let out = wisp(
            dir.path(),
            &[
                "render", &scene, "--method", "pt", "--passes", "4", "--shard", i, "--quiet",
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = wisp(
        dir.path(),
        &[
            "merge",
            "cornell-empty.part-0-of-2.exr",
            "cornell-empty.part-1-of-2.exr",
            "-o",
            "m.exr",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("4 passes"));
    // One shard twice: refused, naming the file, and nothing written.
    let twice = wisp(
        dir.path(),
        &[
            "merge",
            "cornell-empty.part-0-of-2.exr",
            "cornell-empty.part-0-of-2.exr",
            "-o",
            "twice.exr",
        ],
    );
    let stderr = String::from_utf8_lossy(&twice.stderr);
    assert!(
        !twice.status.success() && stderr.contains("both hold pass 0"),
        "{stderr}"
    );
    assert!(!dir.path().join("twice.exr").exists() && !dir.path().join("twice.png").exists());
    // Shards use the fixed allocation (one sample per pass unless told), so the whole render
    // they equal is the one with that allocation.
    let whole = wisp(
        dir.path(),
        &[
            "render",
            &scene,
            "--method",
            "pt",
            "--passes",
            "4",
            "--samples-per-pass",
            "1",
            "-o",
            "w.exr",
            "--quiet",
        ],
    );
    assert!(whole.status.success());
    let (m, w) = (
        wisp::film::Image::read_exr(&dir.path().join("m.exr")).unwrap(),
        wisp::film::Image::read_exr(&dir.path().join("w.exr")).unwrap(),
    );
    assert!(
        m.pixels == w.pixels,
        "merged shards differ from the whole render"
    );
}

#[test]
fn impossible_settings_fail_cleanly() {
    assert_fails_cleanly(&["render", "--method", "wis-step", "--knn", "0"], "--knn");
    assert_fails_cleanly(
        &["render", "--method", "vpl", "--light-paths", "0"],
        "--light-paths",
    );
    assert_fails_cleanly(&["render", "--time", "-1"], "--time");
    assert_fails_cleanly(&["render", "--target-error", "0"], "--target-error");
    assert_fails_cleanly(&["render", "--shard", "3/3"], "shard");
    assert_fails_cleanly(&["merge", "missing.exr", "-o", "out.exr"], "missing.exr");
    assert_fails_cleanly(&["render", "--glimit=-1"], "--glimit");
    assert_fails_cleanly(
        &["render", "--method", "vpl", "--glimit", "0", "--compensate"],
        "--compensate",
    );
    assert_fails_cleanly(&["render", "--shadow-roulette", "0"], "--shadow-roulette");
    assert_fails_cleanly(&["render", "--tree-samples", "0"], "--tree-samples");
    assert_fails_cleanly(
        &["render", "--gather", "tree", "--shadow-roulette", "0.1"],
        "--gather tree",
    );
    let cornell = scene("cornell-box");
    assert_fails_cleanly(
        &[
            "compare",
            &cornell,
            "--with",
            "vpl --bogus",
            "--time",
            "0.1",
        ],
        "--with \"vpl --bogus\"",
    );
}

#[test]
fn a_failed_render_leaves_existing_outputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let ok = wisp(
        dir.path(),
        &["render", "--passes", "1", "-o", "out.exr", "--quiet"],
    );
    assert!(ok.status.success());
    let read = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
    let (exr, png) = (read("out.exr"), read("out.png"));
    // A broken scene, then impossible settings: both fail after the output path is known.
    let broken = dir.path().join("broken");
    std::fs::create_dir(&broken).unwrap();
    std::fs::write(broken.join("scene.toml"), "mesh = \"m.obj\"\n[camera]\n").unwrap();
    for args in [
        vec!["render", "broken", "-o", "out.exr"],
        vec![
            "render", "--knn", "0", "--method", "wis-step", "-o", "out.exr",
        ],
    ] {
        let out = wisp(dir.path(), &args);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert_eq!(read("out.exr"), exr, "{args:?} changed out.exr");
        assert_eq!(read("out.png"), png, "{args:?} changed out.png");
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["broken", "out.exr", "out.png"],
        "temporary files left"
    );
}

#[test]
fn resolution_overrides_the_scene_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--resolution",
            "40x24",
            "--passes",
            "1",
            "-o",
            "small.exr",
            "--quiet",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let image = wisp::film::Image::read_exr(&dir.path().join("small.exr")).unwrap();
    assert_eq!((image.width, image.height), (40, 24));
    assert_fails_cleanly(&["render", "--resolution", "0x5"], "positive");
    assert_fails_cleanly(&["render", "--resolution", "100000x100000"], "exceeds");
    assert_fails_cleanly(&["render", "--resolution", "640*480"], "WxH");
}

/// Starts `wisp ARGS` in `dir`, sends it `signal` (as `kill -SIG` names it) at each of
/// `at_seconds` after its start, and waits for it to exit (at most 60 s).
fn interrupt(dir: &Path, args: &[&str], signal: &str, at_seconds: &[f64]) -> std::process::Output {
    let child = Command::new(env!("CARGO_BIN_EXE_wisp"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = std::time::Instant::now();
    for &t in at_seconds {
        let wait = std::time::Duration::from_secs_f64(t).saturating_sub(start.elapsed());
        std::thread::sleep(wait);
        let sent = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success(), "kill -{signal} failed");
    }
    let out = child.wait_with_output().unwrap();
    assert!(start.elapsed().as_secs() < 60, "the render did not stop");
    out
}

#[test]
fn an_interrupt_keeps_the_passes_done() {
    for signal in ["INT", "TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let args = [
            "render",
            "--resolution",
            "64x64",
            "--time",
            "120",
            "-o",
            "out.exr",
            "--stats",
            "stats.json",
            "--quiet",
        ];
        let out = interrupt(dir.path(), &args, signal, &[2.0]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {stderr}");
        assert!(stderr.contains("interrupted"), "{stderr}");
        let image = wisp::film::Image::read_exr(&dir.path().join("out.exr")).unwrap();
        assert!(image.pixels.iter().all(|p| p.is_finite()) && image.mean()[0] > 0.0);
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap())
                .unwrap();
        assert_eq!(stats["interrupted"], true);
        assert!(stats["passes"].as_u64().unwrap() >= 1, "{stats}");
        let names: Vec<String> = files(dir.path())
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["out.exr", "out.png", "stats.json"], "{signal}");
    }
}

#[test]
fn a_second_interrupt_exits_at_once_without_output() {
    let dir = tempfile::tempdir().unwrap();
    // One pass of a million light paths, every VPL gathered at every pixel (`--gather all`:
    // through the light tree the pass takes under a second): a minute of work.
    let args = [
        "render",
        "--method",
        "vpl",
        "--gather",
        "all",
        "--light-paths",
        "1000000",
        "--passes",
        "1",
        "--resolution",
        "32x32",
        "-o",
        "out.exr",
        "--quiet",
    ];
    let start = std::time::Instant::now();
    let out = interrupt(dir.path(), &args, "INT", &[1.0, 1.5]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted again"), "{stderr}");
    assert!(start.elapsed().as_secs_f64() < 10.0, "did not exit at once");
    assert!(files(dir.path()).is_empty(), "left {:?}", files(dir.path()));
}

#[test]
fn an_interrupted_render_resumes_from_its_checkpoint_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-box");
    // About 25 ms a pass: the interrupt at 0.5 s lands well inside the 120 passes.
    let args = |out: &str| -> Vec<String> {
        [
            "render",
            &scene,
            "--method",
            "vpl",
            "--light-paths",
            "2000",
            "--passes",
            "120",
            "--resolution",
            "16x16",
            "--quiet",
            "-o",
            out,
        ]
        .map(String::from)
        .to_vec()
    };
    let mut first = args("a.exr");
    first.extend(["--checkpoint".into(), "0".into()]);
    let first: Vec<&str> = first.iter().map(String::as_str).collect();
    let out = interrupt(dir.path(), &first, "INT", &[0.5]);
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let checkpoint = dir.path().join("a.checkpoint.exr");
    assert!(checkpoint.exists());

    let mut resumed = args("a.exr");
    resumed.extend(["--resume".into(), "a.checkpoint.exr".into()]);
    resumed.extend(["--checkpoint".into(), "0".into()]);
    let resumed: Vec<&str> = resumed.iter().map(String::as_str).collect();
    let out = wisp(dir.path(), &resumed);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !checkpoint.exists(),
        "a completed render removes its checkpoint"
    );

    let whole = args("b.exr");
    let whole: Vec<&str> = whole.iter().map(String::as_str).collect();
    assert!(wisp(dir.path(), &whole).status.success());
    let (a, b) = (
        wisp::film::Image::read_exr(&dir.path().join("a.exr")).unwrap(),
        wisp::film::Image::read_exr(&dir.path().join("b.exr")).unwrap(),
    );
    assert!(a.pixels == b.pixels, "the resumed render differs");

    // A checkpoint does not resume another render: the seed differs.
    let out = interrupt(dir.path(), &first, "INT", &[0.5]);
    assert_eq!(out.status.code(), Some(130));
    let mut other = args("c.exr");
    other.extend([
        "--resume".into(),
        "a.checkpoint.exr".into(),
        "--seed".into(),
        "9".into(),
    ]);
    let other: Vec<&str> = other.iter().map(String::as_str).collect();
    let out = wisp(dir.path(), &other);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("seed"), "{stderr}");
    assert!(!dir.path().join("c.exr").exists());
}

#[test]
fn the_predicted_memory_is_within_a_quarter_of_the_peak() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-box");
    // Millions of VPLs gathered at a few pixels (the VPLs dominate), and a large film.
    let cases: [&[&str]; 3] = [
        &[
            "--method",
            "vpl",
            "--light-paths",
            "2000000",
            "--resolution",
            "4x4",
            "--passes",
            "1",
        ],
        &[
            "--method",
            "wis-step",
            "--light-paths",
            "500000",
            "--resolution",
            "4x4",
            "--passes",
            "1",
        ],
        &[
            "--method",
            "pt",
            "--resolution",
            "1024x1024",
            "--samples-per-pass",
            "1",
            "--passes",
            "2",
        ],
    ];
    for extra in cases {
        let mut args = vec![
            "render", &scene, "--quiet", "-o", "m.exr", "--stats", "m.json",
        ];
        args.extend(extra);
        let out = wisp(dir.path(), &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("m.json")).unwrap())
                .unwrap();
        let m = &stats["memory"];
        let predicted: f64 = ["base", "scene", "film", "vpls"]
            .iter()
            .map(|k| m[k].as_f64().unwrap())
            .sum();
        let peak = stats["peak_memory_bytes"].as_f64().unwrap();
        let ratio = predicted / peak;
        println!("{extra:?}: predicted {predicted:.3e} B, peak {peak:.3e} B, ratio {ratio:.3}");
        assert!((0.75..=1.25).contains(&ratio), "{extra:?}: ratio {ratio}");
    }
}

/// Every shipped scene's default render (its `[render]` table: method, resampling, allocation)
/// fits the predicted-memory check on a 24 GiB machine such as CI's (a light tree once counted
/// over every shot VPL instead of the kept ones refused `ajar-door` at 24.1 GiB).
#[test]
fn every_shipped_scene_default_fits_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for path in common::shipped_scenes(false) {
        let scene = path.display().to_string();
        let args = [
            "render",
            &scene,
            "--time",
            "0.1",
            "--resolution",
            "8x8",
            "--max-memory",
            "20G",
            "--quiet",
            "-o",
            "out.exr",
        ];
        let out = wisp(dir.path(), &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{scene}: {stderr}");
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} scenes");
}

#[test]
fn a_render_that_would_not_fit_in_memory_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let start = std::time::Instant::now();
    // The case: two hundred million light paths in one pass (19.4 GiB of VPLs, 39.5 with
    // the light tree `--gather auto` builds for them).
    let args = [
        "render",
        "--method",
        "vpl",
        "--light-paths",
        "200000000",
        "--passes",
        "1",
        "--max-memory",
        "8G",
        "-o",
        "out.exr",
    ];
    let out = wisp(dir.path(), &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("needs about") && stderr.contains("--max-memory limit"),
        "{stderr}"
    );
    assert!(stderr.contains("lower --light-paths"), "{stderr}");
    assert!(files(dir.path()).is_empty());
    assert!(
        start.elapsed().as_secs() < 10,
        "refused only after {:?}",
        start.elapsed()
    );
    // Without a limit, the machine's available memory is the limit: two billion light paths
    // (some 395 GiB) fit nowhere this runs.
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--method",
            "vpl",
            "--light-paths",
            "2000000000",
            "--passes",
            "1",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("MemAvailable"),
        "{stderr}"
    );
    assert_fails_cleanly(&["render", "--max-memory", "lots"], "--max-memory");
}

#[test]
fn flip_prints_the_mean_and_writes_the_map_and_refuses_images_of_two_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = wisp::film::Image::new(24, 16);
    for (i, p) in a.pixels.iter_mut().enumerate() {
        *p = glam::Vec3::new(0.1 + (i % 7) as f32, 0.5, 2.0 * (i % 3) as f32);
    }
    let mut b = a.clone();
    b.pixels[100] *= 3.0;
    a.write_exr(&dir.path().join("a.exr")).unwrap();
    b.write_exr(&dir.path().join("b.exr")).unwrap();
    let mean = |out: &Output| -> f64 {
        let stdout = String::from_utf8_lossy(&out.stdout);
        stdout
            .lines()
            .find_map(|l| l.strip_prefix("mean_flip="))
            .unwrap_or_else(|| panic!("{stdout}"))
            .parse()
            .unwrap()
    };
    let same = wisp(dir.path(), &["flip", "a.exr", "a.exr"]);
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    assert_eq!(mean(&same), 0.0);
    let out = wisp(dir.path(), &["flip", "a.exr", "b.exr", "-o", "map.png"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let expected = wisp::report::flip::hdr_flip(&a, &b, wisp::report::flip::DEFAULT_PPD)
        .unwrap()
        .mean;
    // Printed to six decimals.
    assert!(
        (mean(&out) - expected).abs() <= 5e-7,
        "{} vs {expected}",
        mean(&out)
    );
    assert!(expected > 0.0);
    let map = image::open(dir.path().join("map.png")).unwrap();
    assert_eq!((map.width(), map.height()), (24, 16));

    wisp::film::Image::new(24, 15)
        .write_exr(&dir.path().join("c.exr"))
        .unwrap();
    let bad = wisp(dir.path(), &["flip", "a.exr", "c.exr", "-o", "bad.png"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("one size"));
    assert!(!dir.path().join("bad.png").exists());
}

/// Without `--quiet`, a render long enough to show the progress bar draws it on a terminal
/// and writes nothing but plain lines where stderr is not one (a pipe): no carriage returns,
/// no escape sequences, nothing a log would garble.
#[test]
fn progress_shows_on_a_terminal_only() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["render", "--time", "2.5", "--resolution", "48x48"];
    // stderr a pipe, as in a log: no bar, no carriage return, no escape sequence.
    let out = wisp(dir.path(), &args);
    assert!(out.status.success());
    for stream in [&out.stdout, &out.stderr] {
        let text = String::from_utf8_lossy(stream);
        assert!(!text.contains('\r') && !text.contains('\u{1b}'), "{text:?}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("wrote cornell-box.exr"), "{stdout}");
    // The same render on a pseudo-terminal (util-linux's `script`) draws the bar and its
    // message once the render has run for a second.
    let command = format!("{} {}", env!("CARGO_BIN_EXE_wisp"), args.join(" "));
    let tty = std::process::Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .current_dir(dir.path())
        .output()
        .expect("util-linux's script runs the render on a pseudo-terminal");
    assert!(tty.status.success());
    let text = String::from_utf8_lossy(&tty.stdout);
    assert!(
        text.contains('\u{1b}') && text.contains("passes (") && text.contains("of the budget"),
        "no progress bar on a terminal: {text:?}"
    );
}

/// A user's download renders as it is: every Bitterli scene file, with no options beyond a
/// small frame, exits 0 with no warning (notes about the upgrade and dropped triangles are
/// not warnings: the image does not depend on them).
#[test]
fn the_bitterli_scenes_render_without_a_warning() {
    let scenes = common::shared_scenes();
    let dir = tempfile::tempdir().unwrap();
    for f in common::BITTERLI_FILES {
        let path = scenes.join(f).display().to_string();
        let out = wisp(
            dir.path(),
            &[
                "render",
                &path,
                "--resolution",
                "32x18",
                "--passes",
                "1",
                "-o",
                "b.exr",
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{f}: {stderr}");
        assert!(!stderr.contains("warning"), "{f}: {stderr}");
        assert!(dir.path().join("b.exr").is_file(), "{f}");
    }
}

/// Destinations are checked before anything renders: an output onto one of the render's own
/// inputs (the scene file, its mesh and materials, its reference, a Mitsuba scene's texture),
/// two outputs onto one file, a symbolic link or a pipe are refused with a message naming
/// them, a non-zero exit, and no file created or changed.
#[test]
fn outputs_never_overwrite_inputs_each_other_or_special_files() {
    let dir = tempfile::tempdir().unwrap();
    let cb = dir.path().join("cb");
    std::fs::create_dir(&cb).unwrap();
    for f in std::fs::read_dir(common::scene_dir("cornell-box")).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, cb.join(f.file_name().unwrap())).unwrap();
    }
    let mh = dir.path().join("mh");
    std::fs::create_dir(&mh).unwrap();
    image::RgbImage::from_raw(1, 1, vec![200, 100, 50])
        .unwrap()
        .save(mh.join("t.png"))
        .unwrap();
    std::fs::write(
        mh.join("scene.xml"),
        "<scene version=\"3.0.0\"><sensor type=\"perspective\"><transform name=\"to_world\">\
         <lookat origin=\"0, 0, 3\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform><float name=\"fov\" value=\"40\"/>\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"8\"/><integer name=\"height\" value=\"8\"/></film></sensor>\
         <shape type=\"rectangle\"><bsdf type=\"diffuse\"><texture name=\"reflectance\" type=\"bitmap\">\
         <string name=\"filename\" value=\"t.png\"/></texture></bsdf></shape>\
         <emitter type=\"constant\"/></scene>",
    )
    .unwrap();
    let link = dir.path().join("link.exr");
    std::os::unix::fs::symlink(dir.path().join("target.exr"), &link).unwrap();
    let fifo = dir.path().join("fifo.exr");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let snapshot = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        let mut v: Vec<_> = walk(d)
            .into_iter()
            .map(|p| {
                let bytes = std::fs::read(&p).unwrap_or_default();
                (p, bytes)
            })
            .collect();
        v.sort();
        v
    };
    let p = |x: &Path| x.display().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![p(&cb), "-o".into(), p(&cb.join("scene.toml"))],
            "is an input of the render",
        ),
        (
            vec![p(&cb), "-o".into(), p(&cb.join("cornell-box.obj"))],
            "is an input of the render",
        ),
        (
            vec![p(&cb), "-o".into(), p(&cb.join("cornell-box.mtl"))],
            "is an input of the render",
        ),
        (
            vec![p(&cb), "-o".into(), p(&cb.join("reference.exr"))],
            "is an input of the render",
        ),
        (
            vec![p(&mh.join("scene.xml")), "-o".into(), p(&mh.join("t.png"))],
            "is an input of the render",
        ),
        (vec![p(&cb), "-o".into(), "out.png".into()], "would both be"),
        (
            vec![
                p(&cb),
                "-o".into(),
                "s.exr".into(),
                "--stats".into(),
                "s.exr".into(),
            ],
            "would both be",
        ),
        (
            vec![
                p(&cb),
                "-o".into(),
                "c.exr".into(),
                "--stats".into(),
                "c.png".into(),
            ],
            "would both be",
        ),
        (vec![p(&cb), "-o".into(), p(&link)], "symbolic link"),
        (vec![p(&cb), "-o".into(), p(&fifo)], "not a regular file"),
    ];
    for (args, needle) in cases {
        let before = snapshot(dir.path());
        let mut full = vec!["render".to_string()];
        full.extend(args.iter().cloned());
        full.extend(["--resolution", "8x8", "--passes", "1"].map(String::from));
        let refs: Vec<&str> = full.iter().map(String::as_str).collect();
        let out = wisp(dir.path(), &refs);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert_eq!(snapshot(dir.path()), before, "{args:?} changed files");
    }
}

/// Every regular file under `d`, recursively (pipes and links are listed, not read).
fn walk(d: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(d).unwrap() {
        let e = e.unwrap();
        let t = e.file_type().unwrap();
        if t.is_dir() {
            out.extend(walk(&e.path()));
        } else if t.is_file() {
            out.push(e.path());
        } else {
            out.push(e.path().with_extension("special"));
        }
    }
    out
}

/// A write that fails part-way (here the file-size limit, as a full disk would) is an error:
/// non-zero exit, the earlier image and preview left as they were, no temporary file behind.
#[test]
fn a_failed_write_keeps_the_old_outputs_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("out.exr"), "old exr").unwrap();
    std::fs::write(dir.path().join("out.png"), "old png").unwrap();
    // ulimit -f counts 512- or 1024-byte blocks: either way far below a 64 x 64 EXR, and
    // with SIGXFSZ ignored the write fails with EFBIG instead of killing the process.
    let script = format!(
        "ulimit -f 2 && trap '' XFSZ && exec {} render {} --resolution 64x64 --passes 1 -o out.exr",
        env!("CARGO_BIN_EXE_wisp"),
        scene("cornell-box")
    );
    let out = Command::new("sh")
        .arg("-c")
        .arg(&script)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("out.exr") || stderr.contains("out.png"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(dir.path().join("out.exr")).unwrap(),
        b"old exr"
    );
    assert_eq!(
        std::fs::read(dir.path().join("out.png")).unwrap(),
        b"old png"
    );
    let names: Vec<String> = files(dir.path())
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["out.exr", "out.png"], "{names:?}");
}

/// "Given on the command line" is whether the flag is on it, not whether its value differs
/// from the default: `--knn 16` and `--normalize escape` (both defaults) given to `pt` are named
/// in the warning like any other VPL flag, and the flags left at their defaults are not.
#[test]
fn an_explicit_flag_equal_to_its_default_counts_as_given() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-many-lights");
    let out = wisp(
        dir.path(),
        &[
            "render",
            &scene,
            "--method",
            "pt",
            "--knn",
            "16",
            "--normalize",
            "escape",
            "--passes",
            "1",
            "--resolution",
            "8x8",
            "--quiet",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let warning = stderr
        .lines()
        .find(|l| l.contains("has no VPLs"))
        .unwrap_or_else(|| panic!("no warning for --knn 16 --normalize escape: {stderr}"));
    assert!(
        warning.ends_with("pt (the command line) has no VPLs and ignores --knn, --normalize"),
        "{warning}"
    );
}

/// The `--help` line's rule for `--time`: after each pass, the render stops if another pass
/// as long as the last would end more than half a pass past the budget. So every pass but the
/// last ends before the budget, and the last one ends at most half a pass short of it (the
/// gap between two records is at least the pass, which is what the rule measures).
#[test]
fn time_stops_where_its_help_says() {
    let dir = tempfile::tempdir().unwrap();
    let help = wisp(dir.path(), &["render", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("the render ends within about half a pass of it")
            && help.contains("would end more than half a pass past the budget"),
        "{help}"
    );
    let budget = 1.0;
    let scene_dir = common::scene_dir("cornell-empty");
    let reference = scene_dir.join("reference.exr").display().to_string();
    let out = wisp(
        dir.path(),
        &[
            "render",
            &scene_dir.display().to_string(),
            "--method",
            "pt",
            "--time",
            &budget.to_string(),
            "--reference",
            &reference,
            "-o",
            "t.exr",
            "--quiet",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("t.convergence.csv")).unwrap();
    // The `seconds` column: render time after each pass, loading and the BVH build not counted.
    let seconds: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let (&last, before) = seconds.split_last().unwrap();
    for &s in before {
        assert!(
            s < budget,
            "a pass ended at {s} s, past the budget, and another followed"
        );
    }
    let gap = last - before.last().copied().unwrap_or(0.0);
    assert!(
        last + 0.5 * gap >= budget,
        "stopped at {last} s after a pass of at most {gap} s: another would have fit"
    );
    assert!(
        last < budget + gap,
        "{last} s: more than a pass past the budget"
    );
}

/// The `--help` line's rule for `--passes`: a pass is `--samples-per-pass` camera samples per
/// pixel and, for the VPL methods, one fresh set of `--light-paths` light paths; with one of the
/// two fixed, the other is 1 sample or 1024 light paths, not chosen per pass.
#[test]
fn a_pass_is_what_the_help_says() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("cornell-empty");
    let stats = |extra: &[&str]| -> serde_json::Value {
        let args = [
            &["render", &scene, "--method", "vpl", "--resolution", "16x16"][..],
            extra,
            &["--stats", "s.json", "-o", "p.exr", "--quiet"],
        ]
        .concat();
        let out = wisp(dir.path(), &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap()
    };
    let json = stats(&[
        "--passes",
        "3",
        "--samples-per-pass",
        "2",
        "--light-paths",
        "100",
    ]);
    assert_eq!(json["passes"].as_u64(), Some(3));
    assert_eq!(json["rays"]["camera"].as_u64(), Some(16 * 16 * 3 * 2));
    assert_eq!(json["light_paths"].as_u64(), Some(100));
    let vpls: Vec<u64> = json["pass_means"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["vpls"].as_u64().unwrap())
        .collect();
    assert!(
        vpls.len() == 3 && vpls.iter().any(|&v| v != vpls[0]),
        "one fresh set of light paths per pass: {vpls:?}"
    );
    let json = stats(&["--passes", "2", "--samples-per-pass", "2"]);
    assert_eq!(json["light_paths"].as_u64(), Some(1024));
    assert_eq!(json["allocations"].as_array().map(Vec::len), Some(0));
    let json = stats(&["--passes", "2", "--light-paths", "100"]);
    assert_eq!(json["rays"]["camera"].as_u64(), Some(16 * 16 * 2));
    assert_eq!(json["allocations"].as_array().map(Vec::len), Some(0));
    let json = stats(&["--passes", "2"]);
    assert!(
        !json["allocations"].as_array().unwrap().is_empty(),
        "neither fixed: chosen per pass"
    );
}

/// `-h` lists the everyday flags and fits one screen; `--help` lists every flag, grouped.
#[test]
fn short_help_fits_a_screen_and_long_help_groups_every_flag() {
    let dir = tempfile::tempdir().unwrap();
    let short = wisp(dir.path(), &["render", "-h"]);
    let short = String::from_utf8_lossy(&short.stdout);
    assert!(short.lines().count() <= 40, "{short}");
    for flag in ["--method", "--passes", "--time", "--output", "--reference"] {
        assert!(short.contains(flag), "-h lacks {flag}: {short}");
    }
    for knob in ["--knn", "--shard", "--backend"] {
        assert!(!short.contains(knob), "-h shows {knob}: {short}");
    }
    let long = wisp(dir.path(), &["render", "--help"]);
    let long = String::from_utf8_lossy(&long.stdout);
    for heading in [
        "Output:",
        "Time and samples:",
        "Error measurement:",
        "VPL remedies:",
        "Weighting:",
        "Light trees:",
        "Batch and recovery:",
        "Engine:",
    ] {
        assert!(long.contains(heading), "--help lacks {heading}");
    }
    for knob in [
        "--knn",
        "--shard",
        "--backend",
        "--tree-samples",
        "--max-memory",
    ] {
        assert!(long.contains(knob), "--help lacks {knob}");
    }
}
