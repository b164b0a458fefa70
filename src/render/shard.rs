//! Sharded rendering: `render --shard I/N` renders passes `I, I+N, I+2N, ...` and writes a
//! partial file; `merge` adds partial files and resolves the image.
//!
//! A partial file is an EXR with the layers `direct`, `numerator`, `denominator` and `passes`.
//! The sums are f64; EXR has no f64 samples, so each sum is stored bit for bit as two u32
//! channels (`.hi`, `.lo`), for the even and the odd passes separately (`h0`, `h1`), which keeps
//! the merge exact and the half-buffer noise estimates available.
//!
//! Each partial file carries its [`Provenance`] (the header attribute `wisp.partial`, JSON):
//! the scene's content hash, the settings that change the image, the seed, the shard and
//! the passes it holds. A merge adds only partials of one render, each pass once, and says
//! which passes or shards are missing.

use super::{RenderConfig, RenderState};
use crate::film::accumulator::HalfSums;
use crate::film::{write_atomically, Accumulator};
use crate::options::Shard;
use crate::scene::Scene;
use anyhow::{anyhow, bail, Context, Result};
use exr::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The header attribute that holds a partial file's [`Provenance`].
const PROVENANCE_ATTRIBUTE: &str = "wisp.partial";

/// The header attribute that holds a checkpoint's [`RenderState`].
const STATE_ATTRIBUTE: &str = "wisp.state";

/// The header attribute that holds the [`checksum`] over a partial file's sums, provenance and
/// state: an edited file (a pass count, a sample count, a pixel) is refused.
const CHECKSUM_ATTRIBUTE: &str = "wisp.checksum";

/// A 64-bit checksum over the sums of `acc` (bit for bit), its passes per half, and the text
/// of the provenance and of the state. Not cryptographic: it finds edits and damage, not a
/// forger who recomputes it.
fn checksum(acc: &Accumulator, provenance: &str, state: Option<&str>) -> u64 {
    use crate::sampling::mix64;
    let mut h = 0x6a09_e667_f3bc_c908u64;
    let mut eat = |x: u64| h = mix64(h ^ x);
    eat(u64::from(acc.width()) << 32 | u64::from(acc.height()));
    for half in 0..2 {
        let sums = acc.half(half);
        eat(u64::from(sums.passes));
        for (d, n) in sums.direct.iter().zip(&sums.numerator) {
            d.iter().chain(n).for_each(|v| eat(v.to_bits()));
        }
        sums.denominator.iter().for_each(|v| eat(v.to_bits()));
    }
    let mut text = |t: &str| {
        eat(t.len() as u64);
        t.bytes().for_each(|b| eat(u64::from(b)));
    };
    text(provenance);
    match state {
        Some(state) => text(state),
        None => eat(u64::MAX),
    }
    h
}

/// What made a partial render.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The scene's name, for messages (two copies of one scene may differ in name).
    pub scene: String,
    /// [`Scene::content_hash`], in hexadecimal.
    pub scene_hash: String,
    /// The method and every option that changes the image (not threads, tile order or time).
    pub settings: String,
    pub seed: u64,
    /// `I/N`.
    pub shard: String,
    /// Passes of the whole render.
    pub total_passes: u32,
    /// Whether the render had a time budget (its shards then stop where their time runs out).
    pub timed: bool,
    /// The passes this file holds.
    pub passes: Vec<u32>,
}

impl Provenance {
    /// The provenance of shard `shard` of a render of `scene` with `config` that rendered
    /// `passes_done` of the shard's passes (the first ones, in order).
    pub fn of(scene: &Scene, config: &RenderConfig, shard: Shard, passes_done: u32) -> Provenance {
        let vpl = serde_json::to_string(&config.vpl).unwrap_or_default();
        Provenance {
            scene: scene.name.clone(),
            scene_hash: format!("{:016x}", scene.content_hash()),
            settings: format!(
                "method={} light_paths={} samples={} auto_allocate={} sampler={:?} \
                 backend={:?} vpl={vpl}",
                config.method.name(),
                config.light_paths,
                config.samples,
                config.auto_allocate,
                config.sampler,
                config.backend,
            ),
            seed: config.seed,
            shard: format!("{}/{}", shard.index, shard.count),
            total_passes: config.passes,
            timed: config.time.is_some(),
            passes: Vec::new(),
        }
        .with_passes_done(shard, passes_done)
    }

    /// The same provenance, holding the first `passes_done` passes of `shard`.
    pub fn with_passes_done(self, shard: Shard, passes_done: u32) -> Provenance {
        let passes = (0..self.total_passes)
            .filter(|&p| shard.owns(p))
            .take(passes_done as usize)
            .collect();
        Provenance { passes, ..self }
    }

    /// The first way `other` is not of the same render as `self`, as `(what, self's, other's)`:
    /// scene, settings, seed, or sharding (the shard count and total passes; with
    /// `same_shard`, the shard itself too).
    fn difference(
        &self,
        other: &Provenance,
        same_shard: bool,
    ) -> Option<(&'static str, String, String)> {
        let scene = |p: &Provenance| format!("{} ({})", p.scene, p.scene_hash);
        let sharding = |p: &Provenance| format!("shard {} of {} passes", p.shard, p.total_passes);
        let count = |p: &Provenance| p.shard.split('/').nth(1).map(str::to_string);
        if self.scene_hash != other.scene_hash {
            Some(("scene", scene(self), scene(other)))
        } else if self.settings != other.settings {
            Some(("settings", self.settings.clone(), other.settings.clone()))
        } else if self.seed != other.seed {
            Some(("seed", self.seed.to_string(), other.seed.to_string()))
        } else if self.total_passes != other.total_passes
            || count(self) != count(other)
            || (same_shard && self.shard != other.shard)
        {
            Some(("sharding", sharding(self), sharding(other)))
        } else {
            None
        }
    }

    /// Checks that a checkpoint with this provenance (read from `path`) can be resumed by a
    /// render whose provenance is `current`: the same scene, settings, seed and shard.
    pub fn check_resumable_by(&self, current: &Provenance, path: &Path) -> Result<()> {
        match self.difference(current, true) {
            Some((what, there, here)) => bail!(
                "{} was not rendered with this render's {what}: {there} there, {here} here",
                path.display()
            ),
            None => Ok(()),
        }
    }

    fn shard(&self) -> Result<Shard> {
        self.shard
            .parse()
            .map_err(|e| anyhow!("shard '{}': {e}", self.shard))
    }
}

const COLOURS: [&str; 3] = ["R", "G", "B"];

fn split(
    values: impl Iterator<Item = f64>,
    name: &str,
    channels: &mut Vec<AnyChannel<FlatSamples>>,
) {
    let (hi, lo): (Vec<u32>, Vec<u32>) = values
        .map(|v| {
            let bits = v.to_bits();
            ((bits >> 32) as u32, bits as u32)
        })
        .unzip();
    channels.push(AnyChannel::new(
        format!("{name}.hi").as_str(),
        FlatSamples::U32(hi),
    ));
    channels.push(AnyChannel::new(
        format!("{name}.lo").as_str(),
        FlatSamples::U32(lo),
    ));
}

fn layer(
    name: &str,
    size: (usize, usize),
    channels: Vec<AnyChannel<FlatSamples>>,
) -> Layer<AnyChannels<FlatSamples>> {
    Layer::new(
        size,
        LayerAttributes::named(name),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into_iter().collect()),
    )
}

/// Writes the sums of `acc` as a partial file with its provenance.
pub fn write_partial(acc: &Accumulator, provenance: &Provenance, path: &Path) -> Result<()> {
    write_sums(acc, provenance, None, path)
}

/// Writes a checkpoint: the sums of `acc` as a partial file, with the render's state after
/// its passes done (`--checkpoint`; [`read_checkpoint`] reads it back for `--resume`).
pub fn write_checkpoint(
    acc: &Accumulator,
    provenance: &Provenance,
    state: &RenderState,
    path: &Path,
) -> Result<()> {
    // TOML rather than JSON: its floats round-trip exactly, NaN and infinities included.
    let toml = toml::to_string(state)?;
    write_sums(acc, provenance, Some(toml), path)
}

/// Reads a checkpoint written by [`write_checkpoint`].
pub fn read_checkpoint(path: &Path) -> Result<(Accumulator, Provenance, RenderState)> {
    let (acc, provenance, state) = read_sums(path)?;
    let state = state.ok_or_else(|| {
        anyhow!(
            "{}: a partial render without a render state: not a checkpoint (--checkpoint)",
            path.display()
        )
    })?;
    let state: RenderState = toml::from_str(&state)
        .map_err(|e| anyhow!("{}: unreadable render state ({e})", path.display()))?;
    check_state(&state, &provenance, path)?;
    Ok((acc, provenance, state))
}

fn write_sums(
    acc: &Accumulator,
    provenance: &Provenance,
    state: Option<String>,
    path: &Path,
) -> Result<()> {
    let size = (acc.width() as usize, acc.height() as usize);
    let mut direct = Vec::new();
    let mut numerator = Vec::new();
    let mut denominator = Vec::new();
    for h in 0..2 {
        let half = acc.half(h);
        for (c, colour) in COLOURS.iter().enumerate() {
            split(
                half.direct.iter().map(|v| v[c]),
                &format!("h{h}.{colour}"),
                &mut direct,
            );
            split(
                half.numerator.iter().map(|v| v[c]),
                &format!("h{h}.{colour}"),
                &mut numerator,
            );
        }
        split(
            half.denominator.iter().copied(),
            &format!("h{h}.D"),
            &mut denominator,
        );
    }
    let n = size.0 * size.1;
    let passes = (0..2)
        .map(|h| {
            AnyChannel::new(
                format!("h{h}").as_str(),
                FlatSamples::U32(vec![acc.half(h).passes; n]),
            )
        })
        .collect();
    // The provenance goes with the `passes` layer: EXR keeps custom attributes per layer.
    let json = serde_json::to_string(provenance)?;
    let text = Text::new_or_none(&json)
        .ok_or_else(|| anyhow!("the provenance of {} is not Latin-1 text", path.display()))?;
    let mut passes_layer = layer("passes", size, passes);
    passes_layer
        .attributes
        .other
        .insert(Text::from(PROVENANCE_ATTRIBUTE), AttributeValue::Text(text));
    if let Some(state) = &state {
        let text = Text::new_or_none(state)
            .ok_or_else(|| anyhow!("the state of {} is not Latin-1 text", path.display()))?;
        passes_layer
            .attributes
            .other
            .insert(Text::from(STATE_ATTRIBUTE), AttributeValue::Text(text));
    }
    let sum = format!("{:016x}", checksum(acc, &json, state.as_deref()));
    passes_layer.attributes.other.insert(
        Text::from(CHECKSUM_ATTRIBUTE),
        AttributeValue::Text(Text::from(sum.as_str())),
    );
    let layers = smallvec::smallvec![
        layer("direct", size, direct),
        layer("numerator", size, numerator),
        layer("denominator", size, denominator),
        passes_layer,
    ];
    let image = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions(size)),
        layers,
    );
    write_atomically(path, |tmp| {
        image.write().to_file(tmp).map_err(|e| anyhow!("{e}"))
    })
}

/// Reads a partial file back into an accumulator, with its provenance.
pub fn read_partial(path: &Path) -> Result<(Accumulator, Provenance)> {
    read_sums(path).map(|(acc, provenance, _)| (acc, provenance))
}

/// A partial file's accumulator, provenance and (a checkpoint's) render state.
fn read_sums(path: &Path) -> Result<(Accumulator, Provenance, Option<String>)> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|e| anyhow!("{}: cannot read a partial render: {e}", path.display()))?;
    let attribute = |name: &str| {
        image
            .layer_data
            .iter()
            .find_map(|l| l.attributes.other.get(&Text::from(name)))
    };
    let state = match attribute(STATE_ATTRIBUTE) {
        Some(AttributeValue::Text(t)) => Some(t.to_string()),
        _ => None,
    };
    let written_sum = match attribute(CHECKSUM_ATTRIBUTE) {
        Some(AttributeValue::Text(t)) => Some(t.to_string()),
        _ => None,
    };
    let attribute = attribute(PROVENANCE_ATTRIBUTE);
    let provenance_text = match attribute {
        Some(AttributeValue::Text(t)) => t.to_string(),
        _ => bail!(
            "{}: no provenance (attribute '{PROVENANCE_ATTRIBUTE}'): not a partial render of \
             this version of wisp; render the shard again",
            path.display()
        ),
    };
    let provenance = serde_json::from_str::<Provenance>(&provenance_text)
        .map_err(|e| anyhow!("{}: unreadable provenance ({e})", path.display()))?;
    let size = image.attributes.display_window.size;
    let (w, h) = (size.width() as u32, size.height() as u32);
    let find = |layer: &str, channel: &str| -> Result<&[u32]> {
        let l = image
            .layer_data
            .iter()
            .find(|l| l.attributes.layer_name.as_ref().is_some_and(|n| n == layer))
            .ok_or_else(|| {
                anyhow!(
                    "{}: no layer '{layer}': not a wisp partial render",
                    path.display()
                )
            })?;
        let c = l
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == channel)
            .ok_or_else(|| {
                anyhow!(
                    "{}: layer '{layer}' has no channel '{channel}'",
                    path.display()
                )
            })?;
        match &c.sample_data {
            FlatSamples::U32(v) if v.len() == (w * h) as usize => Ok(v),
            _ => bail!(
                "{}: channel {layer}.{channel} is not u32 of the image's size",
                path.display()
            ),
        }
    };
    let join = |layer: &str, name: &str| -> Result<Vec<f64>> {
        let (hi, lo) = (
            find(layer, &format!("{name}.hi"))?,
            find(layer, &format!("{name}.lo"))?,
        );
        Ok(hi
            .iter()
            .zip(lo)
            .map(|(&a, &b)| f64::from_bits(((a as u64) << 32) | b as u64))
            .collect())
    };
    let n = (w * h) as usize;
    let read_half = |half: usize| -> Result<HalfSums> {
        let mut sums = HalfSums {
            direct: vec![[0.0; 3]; n],
            numerator: vec![[0.0; 3]; n],
            denominator: join("denominator", &format!("h{half}.D"))?,
            passes: find("passes", &format!("h{half}"))?
                .first()
                .copied()
                .unwrap_or(0),
        };
        for (c, colour) in COLOURS.iter().enumerate() {
            let name = format!("h{half}.{colour}");
            for (i, v) in join("direct", &name)?.into_iter().enumerate() {
                sums.direct[i][c] = v;
            }
            for (i, v) in join("numerator", &name)?.into_iter().enumerate() {
                sums.numerator[i][c] = v;
            }
        }
        Ok(sums)
    };
    let acc = Accumulator::from_halves(w, h, [read_half(0)?, read_half(1)?])
        .with_context(|| path.display().to_string())?;
    let Some(written_sum) = written_sum else {
        bail!(
            "{}: no checksum (attribute '{CHECKSUM_ATTRIBUTE}'): written by an older wisp, or \
             edited; render it again",
            path.display()
        );
    };
    let sum = format!(
        "{:016x}",
        checksum(&acc, &provenance_text, state.as_deref())
    );
    if written_sum != sum {
        bail!(
            "{}: the checksum does not match the file's sums, provenance and state (written \
             {written_sum}, computed {sum}): the file was edited or damaged; render it again",
            path.display()
        );
    }
    check_halves(&acc, &provenance, path)?;
    Ok((acc, provenance, state))
}

/// Checks that the passes each half of `acc` holds are those its provenance lists (the even
/// passes in half 0, the odd in half 1).
fn check_halves(acc: &Accumulator, provenance: &Provenance, path: &Path) -> Result<()> {
    for half in 0..2u32 {
        let listed = provenance.passes.iter().filter(|&&p| p % 2 == half).count();
        let held = acc.half(half as usize).passes as usize;
        if held != listed {
            bail!(
                "{}: half {half} of the sums holds {held} passes, but the pass list names \
                 {listed} (passes {})",
                path.display(),
                list(&provenance.passes)
            );
        }
    }
    Ok(())
}

/// Checks a checkpoint's render state against its pass list: `passes_done` is the number of
/// passes listed (the shard's first ones), one pass mean per pass, and the samples per half and
/// light paths are what the allocations of those passes drew.
fn check_state(state: &RenderState, provenance: &Provenance, path: &Path) -> Result<()> {
    let at = path.display();
    let shard = provenance.shard()?;
    let expected = provenance
        .clone()
        .with_passes_done(shard, state.passes_done)
        .passes;
    if expected != provenance.passes {
        bail!(
            "{at}: the render state says {} passes done, but the pass list holds {} (passes \
             {}): the file was edited; render it again",
            state.passes_done,
            provenance.passes.len(),
            list(&provenance.passes)
        );
    }
    if state.pass_means.len() != provenance.passes.len() {
        bail!(
            "{at}: the render state has {} pass means for {} passes",
            state.pass_means.len(),
            provenance.passes.len()
        );
    }
    // The allocation of pass p: the last decision from p or before, else the fixed one.
    let allocation = |p: u32| {
        state
            .decisions
            .iter()
            .rev()
            .find(|d| d.from_pass <= p)
            .map_or(state.allocation, |d| d.allocation)
    };
    let mut half_samples = [0u64; 2];
    let mut light_paths = 0.0f64;
    for &p in &provenance.passes {
        let a = allocation(p);
        half_samples[(p % 2) as usize] += u64::from(a.samples);
        light_paths += f64::from(a.light_paths);
    }
    if half_samples != state.half_samples {
        bail!(
            "{at}: the render state's samples per half {:?} are not the {half_samples:?} its \
             passes' allocations drew",
            state.half_samples
        );
    }
    if light_paths != state.light_paths_done {
        bail!(
            "{at}: the render state's {} light paths done are not the {light_paths} its \
             passes' allocations shot",
            state.light_paths_done
        );
    }
    Ok(())
}

/// Merges partial files into one accumulator, after checking that they are partials of one
/// render (scene, settings, seed, resolution, shard count and pass count), that no pass is in
/// two files, and, unless `allow_partial`, that none is missing: every shard is there, and
/// for a render without a time budget every pass. Returns the accumulator and, when passes
/// are missing but allowed, what is missing.
pub fn merge(
    paths: &[impl AsRef<Path>],
    allow_partial: bool,
) -> Result<(Accumulator, Option<String>)> {
    let mut parts = Vec::with_capacity(paths.len());
    for p in paths {
        let (acc, provenance) = read_partial(p.as_ref())?;
        parts.push((p.as_ref().to_path_buf(), acc, provenance));
    }
    let Some(((first_path, first, first_p), rest)) = parts.split_first() else {
        bail!("merge needs at least one partial file");
    };
    let shard_count = first_p.shard()?.count;
    let mut owner: BTreeMap<u32, &PathBuf> = BTreeMap::new();
    let mut shards_seen = vec![false; shard_count as usize];
    for (path, acc, p) in &parts {
        if let Some((what, a, b)) = first_p.difference(p, false) {
            bail!(
                "{} and {} are not partials of one render: {what} {a} against {b}",
                first_path.display(),
                path.display()
            );
        }
        if (acc.width(), acc.height()) != (first.width(), first.height()) {
            bail!(
                "{} and {} are not partials of one render: resolution {} x {} against {} x {}",
                first_path.display(),
                path.display(),
                first.width(),
                first.height(),
                acc.width(),
                acc.height()
            );
        }
        let shard = p.shard()?;
        shards_seen[shard.index as usize] = true;
        for &pass in &p.passes {
            if let Some(other) = owner.insert(pass, path) {
                bail!(
                    "{} and {} both hold pass {pass}: each shard may be merged once",
                    other.display(),
                    path.display()
                );
            }
        }
    }
    let missing_shards: Vec<String> = (0..shard_count)
        .filter(|&i| !shards_seen[i as usize])
        .map(|i| format!("{i}/{shard_count}"))
        .collect();
    let missing_passes: Vec<u32> = match first_p.timed {
        true => Vec::new(),
        false => (0..first_p.total_passes)
            .filter(|p| !owner.contains_key(p))
            .collect(),
    };
    let missing = (!missing_shards.is_empty() || !missing_passes.is_empty()).then(|| {
        let mut what = Vec::new();
        if !missing_shards.is_empty() {
            what.push(format!("shards {}", missing_shards.join(", ")));
        }
        if !missing_passes.is_empty() {
            what.push(format!("passes {}", list(&missing_passes)));
        }
        format!("missing {}", what.join(" and "))
    });
    if let (Some(missing), false) = (&missing, allow_partial) {
        bail!("{missing} of the render; merge what is there with --allow-partial");
    }
    let mut acc = first.clone();
    for (path, part, _) in rest {
        acc.merge(part)
            .with_context(|| path.display().to_string())?;
    }
    Ok((acc, missing))
}

/// `0, 2, 4` for up to ten numbers, else the first ten and how many more.
fn list(values: &[u32]) -> String {
    let shown: Vec<String> = values.iter().take(10).map(|v| v.to_string()).collect();
    match values.len() {
        n if n > 10 => format!("{} and {} more", shown.join(", "), n - 10),
        _ => shown.join(", "),
    }
}
