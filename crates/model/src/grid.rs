//! The uniform finite-volume grid shared by the plant, the sensors and the detectors' observers:
//! `n` cells of width `dx = L/n` on `[0, L]`, cell `i` = `[i dx, (i + 1) dx)`, centre
//! `x_i = (i + 1/2) dx`.

/// A uniform grid of `n` cells on `[0, L]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Number of cells.
    pub n: usize,
    /// Cell width \[m\].
    pub dx: f64,
}

impl Grid {
    /// `n` cells on `[0, length]`: `dx = length / n`.
    pub fn with_cells(length: f64, n: usize) -> Self {
        Self {
            n,
            dx: length / n as f64,
        }
    }
    /// The grid whose width is closest to `dx` that divides `length` exactly:
    /// `n = max(round(length/dx), 2)`.
    pub fn with_dx(length: f64, dx: f64) -> Self {
        Self::with_dx_at_least(length, dx, 2)
    }
    /// As [`Grid::with_dx`] with at least `min_cells` cells: `n = max(round(length/dx),
    /// min_cells)`. The observers use `min_cells = 4` (their boundary closures need two cells at
    /// each end).
    pub fn with_dx_at_least(length: f64, dx: f64, min_cells: usize) -> Self {
        let n = ((length / dx).round() as usize).max(min_cells);
        Self::with_cells(length, n)
    }
    /// Cell centres `(i + 1/2) dx`.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.n).map(|i| (i as f64 + 0.5) * self.dx).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_counts_by_hand() {
        // 1000 / 2.5 = 400 cells exactly; 1000 / 300 = 3.33 rounds to 3, raised to the minimum
        assert_eq!(Grid::with_dx(1000.0, 2.5).n, 400);
        assert_eq!(Grid::with_dx(1000.0, 300.0).n, 3);
        assert_eq!(Grid::with_dx(1000.0, 800.0).n, 2);
        assert_eq!(Grid::with_dx_at_least(1000.0, 300.0, 4).n, 4);
        let g = Grid::with_dx_at_least(1000.0, 300.0, 4);
        assert_eq!(g.dx.to_bits(), 250.0f64.to_bits());
        assert_eq!(g.centres(), vec![125.0, 375.0, 625.0, 875.0]);
    }
}
