//! Interrupt and resume: a render stopped after some passes and continued from its film and
//! state (in memory, and through a checkpoint file) is bit-identical to one that ran through.

mod common;

use std::sync::Arc;
use wisp::options::{Method, Shard};
use wisp::render::shard::{read_checkpoint, write_checkpoint, Provenance};
use wisp::render::{render, render_observed, Observer, PassReport, RenderConfig, Resume};

/// Stops a render after `after` passes of this run.
struct StopAfter {
    after: u32,
    seen: u32,
}

impl Observer for StopAfter {
    fn pass_done(&mut self, _: &PassReport) -> Option<String> {
        self.seen += 1;
        None
    }

    fn stop_requested(&self) -> bool {
        self.seen >= self.after
    }
}

#[test]
fn a_resumed_render_is_bit_identical_to_an_uninterrupted_one() {
    let scene = common::scene_at("cornell-box", 24);
    let dir = tempfile::tempdir().unwrap();
    // The path tracer with its automatic allocation (replanned at passes 2, 4 and 8, so the
    // state carries decisions), the VPL sum and a weighted method with fixed allocations.
    let configs = [
        RenderConfig {
            method: Method::Pt,
            passes: 11,
            auto_allocate: true,
            seed: 5,
            ..RenderConfig::default()
        },
        RenderConfig {
            method: Method::Vpl,
            passes: 7,
            light_paths: 256,
            samples: 2,
            seed: 5,
            ..RenderConfig::default()
        },
        RenderConfig {
            method: Method::WisStep,
            passes: 7,
            light_paths: 256,
            seed: 5,
            ..RenderConfig::default()
        },
    ];
    for config in configs {
        let name = config.method.name();
        let whole = render(&scene, &config).unwrap();
        let mut stop = StopAfter { after: 3, seen: 0 };
        let first = render_observed(&scene, &config, &mut stop).unwrap();
        assert!(first.stats.interrupted, "{name}");
        assert_eq!(first.state.passes_done, 3, "{name}");

        // Through a checkpoint file: the film and the state come back exactly.
        let path = dir.path().join(format!("{name}.checkpoint.exr"));
        let shard = Shard { index: 0, count: 1 };
        let provenance = Provenance::of(&scene, &config, shard, first.state.passes_done);
        write_checkpoint(&first.accumulator, &provenance, &first.state, &path).unwrap();
        let (accumulator, read_provenance, state) = read_checkpoint(&path).unwrap();
        assert_eq!(read_provenance, provenance, "{name}");
        // (Debug: the pilot's predicted relMSE is NaN, which == would never match.)
        assert_eq!(format!("{state:?}"), format!("{:?}", first.state), "{name}");
        assert!(
            accumulator == first.accumulator,
            "{name}: film differs after reading"
        );

        let resumed = RenderConfig {
            resume: Some(Arc::new(Resume { accumulator, state })),
            ..config.clone()
        };
        let second = render(&scene, &resumed).unwrap();
        assert!(!second.stats.interrupted);
        assert_eq!(second.stats.passes, config.passes, "{name}");
        assert!(
            second.image.pixels == whole.image.pixels,
            "{name}: resumed image differs"
        );
        let (a, b) = second.accumulator.halves();
        let (c, d) = whole.accumulator.halves();
        assert!(a.pixels == c.pixels && b.pixels == d.pixels, "{name}");
        assert_eq!(
            second.state.counters.rays, whole.state.counters.rays,
            "{name}"
        );
        let decisions = |s: &wisp::render::RenderState| format!("{:?}", s.decisions);
        assert_eq!(decisions(&second.state), decisions(&whole.state), "{name}");
    }
}

#[test]
fn a_checkpoint_of_another_render_is_refused() {
    let scene = common::scene_at("cornell-box", 8);
    let config = RenderConfig {
        method: Method::Vpl,
        passes: 4,
        light_paths: 64,
        seed: 1,
        ..RenderConfig::default()
    };
    let shard = Shard { index: 0, count: 1 };
    let p = Provenance::of(&scene, &config, shard, 2);
    let path = std::path::Path::new("c.exr");
    assert!(p.check_resumable_by(&p, path).is_ok());
    let other_seed = RenderConfig {
        seed: 2,
        ..config.clone()
    };
    let err = format!(
        "{:#}",
        p.check_resumable_by(&Provenance::of(&scene, &other_seed, shard, 0), path)
            .unwrap_err()
    );
    assert!(err.contains("seed") && err.contains("c.exr"), "{err}");
    let other_method = RenderConfig {
        method: Method::WisStep,
        ..config.clone()
    };
    let err = p
        .check_resumable_by(&Provenance::of(&scene, &other_method, shard, 0), path)
        .unwrap_err();
    assert!(format!("{err:#}").contains("settings"));
    let longer = RenderConfig {
        passes: 8,
        ..config
    };
    let err = p
        .check_resumable_by(&Provenance::of(&scene, &longer, shard, 0), path)
        .unwrap_err();
    assert!(format!("{err:#}").contains("passes"));
}

/// A checkpoint of 3 of 6 passes of a VPL render of the Cornell box at 8 x 8, written to `path`
/// by the renderer's own writer; returns it as written.
fn written_checkpoint(
    path: &std::path::Path,
) -> (wisp::render::RenderOutput, Provenance, wisp::scene::Scene) {
    let scene = common::scene_at("cornell-box", 8);
    let config = RenderConfig {
        method: Method::Vpl,
        passes: 6,
        light_paths: 64,
        samples: 2,
        seed: 1,
        ..RenderConfig::default()
    };
    let mut stop = StopAfter { after: 3, seen: 0 };
    let first = render_observed(&scene, &config, &mut stop).unwrap();
    let shard = Shard { index: 0, count: 1 };
    let provenance = Provenance::of(&scene, &config, shard, first.state.passes_done);
    write_checkpoint(&first.accumulator, &provenance, &first.state, path).unwrap();
    (first, provenance, scene)
}

/// Replaces `from` by `to` (of the same length) in the bytes of `path`, once; the EXR header
/// holds the state's TOML as plain text.
fn edit_bytes(path: &std::path::Path, from: &str, to: &str) {
    assert_eq!(from.len(), to.len());
    let mut bytes = std::fs::read(path).unwrap();
    let at = bytes
        .windows(from.len())
        .position(|w| w == from.as_bytes())
        .unwrap_or_else(|| panic!("'{from}' is not in {}", path.display()));
    bytes[at..at + to.len()].copy_from_slice(to.as_bytes());
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn an_edited_checkpoint_state_is_refused_by_its_checksum() {
    let dir = tempfile::tempdir().unwrap();
    for (from, to) in [
        ("passes_done = 3", "passes_done = 1"),
        ("half_samples = [4, 2]", "half_samples = [2, 2]"),
        ("light_paths_done = 192.0", "light_paths_done = 128.0"),
        ("\"passes\":[0,1,2]", "\"passes\":[0,1,4]"),
    ] {
        let path = dir.path().join("c.checkpoint.exr");
        written_checkpoint(&path);
        assert!(read_checkpoint(&path).is_ok());
        edit_bytes(&path, from, to);
        let err = format!("{:#}", read_checkpoint(&path).unwrap_err());
        assert!(
            err.contains("c.checkpoint.exr: the checksum does not match"),
            "{from}: {err}"
        );
    }
}

/// An edit of a render state.
type Edit = fn(&mut wisp::render::RenderState);

#[test]
fn a_checkpoint_state_that_disagrees_with_its_pass_list_is_refused() {
    // Written through the writer, so the checksum is right: the state itself is checked.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.checkpoint.exr");
    let (first, provenance, _) = written_checkpoint(&path);
    let cases: [(&str, Edit); 4] = [
        ("says 1 passes done, but the pass list holds 3", |s| {
            s.passes_done = 1
        }),
        ("samples per half [2, 2] are not the [4, 2]", |s| {
            s.half_samples = [2, 2]
        }),
        ("128 light paths done are not the 192", |s| {
            s.light_paths_done = 128.0
        }),
        ("2 pass means for 3 passes", |s| {
            s.pass_means.pop();
        }),
    ];
    for (want, edit) in cases {
        let mut state = first.state.clone();
        edit(&mut state);
        write_checkpoint(&first.accumulator, &provenance, &state, &path).unwrap();
        let err = format!("{:#}", read_checkpoint(&path).unwrap_err());
        assert!(err.contains(want), "{want}: {err}");
    }
    // The film's passes per half against the list: the list of 3 passes with the film of 3
    // passes and a state of 2.
    let two = provenance
        .clone()
        .with_passes_done(Shard { index: 0, count: 1 }, 2);
    let mut state = first.state.clone();
    state.passes_done = 2;
    write_checkpoint(&first.accumulator, &two, &state, &path).unwrap();
    let err = format!("{:#}", read_checkpoint(&path).unwrap_err());
    assert!(
        err.contains("half 0 of the sums holds 2 passes, but the pass list names 1"),
        "{err}"
    );
}
