//! The tiles of an image, in the order the worker threads take them (`--tile-order`).

use crate::options::TileOrder;
use crate::sampling::{Purpose, Rng};

/// Tile edge in pixels.
pub const TILE: u32 = 16;

/// The top-left corners of the tiles of a `w x h` image, in the order `order` gives.
pub fn tiles(order: TileOrder, w: u32, h: u32, seed: u64) -> Vec<(u32, u32)> {
    let mut tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE)))
        .collect();
    match order {
        TileOrder::Scanline => {}
        TileOrder::CenterOut => {
            let centre = |&(x, y): &(u32, u32)| {
                let dx = (2 * x + TILE) as i64 - w as i64;
                let dy = (2 * y + TILE) as i64 - h as i64;
                dx * dx + dy * dy
            };
            tiles.sort_by_key(centre);
        }
        TileOrder::Shuffled => {
            let mut rng = Rng::new(seed, 0, 0, Purpose::Tiles);
            for i in (1..tiles.len()).rev() {
                let j = (rng.next_u32() as usize) % (i + 1);
                tiles.swap(i, j);
            }
        }
    }
    tiles
}

/// The pixels of the tile at `(x0, y0)` in a `w x h` image, row by row.
pub fn pixels(x0: u32, y0: u32, w: u32, h: u32) -> impl Iterator<Item = (u32, u32)> {
    (y0..(y0 + TILE).min(h)).flat_map(move |y| (x0..(x0 + TILE).min(w)).map(move |x| (x, y)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_order_covers_every_pixel_once() {
        let (w, h) = (37, 20);
        for order in [
            TileOrder::Scanline,
            TileOrder::CenterOut,
            TileOrder::Shuffled,
        ] {
            let mut seen = vec![0u32; (w * h) as usize];
            for (x0, y0) in tiles(order, w, h, 3) {
                for (x, y) in pixels(x0, y0, w, h) {
                    seen[(y * w + x) as usize] += 1;
                }
            }
            assert!(seen.iter().all(|&n| n == 1), "{order:?}");
        }
    }
}
