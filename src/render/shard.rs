//! Sharded rendering: `render --shard I/N` renders passes `I, I+N, I+2N, ...` and writes a
//! partial file; `merge` adds partial files and resolves the image.
//!
//! A partial file is an EXR with the layers `direct`, `numerator`, `denominator` and `passes`.
//! The sums are f64; EXR has no f64 samples, so each sum is stored bit for bit as two u32
//! channels (`.hi`, `.lo`), for the even and the odd passes separately (`h0`, `h1`), which keeps
//! the merge exact and the half-buffer noise estimates available.

use crate::film::accumulator::HalfSums;
use crate::film::{write_atomically, Accumulator};
use anyhow::{anyhow, bail, Context, Result};
use exr::prelude::*;
use std::path::Path;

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

/// Writes the sums of `acc` as a partial file.
pub fn write_partial(acc: &Accumulator, path: &Path) -> Result<()> {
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
    let layers = smallvec::smallvec![
        layer("direct", size, direct),
        layer("numerator", size, numerator),
        layer("denominator", size, denominator),
        layer("passes", size, passes),
    ];
    let image = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions(size)),
        layers,
    );
    write_atomically(path, |tmp| {
        image.write().to_file(tmp).map_err(|e| anyhow!("{e}"))
    })
}

/// Reads a partial file back into an accumulator.
pub fn read_partial(path: &Path) -> Result<Accumulator> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|e| anyhow!("{}: cannot read a partial render: {e}", path.display()))?;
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
    Accumulator::from_halves(w, h, [read_half(0)?, read_half(1)?])
        .with_context(|| path.display().to_string())
}

/// Merges partial files into one accumulator.
pub fn merge(paths: &[impl AsRef<Path>]) -> Result<Accumulator> {
    let mut iter = paths.iter();
    let first = iter
        .next()
        .ok_or_else(|| anyhow!("merge needs at least one partial file"))?;
    let mut acc = read_partial(first.as_ref())?;
    for p in iter {
        let part = read_partial(p.as_ref())?;
        acc.merge(&part)
            .with_context(|| p.as_ref().display().to_string())?;
    }
    Ok(acc)
}
