//! Hostile and careless input (issue 31): each case is refused with a message naming the file
//! (and line) and the real cause, before anything renders, or renders correctly; none crashes,
//! hangs or writes a silently wrong image.

mod common;

use common::wisp;
use std::path::{Path, PathBuf};
use std::process::Output;
use wisp::scene::load_scene_with;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The error of loading `path` (which must fail), as one string with its causes.
fn load_error(path: &Path, approximate: bool) -> String {
    match load_scene_with(path, approximate) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => format!("{e:#}"),
    }
}

/// A Mitsuba 3 scene of one sphere under a constant environment, with `body` inside it.
fn mitsuba(body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">\n\
         <sensor type=\"perspective\"><float name=\"fov\" value=\"40\"/>\
         <transform name=\"to_world\"><lookat origin=\"0,0,3\" target=\"0,0,0\" up=\"0,1,0\"/></transform>\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"8\"/><integer name=\"height\" value=\"8\"/></film>\
         </sensor>\n<emitter type=\"constant\"/>\n{body}\n</scene>\n"
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

// --- Crashes: recursion that input drives -------------------------------------------------

#[test]
fn a_bsdf_that_refers_to_itself_is_a_cycle_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "self.xml",
        &mitsuba(
            "<bsdf type=\"twosided\" id=\"white\"><ref id=\"white\"/></bsdf>\n\
             <shape type=\"sphere\"><ref id=\"white\"/></shape>",
        ),
    );
    let e = load_error(&path, false);
    assert!(e.contains("self.xml:4: <ref>"), "{e}");
    assert!(
        e.contains("a cycle of references: 'white' (line 4) holds 'white' (line 4)"),
        "{e}"
    );
}

#[test]
fn two_bsdfs_that_refer_to_each_other_are_a_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "ab.xml",
        &mitsuba(
            "<bsdf type=\"twosided\" id=\"a\"><ref id=\"b\"/></bsdf>\n\
             <bsdf type=\"mask\" id=\"b\"><ref id=\"a\"/></bsdf>\n\
             <shape type=\"sphere\"><ref id=\"a\"/></shape>",
        ),
    );
    let e = load_error(&path, false);
    assert!(
        e.contains("ab.xml:5: <ref>: a cycle of references: 'a' (line 4) holds 'b' (line 5) holds 'a' (line 4)"),
        "{e}"
    );
}

#[test]
fn a_hundred_thousand_nested_bsdfs_are_refused_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let n = 100_000;
    let body = format!(
        "<shape type=\"sphere\">{}<bsdf type=\"diffuse\"/>{}</shape>",
        "<bsdf type=\"twosided\">".repeat(n),
        "</bsdf>".repeat(n)
    );
    write(dir.path(), "deep.xml", &mitsuba(&body));
    // Through the binary: a stack overflow would abort it (exit 134), not fail with a message.
    let out = wisp(
        dir.path(),
        &["render", "deep.xml", "--passes", "1", "-o", "d.exr"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out)
            .contains("deep.xml:4: <bsdf type=\"twosided\">: BSDFs nested more than 16 deep"),
        "{}",
        stderr(&out)
    );
    assert!(!dir.path().join("d.exr").exists());
}

// --- Silent wrong output ---------------------------------------------------------------------

/// A copy of the shipped scene `name` in `dir`, with `edit` applied to the text of its file
/// `file`.
fn edited_copy(dir: &Path, name: &str, file: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let from = common::scene_dir(name);
    let to = dir.join(name);
    std::fs::create_dir_all(&to).unwrap();
    for entry in std::fs::read_dir(&from).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }
    let target = to.join(file);
    let text = std::fs::read_to_string(&target).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit changed nothing");
    std::fs::write(&target, edited).unwrap();
    to
}

#[test]
fn usemtl_naming_no_material_is_an_error_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cb = edited_copy(dir.path(), "cornell-box", "cornell-box.obj", |t| {
        t.replacen("usemtl ", "usemtl nosuch-", 1)
    });
    let line = std::fs::read_to_string(cb.join("cornell-box.obj"))
        .unwrap()
        .lines()
        .position(|l| l.starts_with("usemtl nosuch-"))
        .unwrap()
        + 1;
    let e = load_error(&cb.join("scene.toml"), false);
    assert!(
        e.contains(&format!("cornell-box.obj:{line}: usemtl 'nosuch-")),
        "{e}"
    );
    assert!(
        e.contains("cornell-box.mtl defines no such material"),
        "{e}"
    );
}

#[test]
fn usemtl_without_an_mtllib_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let cb = edited_copy(dir.path(), "cornell-box", "cornell-box.obj", |t| {
        t.lines()
            .filter(|l| !l.starts_with("mtllib"))
            .map(|l| format!("{l}\n"))
            .collect()
    });
    let e = load_error(&cb.join("scene.toml"), false);
    assert!(
        e.contains("but the OBJ has no mtllib defining materials"),
        "{e}"
    );
}

#[test]
fn an_exposure_that_is_not_a_finite_number_of_stops_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["nan", "inf", "-inf", "1e308", "127"] {
        let flag = format!("--exposure={bad}");
        let out = wisp(
            dir.path(),
            &["render", &flag, "--passes", "1", "-o", "e.exr"],
        );
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(
            e.contains("--exposure")
                && e.contains("must be a finite number of stops within \u{b1}126"),
            "{bad}: {e}"
        );
        assert!(!dir.path().join("e.exr").exists());
    }
}

#[test]
fn an_exposure_that_scales_past_f32_shows_white_not_black() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.png");
    let img = wisp::film::Image {
        width: 1,
        height: 1,
        pixels: vec![glam::Vec3::splat(1e30)],
    };
    img.write_png(&path, 126.0).unwrap();
    let png = image::open(&path).unwrap().to_rgb8();
    assert_eq!(png.get_pixel(0, 0).0, [255, 255, 255]);
}

/// The statistics JSON of a render of `scene` with `args`, which must succeed.
fn render_stats(dir: &Path, scene: &Path, args: &[&str]) -> serde_json::Value {
    let scene = scene.display().to_string();
    let mut all = vec!["render", &scene, "--resolution", "32x32", "--passes", "2"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["-o", "r.exr", "--stats", "r.json", "--quiet"]);
    let out = wisp(dir, &all);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap()
}

#[test]
fn a_point_light_of_3e38_renders_a_finite_image_with_pt() {
    // Its power (the sum of three channels of 3e38, times 4 pi) was summed in f32: infinite,
    // and every sample was dropped as non-finite (a black image).
    let dir = tempfile::tempdir().unwrap();
    let cp = edited_copy(dir.path(), "cornell-closed-point", "scene.toml", |t| {
        let at = t.find("intensity = [").unwrap();
        let end = at + t[at..].find(']').unwrap();
        format!("{}intensity = [3e38, 3e38, 3e38{}", &t[..at], &t[end..])
    });
    let json = render_stats(dir.path(), &cp, &["--method", "pt"]);
    assert_eq!(json["nonfinite_samples"].as_u64(), Some(0), "{json}");
    let mean = json["image_mean"][0].as_f64().unwrap();
    assert!(mean > 1e30 && mean.is_finite(), "{mean}");
    let img = wisp::film::Image::read_exr(&dir.path().join("r.exr")).unwrap();
    assert!(img.pixels.iter().all(|c| c.is_finite()));
}

#[test]
fn a_mitsuba_radiance_of_3e38_writes_no_infinite_pixel_and_warns_of_dropped_samples() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "hot.xml",
        &mitsuba(
            "<shape type=\"sphere\"><emitter type=\"area\"><rgb name=\"radiance\" value=\"3e38\"/></emitter></shape>\n\
             <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"5\"/><translate value=\"0,0,-2\"/></transform></shape>",
        ),
    );
    let json = render_stats(dir.path(), &path, &["--method", "pt"]);
    let img = wisp::film::Image::read_exr(&dir.path().join("r.exr")).unwrap();
    assert!(
        img.pixels.iter().all(|c| c.is_finite()),
        "an infinite pixel"
    );
    // Some samples of 3e38 still overflow inside the estimator: they are counted and the
    // render says so, with their share.
    let dropped = json["nonfinite_samples"].as_u64().unwrap();
    assert!(dropped > 0, "{json}");
    let warnings = json["warnings"].to_string();
    assert!(
        warnings.contains(&format!("{dropped} of "))
            && warnings.contains("were not finite and were dropped"),
        "{warnings}"
    );
}

#[test]
fn the_vpl_methods_refuse_lights_whose_power_overflows_their_f32_light_paths() {
    // Ke 1e34 rendered an all-black vpl image (93% of the samples dropped) with exit 0.
    let dir = tempfile::tempdir().unwrap();
    let cb = edited_copy(dir.path(), "cornell-box", "cornell-box.mtl", |t| {
        t.lines()
            .map(|l| {
                if l.starts_with("Ke ") {
                    "Ke 1e34 1e34 1e34\n".to_string()
                } else {
                    format!("{l}\n")
                }
            })
            .collect()
    });
    let scene = cb.display().to_string();
    let out = wisp(
        dir.path(),
        &[
            "render", &scene, "--method", "vpl", "--passes", "1", "-o", "v.exr",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains("method vpl cannot render this scene: its lights emit 4.288e38 in a colour channel, past the 1e30"),
        "{e}"
    );
    assert!(!dir.path().join("v.exr").exists());
}

// --- Hangs and unbounded use ----------------------------------------------------------------

#[test]
fn a_device_as_the_mesh_or_mtllib_is_refused_not_read_until_memory_runs_out() {
    let dir = tempfile::tempdir().unwrap();
    let cb = edited_copy(dir.path(), "cornell-box", "scene.toml", |t| {
        let at = t.find("mesh = ").unwrap();
        let end = at + t[at..].find('\n').unwrap();
        format!("{}mesh = \"/dev/zero\"{}", &t[..at], &t[end..])
    });
    let e = load_error(&cb.join("scene.toml"), false);
    assert!(
        e.contains("mesh \"/dev/zero\": /dev/zero: a device, not a regular file"),
        "{e}"
    );
    let cb = edited_copy(dir.path(), "cornell-box", "cornell-box.obj", |t| {
        t.replace("mtllib cornell-box.mtl", "mtllib ../../../../../dev/zero")
    });
    let e = load_error(&cb.join("scene.toml"), false);
    assert!(e.contains("a device, not a regular file"), "{e}");
}

#[test]
fn a_device_as_a_mitsuba_ply_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "dev.xml",
        &mitsuba("<shape type=\"ply\"><string name=\"filename\" value=\"/dev/zero\"/></shape>"),
    );
    let e = load_error(&path, false);
    assert!(e.contains("/dev/zero: a device, not a regular file"), "{e}");
}

#[test]
fn a_fifo_as_the_mesh_is_refused_not_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let cb = edited_copy(dir.path(), "cornell-box", "scene.toml", |t| {
        format!("{t}# its mesh is a FIFO\n")
    });
    let obj = cb.join("cornell-box.obj");
    std::fs::remove_file(&obj).unwrap();
    let status = std::process::Command::new("mkfifo")
        .arg(&obj)
        .status()
        .unwrap();
    assert!(status.success());
    // Through the binary, with a bound: a blocked open would hang the test, not fail it.
    let scene = cb.display().to_string();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wisp"))
        .args(["render", &scene, "--passes", "1", "-o", "f.exr"])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed().as_secs() > 30 {
            child.kill().unwrap();
            panic!("wisp blocked on a FIFO mesh");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("cornell-box.obj: a FIFO, not a regular file"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn an_input_file_above_the_size_limit_is_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_dir("cornell-box").display().to_string();
    let out = wisp(
        dir.path(),
        &[
            "render",
            &scene,
            "--max-file-size",
            "1K",
            "--passes",
            "1",
            "-o",
            "s.exr",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains("cornell-box.obj: ")
            && e.contains(
                "bytes, above the limit of 1024 bytes per input file (--max-file-size raises it)"
            ),
        "{e}"
    );
    assert!(!dir.path().join("s.exr").exists());
}

#[test]
fn counts_at_4294967295_are_refused_naming_the_flag_and_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let big = "4294967295";
    let cases: [(&[&str], &str); 7] = [
        (
            &["--samples-per-pass", big],
            "--samples-per-pass 4294967295 is above its bound of 65536",
        ),
        (
            &[
                "--method",
                "vpl",
                "--glimit",
                "30",
                "--compensate",
                "--compensation-rays",
                big,
            ],
            "--compensation-rays 4294967295 is above its bound of 1024",
        ),
        (
            &["--norm-rays", big],
            "--norm-rays 4294967295 is above its bound of 1024",
        ),
        (
            &["--norm-walks", big],
            "--norm-walks 4294967295 is above its bound of 4194304",
        ),
        (
            &["--visibility-rays", big],
            "--visibility-rays 4294967295 is above its bound of 1024",
        ),
        (
            &["--boundary-probes", big],
            "--boundary-probes 4294967295 is above its bound of 1024",
        ),
        (
            &["--threads", "100000"],
            "--threads 100000 is above its bound of 1024",
        ),
    ];
    for (flags, want) in cases {
        let mut args = vec![
            "render",
            "--resolution",
            "8x8",
            "--passes",
            "1",
            "-o",
            "c.exr",
        ];
        args.extend_from_slice(flags);
        let out = wisp(dir.path(), &args);
        assert_eq!(out.status.code(), Some(1), "{flags:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(want), "{flags:?}: {}", stderr(&out));
        assert!(!dir.path().join("c.exr").exists());
    }
}

#[test]
fn bench_grid_and_flip_ppd_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    for grid in ["100000", "0"] {
        let out = wisp(dir.path(), &["bench", "--grid", grid]);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        assert!(
            stderr(&out).contains(&format!(
                "--grid {grid}: the receivers' raster must be 1 to 1024 on a side"
            )),
            "{}",
            stderr(&out)
        );
    }
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--resolution",
            "8x8",
            "--passes",
            "1",
            "-o",
            "r.exr",
            "--quiet",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    for ppd in ["1e30", "inf", "0"] {
        let out = wisp(dir.path(), &["flip", "r.exr", "r.exr", "--ppd", ppd]);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        assert!(
            stderr(&out).contains("pixels per degree of at most 1000"),
            "{}",
            stderr(&out)
        );
    }
}

#[test]
fn a_timed_shard_does_not_count_two_billion_pass_numbers_first() {
    // With --time alone the render has 2^31 passes; a shard's were found by filtering all of
    // them (4.8 s before the first pass of a 0.3 s budget).
    let dir = tempfile::tempdir().unwrap();
    let start = std::time::Instant::now();
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--resolution",
            "8x8",
            "--time",
            "0.3",
            "--shard",
            "1/2",
            "-o",
            "s.exr",
            "--quiet",
        ],
    );
    let seconds = start.elapsed().as_secs_f64();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(seconds < 3.0, "{seconds} s for a 0.3 s budget");
}

#[test]
fn sixteen_thousand_mitsuba_shapes_without_ids_load_in_linear_time() {
    // Each default name ("bsdf-line-N") found its line by scanning the file from its start.
    let dir = tempfile::tempdir().unwrap();
    let body: Vec<String> = (0..16_000)
        .map(|i| {
            format!(
                "<shape type=\"rectangle\"><transform name=\"to_world\">\
                 <translate value=\"{i},0,-5\"/></transform></shape>"
            )
        })
        .collect();
    let path = write(dir.path(), "many.xml", &mitsuba(&body.join("\n")));
    let start = std::time::Instant::now();
    let (scene, _) = load_scene_with(&path, false).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    assert_eq!(scene.triangle_count(), 32_000);
    // The default names still carry their lines: the last shape is on line 4 + 15999.
    assert!(
        scene.objects.last().is_some_and(|o| o.contains("16003")),
        "{:?}",
        scene.objects.last()
    );
    assert!(
        seconds < 1.5,
        "{seconds} s to load 16,000 shapes (3 s before)"
    );
}

// --- Messages -------------------------------------------------------------------------------

#[test]
fn a_memory_refusal_names_where_its_light_paths_and_method_came_from() {
    // It blamed "1048576 light paths" the user never gave: the automatic allocation's most.
    let dir = tempfile::tempdir().unwrap();
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--max-memory",
            "100M",
            "--passes",
            "1",
            "-o",
            "m.exr",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let e = stderr(&out);
    for want in [
        "this vpl (method from the scene's [render] table",
        "light paths per pass (the most the automatic allocation may choose, as neither \
         --light-paths nor --samples-per-pass is given)",
        "give --light-paths (and --samples-per-pass) to fix the passes",
        "or render with --method pt",
    ] {
        assert!(e.contains(want), "{want}: {e}");
    }
    let out = wisp(
        dir.path(),
        &[
            "render",
            "--max-memory",
            "100M",
            "--light-paths",
            "1000000",
            "--passes",
            "1",
            "-o",
            "m.exr",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("1000000 light paths per pass (from --light-paths)"),
        "{}",
        stderr(&out)
    );
    assert!(!dir.path().join("m.exr").exists());
}
