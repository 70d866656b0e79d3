//! Pictures of the grid envs for videos: each cell a square of one colour,
//! with a thin grey line between cells, so `hammerlab render` can film a
//! gridworld policy like a MuJoCo one.

/// Pixels per cell side (even, as the H.264 encoder wants the frame's sides).
pub const CELL: usize = 48;

/// The RGB frame (`width × height × 3` bytes, top row first) of a grid given
/// as rows of glyphs, top row first, each glyph drawn in `colour(glyph)`.
/// Returns (pixels, width, height).
pub fn grid_frame(rows: &[Vec<char>], colour: impl Fn(char) -> [u8; 3]) -> (Vec<u8>, usize, usize) {
    let h = rows.len() * CELL;
    let w = rows.iter().map(Vec::len).max().unwrap_or(0) * CELL;
    let mut rgb = vec![160u8; w * h * 3];
    for (r, row) in rows.iter().enumerate() {
        for (c, &g) in row.iter().enumerate() {
            let fill = colour(g);
            // One pixel of the grey border on each side of the cell.
            for y in r * CELL + 1..(r + 1) * CELL - 1 {
                for x in c * CELL + 1..(c + 1) * CELL - 1 {
                    let i = (y * w + x) * 3;
                    rgb[i..i + 3].copy_from_slice(&fill);
                }
            }
        }
    }
    (rgb, w, h)
}

/// Frames per second of grid videos: four moves a second, slow enough to follow.
pub const FPS: u32 = 4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_cell_has_its_colour_and_the_frame_its_size() {
        let rows = vec![vec!['a', 'b', 'a'], vec!['b', 'b', 'a']];
        let colour = |g| if g == 'a' { [255, 0, 0] } else { [0, 0, 255] };
        let (rgb, w, h) = grid_frame(&rows, colour);
        assert_eq!((w, h, rgb.len()), (3 * CELL, 2 * CELL, 3 * CELL * 2 * CELL * 3));
        let at = |x: usize, y: usize| -> [u8; 3] { rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].try_into().unwrap() };
        let mid = CELL / 2;
        assert_eq!(at(mid, mid), [255, 0, 0]); // row 0, col 0: 'a'
        assert_eq!(at(CELL + mid, mid), [0, 0, 255]); // row 0, col 1: 'b'
        assert_eq!(at(mid, CELL + mid), [0, 0, 255]); // row 1, col 0: 'b'
        assert_eq!(at(2 * CELL + mid, CELL + mid), [255, 0, 0]); // row 1, col 2: 'a'
        assert_eq!(at(CELL, mid), [160, 160, 160]); // the line between cells
    }
}
