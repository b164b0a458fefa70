//! The meshes and pictures a scene names, read in parallel before the scene is walked.
//!
//! The walk itself is sequential (ids, defaults and messages follow the document's order), but
//! most of a large scene's loading time is parsing its OBJ and PLY files and decoding its
//! textures, and those are independent. The walk takes each prefetched mesh and reports its
//! error, if any, at the element that names it, as a sequential read would; what the prefetch
//! could not resolve (an element the walk will refuse) it leaves to the walk.

use super::mesh::read_obj;
use super::Ctx;
use super::MeshData;
use crate::scene::ply::read_ply;
use anyhow::Result;
use rayon::prelude::*;
use roxmltree::Node;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

/// A mesh file as a shape reads it: its path, whether it is PLY, and `flip_tex_coords`.
pub(super) type MeshKey = (PathBuf, bool, bool);

/// Meshes read ahead of the walk, each taken once.
#[derive(Default)]
pub(super) struct MeshCache {
    meshes: HashMap<MeshKey, Result<MeshData>>,
}

impl MeshCache {
    /// The mesh of `key` if it was prefetched (and not yet taken).
    pub(super) fn take(&mut self, key: &MeshKey) -> Option<Result<MeshData>> {
        self.meshes.remove(key)
    }
}

/// Reads the mesh file of `key` as the `obj` or `ply` shape does.
pub(super) fn read_mesh(key: &MeshKey) -> Result<MeshData> {
    let (path, ply, flip_uv) = key;
    if *ply {
        let m = read_ply(path)?;
        Ok(MeshData {
            positions: m.positions,
            tris: m.triangles,
            normals: m.normals,
            uvs: m.uvs,
        })
    } else {
        read_obj(path, *flip_uv)
    }
}

/// Seconds spent reading ahead.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PrefetchSeconds {
    pub meshes: f64,
    pub textures: f64,
}

impl<'a, 'input> Ctx<'a, 'input> {
    /// Reads every mesh file and decodes every bitmap under `root`, in parallel.
    pub(super) fn prefetch(&mut self, root: Node<'a, 'input>) -> PrefetchSeconds {
        let mut meshes: Vec<MeshKey> = Vec::new();
        let mut pictures: Vec<(PathBuf, bool)> = Vec::new();
        for node in root.descendants().filter(Node::is_element) {
            let kind = node.attribute("type").unwrap_or_default();
            match (node.tag_name().name(), kind) {
                ("shape", "obj" | "ply") => {
                    if let Some((file, flip_uv)) = self.peek(node, "flip_tex_coords", true) {
                        meshes.push((self.base.join(file), kind == "ply", flip_uv));
                    }
                }
                ("texture", "bitmap") => {
                    if let Some((file, raw)) = self.peek(node, "raw", false) {
                        pictures.push((self.base.join(file), raw));
                    }
                }
                _ => {}
            }
        }
        meshes.sort();
        meshes.dedup();
        pictures.sort();
        pictures.dedup();
        let t0 = Instant::now();
        let read: Vec<(MeshKey, Result<MeshData>)> = meshes
            .into_par_iter()
            .map(|key| {
                let mesh = read_mesh(&key);
                (key, mesh)
            })
            .collect();
        self.meshes.meshes.extend(read);
        let t1 = Instant::now();
        // A picture that fails to decode is not cached: the walk decodes it again and reports.
        let bitmaps = &self.bitmaps;
        pictures.par_iter().for_each(|(path, raw)| {
            let _ = bitmaps.load(path, *raw);
        });
        PrefetchSeconds {
            meshes: (t1 - t0).as_secs_f64(),
            textures: t1.elapsed().as_secs_f64(),
        }
    }

    /// A plugin's `filename` and one boolean property, if both read cleanly.
    fn peek(&self, node: Node<'a, 'input>, flag: &str, default: bool) -> Option<(String, bool)> {
        let mut p = self.props(node).ok()?;
        let file = self.string(&mut p, "filename").ok()??;
        let value = self.boolean(&mut p, flag, default).ok()?;
        Some((file, value))
    }
}
