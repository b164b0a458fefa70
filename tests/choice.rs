//! The automatic method choice: deterministic for any thread count, and able to tell a scene
//! that the VPL methods serve from one they do not.

mod common;

use std::path::Path;
use wisp::render::candidates::Choice;
use wisp::render::choice::choose;
use wisp::render::RenderConfig;
use wisp::scene::{load_scene, Scene};

fn chosen(scene: &Scene, threads: usize) -> Choice {
    let config = RenderConfig {
        threads,
        seed: 3,
        ..RenderConfig::default()
    };
    choose(scene, &config).unwrap()
}

fn print(name: &str, c: &Choice) {
    for t in &c.trials {
        println!(
            "{name}: {} relMSE {:.4e} work {:.3e} error x work {:.3e} {:?}",
            t.candidate.label, t.relmse, t.cost, t.error_work, t.disqualified
        );
    }
    println!("{name}: {}", c.summary());
}

/// The pilot's images and ray counts depend on the seed alone: one thread and two give the
/// same measurements, to the bit, and the same winner.
#[test]
fn the_choice_is_the_same_for_any_thread_count() {
    let scene = common::scene("cornell-box");
    let one = chosen(&scene, 1);
    let two = chosen(&scene, 2);
    print("cornell-box", &two);
    assert_eq!(one.chosen, two.chosen);
    assert_eq!(one.trials, two.trials);
    assert!(one.trials.len() >= 4, "pt, two compensated sums, wis-step");
}

fn load(dir: &Path, name: &str, xml: &str) -> Scene {
    let path = dir.join(format!("{name}.xml"));
    std::fs::write(&path, xml).unwrap();
    load_scene(&path).unwrap()
}

/// A sphere on a black ground under a directional light has no indirect light worth a VPL:
/// the path tracer must win. The closed box of the paper, lit through the gap of an ajar door
/// (`ajar-door`), is the VPL methods' case: a compensated sum must win there.
#[test]
fn the_path_tracer_wins_without_indirect_light_and_vpls_win_behind_a_door() {
    let dir = tempfile::tempdir().unwrap();
    let open = load(
        dir.path(),
        "open",
        "<scene version=\"3.0.0\"><sensor type=\"perspective\"><float name=\"fov\" value=\"40\"/>\
         <transform name=\"to_world\"><lookat origin=\"0, 1, 4\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform>\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"64\"/><integer name=\"height\" value=\"48\"/></film></sensor>\
         <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"4\"/><rotate x=\"1\" angle=\"-90\"/>\
         <translate y=\"-1\"/></transform><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.02\"/></bsdf></shape>\
         <shape type=\"sphere\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.5\"/></bsdf></shape>\
         <emitter type=\"directional\"><vector name=\"direction\" value=\"-1, -1, -1\"/>\
         <rgb name=\"irradiance\" value=\"2\"/></emitter></scene>",
    );
    let c = chosen(&open, 2);
    print("open", &c);
    assert_eq!(c.chosen.label, "pt", "{}", c.summary());

    let mut ajar = common::scene("ajar-door");
    ajar.defaults = Default::default();
    let c = chosen(&ajar, 2);
    print("ajar-door", &c);
    assert!(c.chosen.label.starts_with("vpl"), "{}", c.summary());
}
