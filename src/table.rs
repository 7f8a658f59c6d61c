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
    #[error("{axis} must be strictly increasing and finite (index {index})")]
    NotIncreasing { axis: &'static str, index: usize },
    #[error("values has {got} entries, expected {expected}")]
    Shape { got: usize, expected: usize },
    #[error("values must be finite (index {index})")]
    NotFinite { index: usize },
}

fn check_axis(axis: &'static str, grid: &[f64]) -> Result<(), TableError> {
    if grid.len() < 2 {
        return Err(TableError::TooShort { axis, len: grid.len() });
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
        return Err(TableError::Shape { got: values.len(), expected });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TableError::NotFinite { index }),
        None => Ok(()),
    }
}

/// Index of the grid cell holding `x` and the fractional position in it, clamped to the grid.
#[inline]
fn locate(grid: &[f64], x: f64) -> (usize, f64) {
    let n = grid.len();
    if x <= grid[0] {
        return (0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 2, 1.0);
    }
    // First index with grid[i] > x, minus one: grid[i] <= x < grid[i+1].
    let i = grid.partition_point(|&g| g <= x) - 1;
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]))
}

/// y(x) by linear interpolation, edge values held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Table1Raw", into = "Table1Raw")]
pub struct Table1 {
    x: Vec<f64>,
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
        Table1Raw { x: t.x, y: t.y }
    }
}

impl Table1 {
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        check_axis("x", &x)?;
        check_values(&y, x.len())?;
        Ok(Self { x, y })
    }

    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, f) = locate(&self.x, x);
        self.y[i] + f * (self.y[i + 1] - self.y[i])
    }

    pub fn x(&self) -> &[f64] {
        &self.x
    }

    pub fn y(&self) -> &[f64] {
        &self.y
    }
}

/// z(x, y) by bilinear interpolation on a rectangular grid, edge values held.
/// `values[i][j]` belongs to `(x[i], y[j])`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2 {
    x: Vec<f64>,
    y: Vec<f64>,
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
        check_axis(x_axis, &x)?;
        check_axis(y_axis, &y)?;
        if rows.len() != x.len() {
            return Err(TableError::Shape { got: rows.len(), expected: x.len() });
        }
        let mut z = Vec::with_capacity(x.len() * y.len());
        for row in rows {
            check_values(row, y.len()).map_err(|e| match e {
                TableError::NotFinite { index } => TableError::NotFinite { index: z.len() + index },
                other => other,
            })?;
            z.extend_from_slice(row);
        }
        Ok(Self { x, y, z })
    }

    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (i, fx) = locate(&self.x, x);
        let (j, fy) = locate(&self.y, y);
        let ny = self.y.len();
        let z00 = self.z[i * ny + j];
        let z01 = self.z[i * ny + j + 1];
        let z10 = self.z[(i + 1) * ny + j];
        let z11 = self.z[(i + 1) * ny + j + 1];
        let z0 = z00 + fy * (z01 - z00);
        let z1 = z10 + fy * (z11 - z10);
        z0 + fx * (z1 - z0)
    }

    pub fn x(&self) -> &[f64] {
        &self.x
    }

    pub fn y(&self) -> &[f64] {
        &self.y
    }

    pub fn row(&self, i: usize) -> &[f64] {
        let ny = self.y.len();
        &self.z[i * ny..(i + 1) * ny]
    }

    pub fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.x.len()).map(|i| self.row(i).to_vec()).collect()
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
    fn table1_rejects_bad_grids() {
        assert!(matches!(Table1::new(vec![0.0], vec![1.0]), Err(TableError::TooShort { .. })));
        assert!(matches!(
            Table1::new(vec![0.0, 0.0], vec![1.0, 2.0]),
            Err(TableError::NotIncreasing { index: 1, .. })
        ));
        assert!(matches!(Table1::new(vec![0.0, 1.0], vec![1.0]), Err(TableError::Shape { .. })));
        assert!(matches!(
            Table1::new(vec![0.0, 1.0], vec![1.0, f64::NAN]),
            Err(TableError::NotFinite { index: 1 })
        ));
    }

    #[test]
    fn table2_is_exact_on_bilinear_functions() {
        let f = |x: f64, y: f64| 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * y;
        let xs = vec![0.0, 0.5, 2.0];
        let ys = vec![-1.0, 0.0, 4.0, 5.0];
        let rows: Vec<Vec<f64>> = xs.iter().map(|&x| ys.iter().map(|&y| f(x, y)).collect()).collect();
        let t = Table2::new("x", xs, "y", ys, &rows).unwrap();
        for &(x, y) in &[(0.1, -0.5), (1.7, 4.5), (0.5, 0.0), (2.0, 5.0)] {
            assert!((t.eval(x, y) - f(x, y)).abs() < 1e-12);
        }
        // Held outside the grid.
        assert!((t.eval(3.0, 9.0) - f(2.0, 5.0)).abs() < 1e-12);
    }
}
