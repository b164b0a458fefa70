//! Finds the system's Embree, generates bindings over `wrapper/wisp_embree.h` and compiles the
//! shim that hides the differences between Embree 3 and 4.
//!
//! Search order: `EMBREE_DIR` (with `include/` and `lib/`), then Embree 4 headers in the usual
//! prefixes, then Debian bookworm's Embree 3.13 (`libembree-dev`). Without the `embree` feature
//! (a pure-Rust build with `obvhs`) it only records the commit.

#[cfg(feature = "embree")]
use std::env;
#[cfg(feature = "embree")]
use std::path::{Path, PathBuf};

#[cfg(feature = "embree")]
struct Embree {
    major: u32,
    include: Option<PathBuf>,
    lib_dir: Option<PathBuf>,
}

#[cfg(feature = "embree")]
fn find_in(prefix: &Path) -> Option<Embree> {
    for (major, header) in [(4, "embree4/rtcore.h"), (3, "embree3/rtcore.h")] {
        if prefix.join("include").join(header).is_file() {
            let lib_dir = [
                "lib",
                "lib64",
                "lib/x86_64-linux-gnu",
                "lib/aarch64-linux-gnu",
            ]
            .iter()
            .map(|d| prefix.join(d))
            .find(|d| {
                let name = format!("libembree{major}.so");
                d.join(&name).exists() || d.join(format!("{name}.{major}")).exists()
            });
            return Some(Embree {
                major,
                include: Some(prefix.join("include")),
                lib_dir,
            });
        }
    }
    None
}

#[cfg(feature = "embree")]
fn find_embree() -> Option<Embree> {
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    if let Some(dir) = env::var_os("EMBREE_DIR") {
        let found = find_in(Path::new(&dir));
        if found.is_none() {
            println!(
                "cargo:warning=EMBREE_DIR={} has no include/embree4/rtcore.h or include/embree3/rtcore.h",
                Path::new(&dir).display()
            );
        }
        return found;
    }
    // Embree 4 wins over 3 in any prefix; Debian's 3.13 lives in /usr.
    let prefixes = ["/usr/local", "/opt/embree", "/opt/embree4", "/usr"];
    let found: Vec<Embree> = prefixes
        .iter()
        .filter_map(|p| find_in(Path::new(p)))
        .collect();
    let best = found.iter().map(|e| e.major).max()?;
    found.into_iter().find(|e| e.major == best)
}

fn main() {
    println!("cargo:rustc-env=WISP_GIT_COMMIT={}", git_commit());
    #[cfg(feature = "embree")]
    build_embree();
}

/// Finds Embree, compiles the shim, links the library and writes the bindings.
#[cfg(feature = "embree")]
fn build_embree() {
    println!("cargo:rerun-if-changed=wrapper/wisp_embree.h");
    println!("cargo:rerun-if-changed=wrapper/wisp_embree.c");

    let Some(embree) = find_embree() else {
        panic!(
            "\n\nwisp: Embree was not found.\n\
             Install Debian's Embree 3 and libclang (for bindgen):\n\
             \n    sudo apt-get install -y libembree-dev libclang-dev\n\n\
             or point EMBREE_DIR at an Embree 3 or 4 installation (with include/ and lib/),\n\
             or build the pure-Rust backend alone: cargo build --release --no-default-features --features obvhs\n"
        );
    };

    let mut clang_args = Vec::new();
    let mut shim = cc::Build::new();
    shim.file("wrapper/wisp_embree.c").warnings(true);
    if embree.major == 4 {
        clang_args.push("-DWISP_EMBREE4".to_string());
        shim.define("WISP_EMBREE4", None);
    }
    if let Some(include) = &embree.include {
        clang_args.push(format!("-I{}", include.display()));
        shim.include(include);
    }
    shim.compile("wisp_embree_shim");

    if let Some(lib_dir) = &embree.lib_dir {
        println!("cargo:rustc-link-search=native={}", lib_dir.display());
    }
    println!("cargo:rustc-link-lib=dylib=embree{}", embree.major);
    println!("cargo:rustc-env=WISP_EMBREE_MAJOR={}", embree.major);

    let bindings = bindgen::Builder::default()
        .header("wrapper/wisp_embree.h")
        .clang_args(&clang_args)
        .allowlist_function("rtc(NewDevice|ReleaseDevice|SetDeviceErrorFunction|GetDeviceError)")
        .allowlist_function("rtc(NewScene|ReleaseScene|CommitScene|SetSceneBuildQuality|SetSceneFlags|AttachGeometry)")
        .allowlist_function("rtc(NewGeometry|ReleaseGeometry|CommitGeometry|SetNewGeometryBuffer)")
        .allowlist_function("wisp_.*")
        .allowlist_type("RTC(Ray|RayHit|Ray16|RayHit16|Error|BuildQuality|SceneFlags|GeometryType|BufferType|Format)")
        .allowlist_var("RTC_(ERROR|BUILD_QUALITY|SCENE_FLAG|GEOMETRY_TYPE_TRIANGLE|BUFFER_TYPE|FORMAT_FLOAT3|FORMAT_UINT3).*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .layout_tests(true)
        .generate()
        .expect("bindgen failed on wrapper/wisp_embree.h");
    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR is set by cargo"));
    bindings
        .write_to_file(out.join("embree_bindings.rs"))
        .expect("cannot write the Embree bindings");
}

/// The commit being built (`git rev-parse --short=12 HEAD`), recorded in references; empty
/// outside a git checkout. Rebuilt when HEAD moves.
fn git_commit() -> String {
    for path in [".git/HEAD", ".git/refs/heads"] {
        if std::path::Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}
