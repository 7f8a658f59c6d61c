//! Calibration look-up tables: the 1-D and 2-D tables a powertrain model runs on.
//!
//! Tables interpolate linearly and hold their edge values outside the grid (no
//! extrapolation): a traction curve saturates, and a loss map outside its measured range is
//! better held than guessed. Grids are validated once, when the table is built, so the
//! evaluation on the integrator's hot path needs no checks.

use serde::{Deserialize, Serialize};

/// Why a table cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("{axis} needs at least 2 points, got {len}")]
    TooShort { axis: &'static str, len: usize },
    #[error("{axis} has {len} points; at most {max} are allowed")]
    TooLong {
        axis: &'static str,
        len: usize,
        max: usize,
    },
    #[error("{axis} must be strictly increasing and finite (index {index})")]
    NotIncreasing { axis: &'static str, index: usize },
    #[error("values has {got} entries, expected {expected}")]
    Shape { got: usize, expected: usize },
    /// A 2-D table's row `row` has the wrong length.
    #[error("values row {row} has {got} entries, expected {expected}")]
    RowShape {
        row: usize,
        got: usize,
        expected: usize,
    },
    #[error("values must be finite (index {index})")]
    NotFinite { index: usize },
    #[error("values must be finite (row {row}, column {col})")]
    NotFiniteAt { row: usize, col: usize },
}

impl TableError {
    /// Where the fault lies, the values' array named `values` (the axes are named by the
    /// table's own names), and what is wrong there: `(mu_eff[2][5], must be finite)`.
    pub fn location(&self, values: &str) -> (String, String) {
        match *self {
            TableError::TooShort { axis, len } => {
                (axis.into(), format!("needs at least 2 points, got {len}"))
            }
            TableError::TooLong { axis, len, max } => (
                axis.into(),
                format!("has {len} points; at most {max} are allowed"),
            ),
            TableError::NotIncreasing { axis, index } => (
                format!("{axis}[{index}]"),
                "must be strictly increasing and finite".into(),
            ),
            TableError::Shape { got, expected } => (
                values.into(),
                format!("has {got} entries; the grid needs {expected}"),
            ),
            TableError::RowShape { row, got, expected } => (
                format!("{values}[{row}]"),
                format!("has {got} entries; the grid needs {expected}"),
            ),
            TableError::NotFinite { index } => {
                (format!("{values}[{index}]"), "must be finite".into())
            }
            TableError::NotFiniteAt { row, col } => {
                (format!("{values}[{row}][{col}]"), "must be finite".into())
            }
        }
    }
}

/// Most points on one table axis: ample for calibration maps, and it bounds both the
/// memory of a request and the cost of a look-up on a very uneven grid.
pub const MAX_AXIS_POINTS: usize = 1024;

fn check_axis(axis: &'static str, grid: &[f64]) -> Result<(), TableError> {
    if grid.len() < 2 {
        return Err(TableError::TooShort {
            axis,
            len: grid.len(),
        });
    }
    if grid.len() > MAX_AXIS_POINTS {
        return Err(TableError::TooLong {
            axis,
            len: grid.len(),
            max: MAX_AXIS_POINTS,
        });
    }
    for (i, w) in grid.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
            return Err(TableError::NotIncreasing { axis, index: i + 1 });
        }
    }
    Ok(())
}

fn check_values(values: &[f64], expected: usize) -> Result<(), TableError> {
    if values.len() != expected {
        return Err(TableError::Shape {
            got: values.len(),
            expected,
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TableError::NotFinite { index }),
        None => Ok(()),
    }
}

/// A validated grid axis with a bucket index for O(1) cell location: the span is cut into
/// uniform buckets, each remembering the cell its left end falls in, so locating `x` is one
/// division and at most a few predictable steps — the integrator calls this a few hundred
/// thousand times a run, where a binary search's mispredicted branches showed up first in
/// the profile.
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    grid: Vec<f64>,
    /// `1 / (grid[i+1] - grid[i])`: the fraction in a cell without a division.
    inv_cell_width: Vec<f64>,
    bucket_cell: Vec<u32>,
    inv_bucket_width: f64,
}

impl Axis {
    fn new(name: &'static str, grid: Vec<f64>) -> Result<Self, TableError> {
        check_axis(name, &grid)?;
        let n = grid.len();
        let buckets = 4 * n;
        let (x0, span) = (grid[0], grid[n - 1] - grid[0]);
        let inv_bucket_width = buckets as f64 / span;
        let mut bucket_cell = Vec::with_capacity(buckets + 1);
        let mut cell = 0usize;
        for b in 0..=buckets {
            let left = x0 + b as f64 / inv_bucket_width;
            while cell + 2 < n && grid[cell + 1] <= left {
                cell += 1;
            }
            bucket_cell.push(cell as u32);
        }
        let inv_cell_width = grid.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        Ok(Self {
            grid,
            inv_cell_width,
            bucket_cell,
            inv_bucket_width,
        })
    }

    /// Index of the grid cell holding `x` and the fractional position in it, clamped.
    #[inline]
    fn locate(&self, x: f64) -> (usize, f64) {
        let g = &self.grid;
        let n = g.len();
        if x <= g[0] {
            return (0, 0.0);
        }
        if x >= g[n - 1] {
            return (n - 2, 1.0);
        }
        let b = (((x - g[0]) * self.inv_bucket_width) as usize).min(self.bucket_cell.len() - 1);
        let mut i = self.bucket_cell[b] as usize;
        // A bucket edge rounded past x can start one cell late; step back, then forward.
        while i > 0 && g[i] > x {
            i -= 1;
        }
        while i + 2 < n && g[i + 1] <= x {
            i += 1;
        }
        (i, (x - g[i]) * self.inv_cell_width[i])
    }
}

/// y(x) by linear interpolation, edge values held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Table1Raw", into = "Table1Raw")]
pub struct Table1 {
    x: Axis,
    y: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct Table1Raw {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl TryFrom<Table1Raw> for Table1 {
    type Error = TableError;
    fn try_from(raw: Table1Raw) -> Result<Self, TableError> {
        Table1::new(raw.x, raw.y)
    }
}

impl From<Table1> for Table1Raw {
    fn from(t: Table1) -> Self {
        Table1Raw {
            x: t.x.grid,
            y: t.y,
        }
    }
}

impl Table1 {
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        Self::named("x", x, y)
    }

    /// [`Table1::new`] with its axis called `x_axis` in its errors.
    pub fn named(x_axis: &'static str, x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        let x = Axis::new(x_axis, x)?;
        check_values(&y, x.grid.len())?;
        Ok(Self { x, y })
    }

    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, f) = self.x.locate(x);
        self.y[i] + f * (self.y[i + 1] - self.y[i])
    }

    pub fn x(&self) -> &[f64] {
        &self.x.grid
    }

    pub fn y(&self) -> &[f64] {
        &self.y
    }
}

/// z(x, y) by bilinear interpolation on a rectangular grid, edge values held.
/// `values[i][j]` belongs to `(x[i], y[j])`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2 {
    x: Axis,
    y: Axis,
    /// Row-major, `x.len() * y.len()`.
    z: Vec<f64>,
}

impl Table2 {
    pub fn new(
        x_axis: &'static str,
        x: Vec<f64>,
        y_axis: &'static str,
        y: Vec<f64>,
        rows: &[Vec<f64>],
    ) -> Result<Self, TableError> {
        let (x, y) = (Axis::new(x_axis, x)?, Axis::new(y_axis, y)?);
        if rows.len() != x.grid.len() {
            return Err(TableError::Shape {
                got: rows.len(),
                expected: x.grid.len(),
            });
        }
        let mut z = Vec::with_capacity(x.grid.len() * y.grid.len());
        for (i, row) in rows.iter().enumerate() {
            check_values(row, y.grid.len()).map_err(|e| match e {
                TableError::NotFinite { index } => TableError::NotFiniteAt { row: i, col: index },
                TableError::Shape { got, expected } => TableError::RowShape {
                    row: i,
                    got,
                    expected,
                },
                other => other,
            })?;
            z.extend_from_slice(row);
        }
        Ok(Self { x, y, z })
    }

    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        self.eval_in_row_cell(self.x.locate(x), y)
    }

    /// [`Table2::eval`] with the row-axis cell already located (see [`Table2::locate_x`]).
    #[inline]
    pub fn eval_in_row_cell(&self, (i, fx): (usize, f64), y: f64) -> f64 {
        let (_, fy, [z00, z01, z10, z11]) = self.corners(i, y);
        let z0 = z00 + fy * (z01 - z00);
        let z1 = z10 + fy * (z11 - z10);
        z0 + fx * (z1 - z0)
    }

    /// The column cell of `y`, the fraction in it and the cell's four corner values in rows
    /// `i` and `i + 1`.
    #[inline]
    fn corners(&self, i: usize, y: f64) -> (usize, f64, [f64; 4]) {
        let (j, fy) = self.y.locate(y);
        let ny = self.y.grid.len();
        let (r0, r1) = (i * ny + j, (i + 1) * ny + j);
        (
            j,
            fy,
            [self.z[r0], self.z[r0 + 1], self.z[r1], self.z[r1 + 1]],
        )
    }

    /// [`Table2::eval_in_row_cell`] and a slope `dz/dy` that is continuous in `y`: the
    /// interpolant's slope at the middle of each cell, joined linearly between the middles
    /// (within the first and the last half cell the cell's own; 0 beyond the column axis's
    /// ends, where the edge values are held). The interpolant's own slope is piecewise
    /// constant and jumps at every knot; what reads it as a stiffness (the micro-slip
    /// relaxation) then jumps there too, and the integrator rejected its steps at the
    /// traction table's knots.
    #[inline]
    pub fn eval_and_slope_y_in_row_cell(&self, (i, fx): (usize, f64), y: f64) -> (f64, f64) {
        let (j, fy, [z00, z01, z10, z11]) = self.corners(i, y);
        let z0 = z00 + fy * (z01 - z00);
        let z1 = z10 + fy * (z11 - z10);
        let ny = self.y.grid.len();
        let held = y < self.y.grid[0] || y >= self.y.grid[ny - 1];
        let slope = if held {
            0.0
        } else {
            let slope_of =
                |d0: f64, d1: f64, j: usize| (d0 + fx * (d1 - d0)) * self.y.inv_cell_width[j];
            // The neighbouring cells' slopes, from their corners in rows `i` and `i + 1`.
            let cell_slope = |j: usize| {
                let (r0, r1) = (i * ny + j, (i + 1) * ny + j);
                slope_of(self.z[r0 + 1] - self.z[r0], self.z[r1 + 1] - self.z[r1], j)
            };
            let here = slope_of(z01 - z00, z11 - z10, j);
            if fy < 0.5 && j > 0 {
                let w = 0.5 + fy;
                w * here + (1.0 - w) * cell_slope(j - 1)
            } else if fy > 0.5 && j + 2 < ny {
                let w = 1.5 - fy;
                w * here + (1.0 - w) * cell_slope(j + 1)
            } else {
                here
            }
        };
        (z0 + fx * (z1 - z0), slope)
    }

    /// The smallest `y` in `[y_0, y_max]` where the interpolant of the row cell reaches
    /// `z_target` (it is piecewise linear in `y` for a fixed row position, so this is its
    /// exact inverse on the first rise to `z_target`); `y_max` if it does not reach it there.
    #[inline]
    pub fn inverse_y_in_row_cell(&self, (i, fx): (usize, f64), z_target: f64, y_max: f64) -> f64 {
        let ny = self.y.grid.len();
        let z_at = |j: usize| {
            let (a, b) = (self.z[i * ny + j], self.z[(i + 1) * ny + j]);
            a + fx * (b - a)
        };
        let mut z0 = z_at(0);
        if z0 >= z_target {
            return self.y.grid[0].min(y_max);
        }
        for j in 0..ny - 1 {
            let y0 = self.y.grid[j];
            if y0 >= y_max {
                break;
            }
            let z1 = z_at(j + 1);
            if z1 >= z_target {
                let y = y0 + (z_target - z0) / (z1 - z0) * (self.y.grid[j + 1] - y0);
                return y.min(y_max);
            }
            z0 = z1;
        }
        y_max
    }

    pub fn x(&self) -> &[f64] {
        &self.x.grid
    }

    pub fn y(&self) -> &[f64] {
        &self.y.grid
    }

    /// Cell of `x` on the row axis and the fraction in it (for quantities per row).
    #[inline]
    pub fn locate_x(&self, x: f64) -> (usize, f64) {
        self.x.locate(x)
    }

    pub fn row(&self, i: usize) -> &[f64] {
        let ny = self.y.grid.len();
        &self.z[i * ny..(i + 1) * ny]
    }

    pub fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.x.grid.len())
            .map(|i| self.row(i).to_vec())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_interpolates_and_holds_edges() {
        let t = Table1::new(vec![0.0, 1.0, 3.0], vec![0.0, 10.0, 30.0]).unwrap();
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(9.0), 30.0);
        assert_eq!(t.eval(1.0), 10.0);
    }

    #[test]
    fn table2_inverts_a_row_exactly() {
        // Rows rise, then (row 1) fall back: the inverse is the first rise.
        let t = Table2::new(
            "x",
            vec![0.0, 1.0],
            "y",
            vec![0.0, 1.0, 2.0, 4.0],
            &[vec![0.0, 2.0, 3.0, 4.0], vec![0.0, 4.0, 5.0, 3.0]],
        )
        .unwrap();
        for x in [0.0, 0.25, 0.7, 1.0] {
            let cell = t.locate_x(x);
            for y in [0.0, 0.3, 1.0, 1.6, 2.0] {
                let z = t.eval(x, y);
                let back = t.inverse_y_in_row_cell(cell, z, 4.0);
                assert!((back - y).abs() < 1e-12, "x {x}, y {y}: {back}");
            }
        }
        // Not reached below y_max: y_max; a target at or below the first value: y_0.
        let cell = t.locate_x(0.5);
        assert_eq!(t.inverse_y_in_row_cell(cell, 10.0, 3.0), 3.0);
        assert_eq!(t.inverse_y_in_row_cell(cell, 4.0, 1.5), 1.5);
        assert_eq!(t.inverse_y_in_row_cell(cell, -1.0, 3.0), 0.0);
    }

    #[test]
    fn table1_rejects_bad_grids() {
        assert!(matches!(
            Table1::new(vec![0.0], vec![1.0]),
            Err(TableError::TooShort { .. })
        ));
        assert!(matches!(
            Table1::new(vec![0.0, 0.0], vec![1.0, 2.0]),
            Err(TableError::NotIncreasing { index: 1, .. })
        ));
        let long: Vec<f64> = (0..=MAX_AXIS_POINTS).map(|i| i as f64).collect();
        assert!(matches!(
            Table1::new(long.clone(), long),
            Err(TableError::TooLong { .. })
        ));
        assert!(matches!(
            Table1::new(vec![0.0, 1.0], vec![1.0]),
            Err(TableError::Shape { .. })
        ));
        assert!(matches!(
            Table1::new(vec![0.0, 1.0], vec![1.0, f64::NAN]),
            Err(TableError::NotFinite { index: 1 })
        ));
    }

    #[test]
    fn bucket_index_agrees_with_binary_search() {
        let grid: Vec<f64> = vec![0.0, 0.0005, 0.001, 0.0015, 0.01, 0.011, 0.035, 0.2];
        let axis = Axis::new("x", grid.clone()).unwrap();
        let mut x = -0.01;
        while x < 0.21 {
            let (i, f) = axis.locate(x);
            let clamped = x.clamp(grid[0], grid[grid.len() - 1]);
            let j = (grid.partition_point(|&g| g <= clamped) - 1).min(grid.len() - 2);
            assert_eq!(i, j, "x = {x}");
            assert!((0.0..=1.0).contains(&f));
            x += 1.37e-5;
        }
        // Exactly on every node.
        for (k, &g) in grid.iter().enumerate() {
            let (i, f) = axis.locate(g);
            assert!(
                i == k.min(grid.len() - 2) && (f == 0.0 || (f == 1.0 && k == grid.len() - 1)),
                "node {k}"
            );
        }
    }

    #[test]
    fn bucket_index_locates_every_cell() {
        // Very uneven spacing: many nodes in one bucket, empty buckets elsewhere.
        let x: Vec<f64> = (0..200).map(|i| (i as f64).powf(3.0)).collect();
        let y: Vec<f64> = x.iter().map(|v| 2.0 * v + 1.0).collect();
        let t = Table1::new(x.clone(), y).unwrap();
        for &q in &[
            0.0, 0.5, 1.0, 7.99, 8.0, 17.3, 1000.0, 6.5e6, x[198], x[199], 1e9,
        ] {
            assert!((t.eval(q) - (2.0 * q.min(x[199]) + 1.0)).abs() < 1e-9);
        }
    }

    #[test]
    fn table2_is_exact_on_bilinear_functions() {
        let f = |x: f64, y: f64| 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * y;
        let xs = vec![0.0, 0.5, 2.0];
        let ys = vec![-1.0, 0.0, 4.0, 5.0];
        let rows: Vec<Vec<f64>> = xs
            .iter()
            .map(|&x| ys.iter().map(|&y| f(x, y)).collect())
            .collect();
        let t = Table2::new("x", xs, "y", ys, &rows).unwrap();
        for &(x, y) in &[(0.1, -0.5), (1.7, 4.5), (0.5, 0.0), (2.0, 5.0)] {
            assert!((t.eval(x, y) - f(x, y)).abs() < 1e-12);
        }
        // Held outside the grid.
        assert!((t.eval(3.0, 9.0) - f(2.0, 5.0)).abs() < 1e-12);
    }
}
