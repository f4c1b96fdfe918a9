//! Binary raster primitives: a byte grid whose bits are layers, filled with convex or simple
//! polygons by scanline and with thick polylines as quads. Pixel (col, row) covers
//! `[col, col+1) × [row, row+1)`; a pixel is set when its centre is inside the shape.

/// A point in pixel coordinates (x = column, y = row; may be fractional or outside the grid).
pub type Px = [f64; 2];

/// A `width × height` grid of bytes, one bit per layer.
#[derive(Debug, Clone, PartialEq)]
pub struct BitGrid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major pixels, each a byte of layer bits.
    pub data: Vec<u8>,
}

impl BitGrid {
    /// A grid with every bit clear.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height] }
    }

    /// The bits of pixel (`col`, `row`).
    pub fn get(&self, col: usize, row: usize) -> u8 {
        self.data[row * self.width + col]
    }

    /// Sets `bits` in every pixel whose centre lies inside `poly` (even-odd rule; any simple
    /// polygon, convex or not).
    pub fn fill_polygon(&mut self, poly: &[Px], bits: u8) {
        fill_polygon_spans(poly, self.width, self.height, |row, c0, c1| {
            for v in &mut self.data[row * self.width + c0..row * self.width + c1] {
                *v |= bits;
            }
        });
    }

    /// Sets `bits` along a polyline `width_px` wide (each segment a rectangle; joints overlap).
    pub fn stroke_polyline(&mut self, line: &[Px], width_px: f64, bits: u8) {
        for w in line.windows(2) {
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            let len = dx.hypot(dy);
            if len < 1e-9 {
                continue;
            }
            let (nx, ny) = (-dy / len * width_px / 2.0, dx / len * width_px / 2.0);
            // Extend each piece by half the width so that joints close.
            let (ex, ey) = (dx / len * width_px / 2.0, dy / len * width_px / 2.0);
            let (a, b) = ([w[0][0] - ex, w[0][1] - ey], [w[1][0] + ex, w[1][1] + ey]);
            let quad = [[a[0] + nx, a[1] + ny], [b[0] + nx, b[1] + ny], [b[0] - nx, b[1] - ny], [a[0] - nx, a[1] - ny]];
            self.fill_polygon(&quad, bits);
        }
    }
}

/// Calls `span(row, first_col, end_col)` for the pixel runs whose centres are inside `poly`
/// (even-odd), clipped to `width × height`.
pub fn fill_polygon_spans(poly: &[Px], width: usize, height: usize, mut span: impl FnMut(usize, usize, usize)) {
    if poly.len() < 3 {
        return;
    }
    let (ymin, ymax) = poly.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
    let row0 = (ymin - 0.5).ceil().max(0.0) as usize;
    let row1 = ((ymax - 0.5).floor() + 1.0).clamp(0.0, height as f64) as usize;
    // Crossings of one scanline; on the stack for the small polygons of every frame (vehicles).
    let mut small = [0.0f64; 16];
    let mut large: Vec<f64> = Vec::new();
    for row in row0..row1 {
        let y = row as f64 + 0.5;
        let mut n = 0;
        large.clear();
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            // Half-open in y so a vertex on the scanline counts once.
            if (a[1] <= y) != (b[1] <= y) {
                let x = a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if n < small.len() {
                    small[n] = x;
                } else {
                    large.push(x);
                }
                n += 1;
            }
        }
        let xs: &mut [f64] = if n <= small.len() {
            &mut small[..n]
        } else {
            large.extend_from_slice(&small);
            &mut large[..]
        };
        xs.sort_unstable_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            // Pixel centres c + 0.5 in [x0, x1).
            let c0 = (pair[0] - 0.5).ceil().clamp(0.0, width as f64) as usize;
            let c1 = (pair[1] - 0.5).ceil().clamp(0.0, width as f64) as usize;
            if c0 < c1 {
                span(row, c0, c1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(g: &BitGrid, bits: u8) -> usize {
        g.data.iter().filter(|v| **v & bits != 0).count()
    }

    #[test]
    fn axis_aligned_square_covers_exactly_its_pixels() {
        let mut g = BitGrid::new(10, 10);
        g.fill_polygon(&[[2.0, 3.0], [6.0, 3.0], [6.0, 5.0], [2.0, 5.0]], 1);
        assert_eq!(count(&g, 1), 8);
        assert_eq!(g.get(2, 3), 1);
        assert_eq!(g.get(5, 4), 1);
        assert_eq!(g.get(6, 4), 0);
        assert_eq!(g.get(2, 5), 0);
    }

    #[test]
    fn clipped_at_the_border_and_concave_shapes_fill_correctly() {
        let mut g = BitGrid::new(4, 4);
        g.fill_polygon(&[[-5.0, -5.0], [2.0, -5.0], [2.0, 2.0], [-5.0, 2.0]], 2);
        assert_eq!(count(&g, 2), 4, "only the 2x2 corner inside the grid");
        // An L shape (concave).
        let mut l = BitGrid::new(4, 4);
        l.fill_polygon(&[[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [1.0, 1.0], [1.0, 4.0], [0.0, 4.0]], 1);
        assert_eq!(count(&l, 1), 7);
        assert_eq!(l.get(2, 2), 0);
    }

    #[test]
    fn rotated_square_keeps_its_area() {
        let mut g = BitGrid::new(100, 100);
        let (c, h) = ([50.0, 50.0], 10.0f64);
        let a = 0.3f64;
        let corners: Vec<Px> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .map(|(u, v)| [c[0] + h * (u * a.cos() - v * a.sin()), c[1] + h * (u * a.sin() + v * a.cos())])
            .collect();
        g.fill_polygon(&corners, 1);
        let area = count(&g, 1) as f64;
        assert!((area - 400.0).abs() < 20.0, "area {area}");
    }

    #[test]
    fn stroked_line_is_as_wide_as_asked() {
        let mut g = BitGrid::new(20, 20);
        g.stroke_polyline(&[[2.0, 10.0], [18.0, 10.0]], 2.0, 4);
        let col: Vec<u8> = (0..20).map(|r| g.get(10, r)).collect();
        assert_eq!(col.iter().filter(|v| **v == 4).count(), 2);
        assert_eq!(g.get(10, 9), 4);
        assert_eq!(g.get(10, 10), 4);
    }
}
